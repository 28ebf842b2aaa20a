//! The comparisons RESULTS.md makes: one method against another per room, Stop setting
//! and evaluation setting, with `inference`'s bootstrap intervals (episode-level and
//! scene-clustered), Welch's test and the exact permutation test, each p named by its
//! metric; and the novel targets one by one.
//!
//! Every comparison pairs methods on identical episodes, and checks it first
//! ([`paired_episodes`]): two runs are compared only when their reports were drawn
//! from the same episode list (room, eval seed, world seed, world definition, scene
//! files) and agree on every episode's (scene, target, start pose), in order. Reports
//! written before eval.json recorded the start poses are checked by (scene, target,
//! shortest path length L) instead: with the same list parameters the start poses
//! are the same draws, and L (the start's distance to the target) is the per-episode
//! trace of the start that those records keep. Runs that differ are an error naming
//! both and the first differing episode, not a silently mispaired row.

use super::inference::{Comparison, PairedComparison, Permutation, SeedEpisodes};
use super::results::{RunRecord, setting_stats, stats_text};
use crate::eval::episodes::StartPose;
use crate::eval::{
    EvalReport, EvalSetting, SceneSplit, SettingResult, canonical_method, is_table_method,
};
use anyhow::{Result, bail};
use sim::RoomType;
use sim::env::ObjectSplit;
use sim::metrics::EpisodeRecord;
use std::fmt::Write as _;

/// The two metrics every comparison reports, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Metric {
    Spl,
    Sr,
}

impl Metric {
    pub(super) fn label(self) -> &'static str {
        match self {
            Metric::Spl => "SPL",
            Metric::Sr => "SR",
        }
    }

    /// The metric's per-episode value: the SPL term, or success as 0/1.
    pub(super) fn episode_value(self, record: &EpisodeRecord) -> f64 {
        match self {
            Metric::Spl => record.spl_term(),
            Metric::Sr => f64::from(u8::from(record.success)),
        }
    }

    /// The metric of a whole setting.
    pub(super) fn of_setting(self, result: &SettingResult) -> f64 {
        match self {
            Metric::Spl => result.spl,
            Metric::Sr => result.success_rate,
        }
    }
}

/// One evaluation of a run on one setting, named by the run for error messages.
#[derive(Clone, Copy)]
pub(super) struct Evaluated<'a> {
    pub run: &'a RunRecord,
    /// `eval.json`, or `eval-last.json` for the last checkpoint.
    pub report: &'a EvalReport,
    pub file: &'static str,
}

impl Evaluated<'_> {
    fn name(&self) -> String {
        format!("{} ({})", self.run.name, self.file)
    }
}

/// The selected-checkpoint evaluations (`eval.json`) of `runs`.
pub(super) fn selected<'a>(runs: &[&'a RunRecord]) -> Vec<Evaluated<'a>> {
    runs.iter()
        .filter_map(|run| {
            run.report.as_ref().map(|report| Evaluated {
                run,
                report,
                file: "eval.json",
            })
        })
        .collect()
}

/// Checks that every evaluation of `evaluated` that has `setting` ran the same
/// episodes as the first one: the same episode list parameters (room, eval seed,
/// world seed, world definition, scene files) and, episode by episode in order, the
/// same scene, target and start pose (cell and heading). Where either of two reports
/// predates the start poses (`SettingResult::starts` is `None`: every eval.json
/// written before they were recorded), that pair is checked by scene, target and
/// shortest path length L instead, and an error says so. An evaluation with start
/// poses is also checked against the first one that has them, so reports that have
/// them are compared by start pose with each other even when the first report has
/// none. Returns the episodes' scenes (the clusters of the scene-clustered
/// bootstrap), `None` when no evaluation has the setting, and an error naming the two
/// runs that differ and their first differing episode.
pub(super) fn paired_episodes(
    evaluated: &[Evaluated],
    setting: EvalSetting,
) -> Result<Option<Vec<u32>>> {
    let with_setting: Vec<(&Evaluated, &SettingResult)> = evaluated
        .iter()
        .filter_map(|e| e.report.setting(setting).map(|result| (e, result)))
        .collect();
    let Some(&(_, reference)) = with_setting.first() else {
        return Ok(None);
    };
    let first_posed = with_setting.iter().position(|(_, r)| r.starts.is_some());
    for (i, &other) in with_setting.iter().enumerate().skip(1) {
        let mut against = vec![0];
        if let Some(posed) = first_posed.filter(|&p| p != 0 && p != i)
            && other.1.starts.is_some()
        {
            against.push(posed);
        }
        for j in against {
            let first = with_setting[j];
            if let Some(difference) = episode_difference(first, other) {
                bail!(
                    "refusing to compare {} with {} on {setting}: they were not evaluated on \
                     the same episodes ({difference}); evaluate both with the same protocol \
                     (`learner eval` with the same --eval-seed, --episodes, world and scenes)",
                    first.0.name(),
                    other.0.name()
                );
            }
        }
    }
    Ok(Some(
        reference.records.iter().map(|r| r.scene_index).collect(),
    ))
}

/// How the episodes of `a` and `b` differ, if they do: their list parameters, their
/// count, or the first episode whose scene, target and start pose differ (scene,
/// target and L where either report has no start poses).
fn episode_difference(
    (a, ra): (&Evaluated, &SettingResult),
    (b, rb): (&Evaluated, &SettingResult),
) -> Option<String> {
    let (x, y) = (a.report, b.report);
    if x.room != y.room {
        return Some(format!("room {} against {}", x.room, y.room));
    }
    if x.eval_seed != y.eval_seed {
        return Some(format!("eval seed {} against {}", x.eval_seed, y.eval_seed));
    }
    if x.world_seed != y.world_seed {
        return Some(format!(
            "world seed {} against {}",
            x.world_seed, y.world_seed
        ));
    }
    if x.scene_files != y.scene_files {
        let shown = |files: &Option<std::path::PathBuf>| {
            files
                .as_ref()
                .map_or("the built-in scenes".to_string(), |p| {
                    p.display().to_string()
                })
        };
        return Some(format!(
            "scenes {} against {}",
            shown(&x.scene_files),
            shown(&y.scene_files)
        ));
    }
    if a.run.config.world != b.run.config.world {
        return Some("different world definitions in their config.json".into());
    }
    if ra.records.len() != rb.records.len() {
        return Some(format!(
            "{} episodes against {}",
            ra.records.len(),
            rb.records.len()
        ));
    }
    let records = ra.records.iter().zip(&rb.records);
    if let (Some(sa), Some(sb)) = (&ra.starts, &rb.starts) {
        let identity = |(r, s): (&EpisodeRecord, &StartPose)| (r.scene_index, r.target, *s);
        return records
            .zip(sa.iter().zip(sb))
            .map(|((p, q), (s, t))| (identity((p, s)), identity((q, t))))
            .position(|(p, q)| p != q)
            .map(|i| {
                let (p, q) = (&ra.records[i], &rb.records[i]);
                format!(
                    "episode {i}: scene {}, target {}, start {} against scene {}, target {}, \
                     start {}",
                    p.scene_index, p.target, sa[i], q.scene_index, q.target, sb[i]
                )
            });
    }
    // Reports written before eval.json recorded start poses: L, the start's distance
    // to the target, is the per-episode trace of the start they keep.
    let identity = |r: &EpisodeRecord| (r.scene_index, r.target, r.shortest);
    let without: Vec<String> = [(a, ra), (b, rb)]
        .iter()
        .filter(|(_, r)| r.starts.is_none())
        .map(|(e, _)| e.name())
        .collect();
    records
        .map(|(p, q)| (identity(p), identity(q)))
        .position(|(p, q)| p != q)
        .map(|i| {
            let (p, q) = (&ra.records[i], &rb.records[i]);
            format!(
                "episode {i}, checked by scene, target and shortest path length L because \
                 {} {} no start poses: scene {}, target {}, L {} against scene {}, \
                 target {}, L {}",
                without.join(" and "),
                if without.len() == 1 { "has" } else { "have" },
                p.scene_index,
                p.target,
                p.shortest,
                q.scene_index,
                q.target,
                q.shortest
            )
        })
}

/// Per-episode values of one setting and metric, per evaluation that has it.
fn seed_episodes(evaluated: &[Evaluated], setting: EvalSetting, metric: Metric) -> SeedEpisodes {
    evaluated
        .iter()
        .filter_map(|e| e.report.setting(setting))
        .map(|s| s.records.iter().map(|r| metric.episode_value(r)).collect())
        .collect()
}

/// Evaluations `a` against evaluations `b` on one setting: the SPL and the SR
/// comparisons (`inference::compare`), after checking that every one of them ran the
/// same episodes (an error naming the runs otherwise); `None` where either has no
/// evaluation of the setting.
pub(super) fn compare_setting(
    a: &[Evaluated],
    b: &[Evaluated],
    setting: EvalSetting,
) -> Result<Option<(Comparison, Comparison)>> {
    let all: Vec<Evaluated> = a.iter().chain(b).copied().collect();
    let Some(scenes) = paired_episodes(&all, setting)? else {
        return Ok(None);
    };
    let compare = |metric| {
        super::inference::compare(
            &seed_episodes(a, setting, metric),
            &seed_episodes(b, setting, metric),
            &scenes,
        )
    };
    Ok(compare(Metric::Spl).zip(compare(Metric::Sr)))
}

/// Two evaluations of each run (`a[i]` and `b[i]` of the same run) on one setting:
/// the paired SPL and SR comparisons (`inference::compare_paired`), after the same
/// check of the episodes; `None` where the setting is missing from any of them.
pub(super) fn compare_paired_setting(
    a: &[Evaluated],
    b: &[Evaluated],
    setting: EvalSetting,
) -> Result<Option<(PairedComparison, PairedComparison)>> {
    let complete = |e: &[Evaluated]| e.iter().all(|e| e.report.setting(setting).is_some());
    if a.len() != b.len() || !complete(a) || !complete(b) {
        return Ok(None);
    }
    let all: Vec<Evaluated> = a.iter().chain(b).copied().collect();
    let Some(scenes) = paired_episodes(&all, setting)? else {
        return Ok(None);
    };
    let compare = |metric| {
        super::inference::compare_paired(
            &seed_episodes(a, setting, metric),
            &seed_episodes(b, setting, metric),
            &scenes,
        )
    };
    Ok(compare(Metric::Spl).zip(compare(Metric::Sr)))
}

/// A p-value with three decimals, `<0.001` below that, `-` where it is undefined.
pub(super) fn p_value_text(p: Option<f64>) -> String {
    match p {
        None => "-".to_string(),
        Some(p) if p < 0.001 => "<0.001".to_string(),
        Some(p) => format!("{p:.3}"),
    }
}

/// Welch's p, `-` where it is undefined.
pub(super) fn p_text(c: &Comparison) -> String {
    p_value_text(c.welch_p)
}

/// The permutation test's p with its floor: `0.008 (floor 0.008)`.
pub(super) fn permutation_text(permutation: Option<Permutation>) -> String {
    match permutation {
        None => "-".to_string(),
        Some(t) => format!(
            "{} (floor {})",
            p_value_text(Some(t.p)),
            p_value_text(Some(t.floor))
        ),
    }
}

/// An interval in points: `[+12.5, +37.5]`.
pub(super) fn interval_text(low: f64, high: f64) -> String {
    format!("[{:+.1}, {:+.1}]", 100.0 * low, 100.0 * high)
}

/// A difference in points with both intervals:
/// `+25.0 [+12.5, +37.5]; scenes [+5.0, +45.0]`.
pub(super) fn difference_text(c: &Comparison) -> String {
    format!(
        "{:+.1} {}; scenes {}",
        100.0 * c.difference,
        interval_text(c.ci_low, c.ci_high),
        interval_text(c.scene_ci_low, c.scene_ci_high)
    )
}

/// Both p-values of a comparison: `Welch 0.106; permutation 0.333 (floor 0.333)`.
pub(super) fn p_values_text(c: &Comparison) -> String {
    format!(
        "Welch {}; permutation {}",
        p_text(c),
        permutation_text(c.permutation)
    )
}

/// What a comparison of `a` against `b` shows on its metric, read from the
/// scene-clustered interval: a difference whose 95% interval excludes zero, or none;
/// with fewer than 2 seeds of either method, no verdict (the interval would only hold
/// the episodes' noise, not the seeds').
fn verdict(a: &str, c: &Comparison) -> String {
    if c.n_a < 2 || c.n_b < 2 {
        "fewer than 2 seeds: no verdict".into()
    } else if c.scene_ci_low > 0.0 {
        format!("{a} ahead (scene-clustered 95% CI above 0)")
    } else if c.scene_ci_high < 0.0 {
        format!("{a} behind (scene-clustered 95% CI below 0)")
    } else if c.decided() {
        "not shown across scenes (the scene-clustered 95% CI includes 0; the episode-level one does not)"
            .into()
    } else {
        "no difference shown (both 95% CIs include 0)".into()
    }
}

/// The settings a comparison reports, the paper's question first.
const COMPARED_SETTINGS: [(&str, EvalSetting); 4] = [
    (
        "unseen scenes, novel objects",
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel),
    ),
    (
        "unseen scenes, known objects",
        EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Known),
    ),
    (
        "seen scenes, novel objects",
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Novel),
    ),
    (
        "seen scenes, known objects",
        EvalSetting::new(SceneSplit::Seen, ObjectSplit::Known),
    ),
];

/// Method `a` against method `b` (table method names), per room and Stop setting
/// where both have evaluated runs, two rows per evaluation setting, SPL then SR: each
/// method's mean ± std over seeds, the difference in points with its 95% intervals
/// from the episode-level and the scene-clustered paired hierarchical bootstraps,
/// Welch's t-test and the exact permutation test over the seeds' means of that
/// metric, and the verdict (read from the scene-clustered interval). An error names
/// the runs when two of them were not evaluated on the same episodes.
pub fn comparison_table(runs: &[RunRecord], a: &str, b: &str) -> Result<String> {
    let runs_of = |room: RoomType, with_stop: bool, method: &str| -> Vec<&RunRecord> {
        runs.iter()
            .filter(|r| r.config.room == room && r.config.with_stop == with_stop)
            .filter(|r| canonical_method(&r.method()) == canonical_method(method))
            .filter(|r| r.report.is_some())
            .collect()
    };
    let mut out = format!(
        "| room | Stop | setting | metric | {a} | {b} | difference | 95% CI, episodes | \
         95% CI, scene-clustered | Welch p | permutation p (floor) | n | verdict |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    let mut rows = 0;
    for room in RoomType::ALL {
        for with_stop in [true, false] {
            let (ra, rb) = (
                selected(&runs_of(room, with_stop, a)),
                selected(&runs_of(room, with_stop, b)),
            );
            if ra.is_empty() || rb.is_empty() {
                continue;
            }
            for (name, setting) in COMPARED_SETTINGS {
                let Some((spl_cmp, sr_cmp)) = compare_setting(&ra, &rb, setting)? else {
                    continue;
                };
                for (metric, c) in [(Metric::Spl, spl_cmp), (Metric::Sr, sr_cmp)] {
                    let stats = |e: &[Evaluated]| {
                        let reports: Vec<&EvalReport> = e.iter().map(|e| e.report).collect();
                        stats_text(setting_stats(&reports, setting, |s| metric.of_setting(s)))
                    };
                    let _ = writeln!(
                        out,
                        "| {room} | {} | {name} | {} | {} | {} | {:+.1} | {} | {} | {} | {} | \
                         {} vs {} seeds, {} scene{} | {} |",
                        if with_stop { "yes" } else { "no" },
                        metric.label(),
                        stats(&ra),
                        stats(&rb),
                        100.0 * c.difference,
                        interval_text(c.ci_low, c.ci_high),
                        interval_text(c.scene_ci_low, c.scene_ci_high),
                        p_text(&c),
                        permutation_text(c.permutation),
                        c.n_a,
                        c.n_b,
                        c.scenes,
                        if c.scenes == 1 { "" } else { "s" },
                        verdict(a, &c)
                    );
                }
                rows += 1;
            }
        }
    }
    if rows == 0 {
        return Ok(format!(
            "No room has evaluated runs of both {a} and {b} yet.\n"
        ));
    }
    Ok(out)
}

/// The paper's claim, as the control asks it: GCN against A3C-scores (the same
/// detector scores, no graph).
pub fn claim_table(runs: &[RunRecord]) -> Result<String> {
    comparison_table(runs, "GCN", "A3C-scores")
}

/// Novel targets one by one: per room and Stop setting, for each novel category of
/// the unseen scenes, each method's (the tables' methods and the target-conditioned
/// kinds' identity-graph controls) success rate and the share of its episodes that
/// ran out of steps (the rest of the failures stopped, or gave up, elsewhere), pooled
/// over the method's seeds. Where a method fails, this says whether it searched in vain
/// or stopped at the wrong thing.
pub fn novel_target_table(runs: &[RunRecord]) -> String {
    let setting = EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel);
    let mut out = String::new();
    for room in RoomType::ALL {
        for with_stop in [true, false] {
            let mut methods: Vec<(String, Vec<&RunRecord>)> = Vec::new();
            for run in runs.iter().filter(|r| {
                r.config.room == room && r.config.with_stop == with_stop && r.report.is_some()
            }) {
                let method = canonical_method(&run.method());
                // The tables' methods and the identity controls, not Table 3's variants.
                let identity_control =
                    crate::eval::command::identity_controls().any(|(_, name)| name == method);
                if !is_table_method(&method) && !identity_control {
                    continue;
                }
                match methods.iter_mut().find(|(m, _)| *m == method) {
                    Some((_, list)) => list.push(run),
                    None => methods.push((method, vec![run])),
                }
            }
            if methods.is_empty() {
                continue;
            }
            let order = |m: &str| {
                crate::eval::tables::table_methods()
                    .position(|t| t == m)
                    .unwrap_or(usize::MAX)
            };
            methods.sort_by(|a, b| order(&a.0).cmp(&order(&b.0)).then(a.0.cmp(&b.0)));
            let _ = writeln!(
                out,
                "**{room}, {}** (SR % / timeouts %, unseen scenes):\n\n| target | {} |\n|---|{}",
                if with_stop {
                    "with Stop"
                } else {
                    "without Stop"
                },
                methods
                    .iter()
                    .map(|(m, _)| m.as_str())
                    .collect::<Vec<_>>()
                    .join(" | "),
                "---|".repeat(methods.len())
            );
            // The novel categories of the runs' world layout (the spread bathroom's
            // differ from the paper's), in order, each once.
            let mut targets: Vec<sim::catalog::Class> = Vec::new();
            for (_, runs) in &methods {
                for run in runs {
                    for &target in run.config.world.layout.test_categories(room) {
                        if !targets.contains(&target) {
                            targets.push(target);
                        }
                    }
                }
            }
            for target in &targets {
                let cells: Vec<String> = methods
                    .iter()
                    .map(|(_, runs)| {
                        let (mut episodes, mut successes, mut timeouts) = (0usize, 0usize, 0usize);
                        for run in runs {
                            let limit =
                                runtime::setup::env_config(run.config.with_stop, &run.config.world)
                                    .step_limit_for(room);
                            let Some(result) = run.report.as_ref().and_then(|r| r.setting(setting))
                            else {
                                continue;
                            };
                            for record in result.records.iter().filter(|e| e.target == *target) {
                                episodes += 1;
                                successes += usize::from(record.success);
                                timeouts += usize::from(!record.success && record.actions >= limit);
                            }
                        }
                        if episodes == 0 {
                            "-".to_string()
                        } else {
                            let pct = |k: usize| 100.0 * k as f64 / episodes as f64;
                            format!("{:.1} / {:.1}", pct(successes), pct(timeouts))
                        }
                    })
                    .collect();
                let _ = writeln!(out, "| {target} | {} |", cells.join(" | "));
            }
            out.push('\n');
        }
    }
    if out.is_empty() {
        return "No evaluated runs yet.\n".into();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::results::read_runs;
    use super::super::test_runs::{report, temp_dir, write_run};
    use super::*;
    use sim::catalog::names;

    /// GCN and A3C-scores, two seeds each (written in that order), every report
    /// changed by `every` and A3C-scores seed 2's then by `change`, A3C-scores seed 2
    /// with `flags`; the claim table's result.
    fn claim_with_all(
        flags: &[&str],
        every: &dyn Fn(&str, &mut EvalReport),
        change: impl Fn(&mut EvalReport),
    ) -> Result<String> {
        let tmp = temp_dir("comparisons-pairing");
        let results = tmp.path();
        for seed in [1u64, 2] {
            let seed_text = seed.to_string();
            let name = format!("kitchen-gcn-s{seed}");
            let mut gcn = report("GCN", Some(seed), 3);
            every(&name, &mut gcn);
            write_run(
                results,
                &name,
                &["--model", "gcn", "--seed", &seed_text],
                Some(&gcn),
            );
            let name = format!("kitchen-a3c-scores-s{seed}");
            let mut scores = report("A3C-scores", Some(seed), 1);
            every(&name, &mut scores);
            let mut all_flags = vec!["--model", "a3c-scores", "--seed", &seed_text];
            if seed == 2 {
                change(&mut scores);
                all_flags.extend_from_slice(flags);
            }
            write_run(results, &name, &all_flags, Some(&scores));
        }
        claim_table(&read_runs(results).unwrap())
    }

    /// [`claim_with_all`] with the fixture's reports, which have no start poses (as
    /// eval.json written before they were recorded).
    fn claim_with(flags: &[&str], change: impl Fn(&mut EvalReport)) -> Result<String> {
        claim_with_all(flags, &|_, _| {}, change)
    }

    fn each_record(report: &mut EvalReport, change: impl Fn(usize, &mut EpisodeRecord)) {
        for setting in &mut report.settings {
            let mut records = setting.records.clone();
            for (i, record) in records.iter_mut().enumerate() {
                change(i, record);
            }
            let starts = setting.starts.clone();
            *setting = SettingResult::from_records(setting.setting, records);
            setting.starts = starts;
        }
    }

    /// Gives every setting of `report` start poses: episode `i` starts at cell
    /// `(i, 1)` facing north.
    fn with_starts(report: &mut EvalReport) {
        for setting in &mut report.settings {
            let starts = (0..setting.records.len())
                .map(|i| StartPose {
                    cell: sim::scene::Cell::new(i as u16, 1),
                    heading: 0,
                })
                .collect();
            *setting =
                SettingResult::from_records_at(setting.setting, setting.records.clone(), starts);
        }
    }

    /// Turns episode `i`'s start in every setting of `report` to heading 3.
    fn turn_start(report: &mut EvalReport, i: usize) {
        for setting in &mut report.settings {
            setting.starts.as_mut().unwrap()[i].heading = 3;
        }
    }

    #[test]
    fn runs_evaluated_on_different_episodes_are_refused_with_their_names() {
        assert!(claim_with(&[], |_| {}).unwrap().contains("| SR |"));
        let refused = |flags: &[&str], change: &dyn Fn(&mut EvalReport), why: &str| {
            let error = claim_with(flags, change).unwrap_err().to_string();
            for needle in [
                "refusing to compare kitchen-gcn-s1 (eval.json) with kitchen-a3c-scores-s2 \
                 (eval.json) on ",
                why,
            ] {
                assert!(error.contains(needle), "{needle:?} not in {error:?}");
            }
        };
        refused(
            &[],
            &|r: &mut EvalReport| r.eval_seed = 7,
            "eval seed 1 against 7",
        );
        refused(
            &[],
            &|r: &mut EvalReport| r.world_seed = 9,
            "world seed 1 against 9",
        );
        refused(
            &["--world", "v1"],
            &|_: &mut EvalReport| {},
            "different world definitions in their config.json",
        );
        // Same parameters, but one episode's target differs, or its start (its
        // shortest path length L: these reports have no start poses), or its scene,
        // or an episode is missing.
        let by_length = "checked by scene, target and shortest path length L because \
                         kitchen-gcn-s1 (eval.json) and kitchen-a3c-scores-s2 (eval.json) \
                         have no start poses: ";
        refused(
            &[],
            &|r: &mut EvalReport| {
                each_record(r, |i, e| {
                    if i == 2 {
                        e.target = names::Apple;
                    }
                })
            },
            &format!(
                "episode 2, {by_length}scene 26, target Mug, L 5 against scene 26, target \
                 Apple, L 5"
            ),
        );
        refused(
            &[],
            &|r: &mut EvalReport| each_record(r, |i, e| e.shortest += u32::from(i == 3)),
            &format!(
                "episode 3, {by_length}scene 26, target Mug, L 5 against scene 26, target \
                 Mug, L 6"
            ),
        );
        refused(
            &[],
            &|r: &mut EvalReport| each_record(r, |i, e| e.scene_index += u32::from(i == 0)),
            &format!("episode 0, {by_length}scene 26, target Mug, L 5 against scene 27"),
        );
        refused(
            &[],
            &|r: &mut EvalReport| {
                for setting in &mut r.settings {
                    let records = setting.records[..3].to_vec();
                    *setting = SettingResult::from_records(setting.setting, records);
                }
            },
            "4 episodes against 3",
        );
    }

    #[test]
    fn runs_with_start_poses_are_paired_by_them() {
        // Every report records the same start poses: paired, the same table as
        // without them.
        let every = |_: &str, r: &mut EvalReport| with_starts(r);
        let paired = claim_with_all(&[], &every, |_| {}).unwrap();
        assert_eq!(paired, claim_with(&[], |_| {}).unwrap());
        // One start pose differs (L does not: the fallback would not see it).
        let error = claim_with_all(&[], &every, |r| turn_start(r, 1))
            .unwrap_err()
            .to_string();
        let needle = "refusing to compare kitchen-gcn-s1 (eval.json) with \
                      kitchen-a3c-scores-s2 (eval.json) on unseen-novel: they were not \
                      evaluated on the same episodes (episode 1: scene 26, target Mug, start \
                      (1, 1) heading 0 against scene 26, target Mug, start (1, 1) heading 3); \
                      evaluate both";
        assert!(error.contains(needle), "{needle:?} not in {error:?}");
        // So does a target, with the start poses equal.
        let error = claim_with_all(&[], &every, |r| {
            each_record(r, |i, e| {
                if i == 0 {
                    e.target = names::Apple;
                }
            })
        })
        .unwrap_err()
        .to_string();
        let needle = "(episode 0: scene 26, target Mug, start (0, 1) heading 0 against scene \
                      26, target Apple, start (0, 1) heading 0)";
        assert!(error.contains(needle), "{needle:?} not in {error:?}");
    }

    #[test]
    fn reports_without_start_poses_fall_back_to_the_shortest_path_length() {
        // The first report (GCN seed 1) predates the start poses, the others have
        // them. Against it the check is by L, which a turned start does not change;
        // the reports with start poses are checked against the first of them (GCN
        // seed 2) by start pose, which refuses the turned one.
        let every = |name: &str, r: &mut EvalReport| {
            if name != "kitchen-gcn-s1" {
                with_starts(r);
            }
        };
        assert_eq!(
            claim_with_all(&[], &every, |_| {}).unwrap(),
            claim_with(&[], |_| {}).unwrap()
        );
        let error = claim_with_all(&[], &every, |r| turn_start(r, 2))
            .unwrap_err()
            .to_string();
        let needle = "refusing to compare kitchen-gcn-s2 (eval.json) with \
                      kitchen-a3c-scores-s2 (eval.json) on unseen-novel: they were not \
                      evaluated on the same episodes (episode 2: scene 26, target Mug, start \
                      (2, 1) heading 0 against scene 26, target Mug, start (2, 1) heading 3)";
        assert!(error.contains(needle), "{needle:?} not in {error:?}");
        // A report with start poses against one without: by L, naming the one without.
        let error = claim_with_all(&[], &every, |r| {
            each_record(r, |i, e| e.shortest += u32::from(i == 1))
        })
        .unwrap_err()
        .to_string();
        let needle = "refusing to compare kitchen-gcn-s1 (eval.json) with \
                      kitchen-a3c-scores-s2 (eval.json) on unseen-novel: they were not \
                      evaluated on the same episodes (episode 1, checked by scene, target \
                      and shortest path length L because kitchen-gcn-s1 (eval.json) has no \
                      start poses: scene 26, target Mug, L 5 against scene 26, target Mug, \
                      L 6)";
        assert!(error.contains(needle), "{needle:?} not in {error:?}");
    }

    #[test]
    fn the_novel_targets_are_the_world_layouts() {
        // The spread bathroom's novel categories are not the paper's bathroom ones.
        let tmp = temp_dir("comparisons-novel-targets");
        let results = tmp.path();
        let mut bathroom = report("GCN", Some(1), 2);
        bathroom.room = RoomType::Bathroom;
        write_run(
            results,
            "bathroom-gcn-s1",
            &[
                "--model",
                "gcn",
                "--room",
                "bathroom",
                "--world",
                "anchor-spread-bathroom",
            ],
            Some(&bathroom),
        );
        let runs = read_runs(results).unwrap();
        let table = novel_target_table(&runs);
        let layout = sim::priors::PlacementLayout::SpreadBathroom;
        let rows: Vec<String> = layout
            .test_categories(RoomType::Bathroom)
            .iter()
            .map(|c| format!("| {c} |"))
            .collect();
        assert!(layout.test_categories(RoomType::Bathroom) != RoomType::Bathroom.test_categories());
        for row in &rows {
            assert!(table.contains(row.as_str()), "{row} not in {table}");
        }
        assert_eq!(table.matches("\n| ").count(), rows.len() + 1, "{table}");
    }
}
