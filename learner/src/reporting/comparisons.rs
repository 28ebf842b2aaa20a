//! The comparisons RESULTS.md makes: one method against another per room, Stop setting
//! and evaluation setting, with `inference`'s bootstrap intervals and Welch's test, and
//! the novel targets one by one.

use super::results::{RunRecord, setting_stats, stats_text};
use crate::eval::{EvalReport, EvalSetting, SceneSplit, canonical_method, is_table_method};
use sim::RoomType;
use sim::env::ObjectSplit;
use std::fmt::Write as _;

/// Per-episode values of one setting, per seed: SPL terms, or successes as 0/1.
fn seed_episodes(
    reports: &[&EvalReport],
    setting: EvalSetting,
    value: fn(&sim::metrics::EpisodeRecord) -> f64,
) -> crate::reporting::inference::SeedEpisodes {
    reports
        .iter()
        .filter_map(|r| r.setting(setting))
        .map(|s| s.records.iter().map(value).collect())
        .collect()
}

/// Reports `a` against reports `b` on one setting: the SPL and the SR comparisons
/// (`inference::compare`); `None` where either has no seed of it or their episode
/// lists differ.
pub(super) fn compare_setting(
    a: &[&EvalReport],
    b: &[&EvalReport],
    setting: EvalSetting,
) -> Option<(
    crate::reporting::inference::Comparison,
    crate::reporting::inference::Comparison,
)> {
    let spl_terms = |r: &[&EvalReport]| seed_episodes(r, setting, |e| e.spl_term());
    let successes =
        |r: &[&EvalReport]| seed_episodes(r, setting, |e| f64::from(u8::from(e.success)));
    Some((
        crate::reporting::inference::compare(&spl_terms(a), &spl_terms(b))?,
        crate::reporting::inference::compare(&successes(a), &successes(b))?,
    ))
}

/// Welch's p with three decimals, `-` where it is undefined.
pub(super) fn p_text(c: &crate::reporting::inference::Comparison) -> String {
    c.welch_p
        .map_or_else(|| "-".to_string(), |p| format!("{p:.3}"))
}

/// A difference in points with its bootstrap interval: `+25.0 [+12.5, +37.5]`.
pub(super) fn difference_text(c: &crate::reporting::inference::Comparison) -> String {
    format!(
        "{:+.1} [{:+.1}, {:+.1}]",
        100.0 * c.difference,
        100.0 * c.ci_low,
        100.0 * c.ci_high
    )
}

/// What an SPL comparison of `a` against `b` shows: a difference whose 95% interval
/// excludes zero, or none; with fewer than 2 seeds of either method, no verdict (the
/// interval would only hold the episodes' noise, not the seeds').
fn verdict(a: &str, spl: &crate::reporting::inference::Comparison) -> String {
    if spl.n_a < 2 || spl.n_b < 2 {
        "fewer than 2 seeds: no verdict".into()
    } else if spl.ci_low > 0.0 {
        format!("{a} ahead (95% CI above 0)")
    } else if spl.ci_high < 0.0 {
        format!("{a} behind (95% CI below 0)")
    } else {
        "no difference shown (95% CI includes 0)".into()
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
/// where both have evaluated runs: SPL of each (mean ± std over seeds), the
/// differences in SPL and SR with 95% intervals from a paired hierarchical bootstrap
/// (seeds resampled per method, the shared episodes resampled once per replicate),
/// Welch's t-test over the seeds' SPL means, and the verdict.
pub fn comparison_table(runs: &[RunRecord], a: &str, b: &str) -> String {
    let reports_of = |room: RoomType, with_stop: bool, method: &str| -> Vec<&EvalReport> {
        runs.iter()
            .filter(|r| r.config.room == room && r.config.with_stop == with_stop)
            .filter(|r| canonical_method(&r.method()) == canonical_method(method))
            .filter_map(|r| r.report.as_ref())
            .collect()
    };
    let mut out = format!(
        "| room | Stop | setting | {a} SPL | {b} SPL | SPL difference [95% CI] | SR difference [95% CI] | Welch p (SPL) | n | verdict |\n\
         |---|---|---|---|---|---|---|---|---|---|\n"
    );
    let mut rows = 0;
    for room in RoomType::ALL {
        for with_stop in [true, false] {
            let (ra, rb) = (
                reports_of(room, with_stop, a),
                reports_of(room, with_stop, b),
            );
            if ra.is_empty() || rb.is_empty() {
                continue;
            }
            for (name, setting) in COMPARED_SETTINGS {
                let spl = |reports: &[&EvalReport]| setting_stats(reports, setting, |s| s.spl);
                let (Some(sa), Some(sb)) = (spl(&ra), spl(&rb)) else {
                    continue;
                };
                let Some((spl_cmp, sr_cmp)) = compare_setting(&ra, &rb, setting) else {
                    continue;
                };
                let p = p_text(&spl_cmp);
                let _ = writeln!(
                    out,
                    "| {room} | {} | {name} | {} | {} | {} | {} | {p} | {} vs {} | {} |",
                    if with_stop { "yes" } else { "no" },
                    stats_text(Some(sa)),
                    stats_text(Some(sb)),
                    difference_text(&spl_cmp),
                    difference_text(&sr_cmp),
                    spl_cmp.n_a,
                    spl_cmp.n_b,
                    verdict(a, &spl_cmp)
                );
                rows += 1;
            }
        }
    }
    if rows == 0 {
        return format!("No room has evaluated runs of both {a} and {b} yet.\n");
    }
    out
}

/// The paper's claim, as the control asks it: GCN against A3C-scores (the same
/// detector scores, no graph).
pub fn claim_table(runs: &[RunRecord]) -> String {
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
            for target in room.test_categories() {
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
