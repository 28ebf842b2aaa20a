//! `learner results`: regenerates `RESULTS.md` from a results directory written by
//! `scripts/reproduce.sh`, so that every number in it comes from a file of a run.
//!
//! ```text
//! results/
//!   machine.txt                  the machine the runs were trained on
//!   discussion.md                hand-written analysis, copied into RESULTS.md
//!   reports/random-<room>[-stop].json          random baselines
//!   reports/oracle-<kind>-<room>[-stop].json   the anchor worlds' calibration oracles
//!   runs/<name>/{config.json, metrics.csv, eval.json, selection.json}
//!   runs/<name>/eval-last.json   the last checkpoint, when selection chose another
//!   figures/*.png                learning curves and episode pictures
//! ```
//!
//! Tables 1 and 2 hold the paper's methods only (Random, A3C, GCN on the mined
//! graph); the graph ablations (kitchen, no stop) go to Table 3, whose cells are the
//! SPL on unseen scenes with novel objects like the paper's (its 0% column, 38.5, is
//! the kitchen "Unseen scenes, Novel objects" SPL of its Table 2). A run that has no
//! `eval.json` yet is listed as unfinished and counted nowhere else.

use crate::eval::command::{Selection, config_method_name};
use crate::eval::tables::PAPER_SEEDS;
use crate::eval::{
    EvalReport, EvalSetting, MeanStd, aggregate, canonical_method, is_table_method, markdown_table,
};
use anyhow::{Context, Result};
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Flags of `learner results`.
#[derive(clap::Args, Clone, Debug)]
pub struct ResultsArgs {
    /// The results directory (written by scripts/reproduce.sh).
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// The Markdown file to regenerate.
    #[arg(long, default_value = "RESULTS.md")]
    pub out: PathBuf,
    /// Another results directory (another world's runs) rendered as an appendix after
    /// the main results, its headings one level down; repeat for several, in order.
    #[arg(long)]
    pub appendix: Vec<PathBuf>,
}

/// One run directory of the results, read back.
#[derive(Debug)]
pub struct RunRecord {
    pub name: String,
    pub config: RunConfig,
    /// The evaluation of the selected checkpoint; `None` while unfinished.
    pub report: Option<EvalReport>,
    pub selection: Option<Selection>,
    /// The last checkpoint's evaluation on unseen scenes with novel objects
    /// (`eval-last.json`), written when selection chose an earlier checkpoint.
    pub last_report: Option<EvalReport>,
    /// Training wall time and frames at the last `metrics.csv` row.
    pub wall_s: Option<f64>,
    pub frames_logged: Option<u64>,
    /// Share of the logged training frames during which the policy had collapsed
    /// ([`collapsed_share`]).
    pub collapsed: Option<f64>,
}

/// Mean policy entropy per step, in nats, below which a metrics row counts as a
/// collapsed policy: the policy is all but deterministic, its gradient and the entropy
/// bonus's vanish with `1 - π(a)`, and a policy that collapsed onto a failing action
/// (turning in place until the step limit) does not recover (log(5 actions) = 1.61).
pub const COLLAPSED_ENTROPY: f64 = 0.01;

/// The share of the frames `rows` cover whose row's mean entropy is below
/// [`COLLAPSED_ENTROPY`], each row standing for the frames since the previous one.
/// `None` without rows or frames.
pub fn collapsed_share(rows: &[crate::metrics_csv::MetricsRow]) -> Option<f64> {
    let (mut previous, mut collapsed) = (0u64, 0u64);
    for row in rows {
        let frames = row.frames.saturating_sub(previous);
        if row.entropy < COLLAPSED_ENTROPY {
            collapsed += frames;
        }
        previous = previous.max(row.frames);
    }
    (previous > 0).then(|| collapsed as f64 / previous as f64)
}

impl RunRecord {
    /// The run's table method name (`GCN drop-edges:0.2` for an ablation).
    pub fn method(&self) -> String {
        config_method_name(&self.config)
    }
}

/// Reads every run directory under `<results>/runs`, sorted by name.
pub fn read_runs(results: &Path) -> Result<Vec<RunRecord>> {
    let dir = results.join("runs");
    let mut runs = Vec::new();
    let entries = match std::fs::read_dir(&dir) {
        Ok(entries) => entries,
        Err(err) if err.kind() == std::io::ErrorKind::NotFound => return Ok(runs),
        Err(err) => return Err(err).with_context(|| format!("cannot list {}", dir.display())),
    };
    for entry in entries {
        let path = entry
            .with_context(|| format!("cannot list {}", dir.display()))?
            .path();
        let run_dir = RunDir::new(&path);
        if !run_dir.has_config() {
            continue;
        }
        let config = run_dir.read_config()?;
        let report = match run_dir.eval_report_path() {
            file if file.is_file() => Some(EvalReport::load(&file)?),
            _ => None,
        };
        let last_report = match run_dir.last_checkpoint_report_path() {
            file if file.is_file() => Some(EvalReport::load(&file)?),
            _ => None,
        };
        let selection = match std::fs::read_to_string(run_dir.selection_path()) {
            Ok(text) => Some(
                serde_json::from_str(&text)
                    .with_context(|| format!("malformed {}", run_dir.selection_path().display()))?,
            ),
            Err(_) => None,
        };
        let rows: Vec<_> = crate::metrics_csv::read_rows(&run_dir.metrics_path(), &[])
            .map(|rows| rows.into_iter().map(|(_, row)| row).collect())
            .unwrap_or_default();
        let last = rows.last();
        let (wall_s, frames_logged) = (last.map(|r| r.wall_s), last.map(|r| r.frames));
        let collapsed = collapsed_share(&rows);
        runs.push(RunRecord {
            name: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            config,
            report,
            selection,
            last_report,
            wall_s,
            frames_logged,
            collapsed,
        });
    }
    runs.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(runs)
}

/// Reads the random-baseline reports under `<results>/reports`.
fn read_baselines(results: &Path) -> Result<Vec<EvalReport>> {
    let dir = results.join("reports");
    let mut reports = Vec::new();
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Ok(reports);
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    for path in paths {
        reports.push(EvalReport::load(&path)?);
    }
    Ok(reports)
}

/// Mean ± std (percent) of one metric of one setting over reports; `None` when empty.
pub(super) fn setting_stats(
    reports: &[&EvalReport],
    setting: EvalSetting,
    metric: impl Fn(&crate::eval::SettingResult) -> f64,
) -> Option<MeanStd> {
    let samples: Vec<f64> = reports
        .iter()
        .filter_map(|r| r.setting(setting))
        .map(|s| 100.0 * metric(s))
        .collect();
    MeanStd::of(&samples)
}

pub(super) fn stats_text(stats: Option<MeanStd>) -> String {
    match stats {
        None => "not run".to_string(),
        Some(s) if s.n == 1 => format!("{:.1}", s.mean),
        Some(s) => format!("{:.1} ± {:.1} (n={})", s.mean, s.std, s.n),
    }
}

/// The per-run appendix: budget, selected checkpoint, wall time, and the share of
/// training with a collapsed policy.
pub fn runs_table(runs: &[RunRecord]) -> String {
    let mut out = String::from(
        "| Run | Room | Method | Stop | Seed | Budget (frames) | Selected checkpoint (frames) | \
         Validation SPL / SR | Training wall time | Frames/s | Policy collapsed |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for run in runs {
        let selected = run
            .selection
            .as_ref()
            .and_then(|s| s.candidates.get(s.chosen));
        let selected_frames = match &run.report {
            Some(report) => report.frames_trained.map_or("?".into(), format_frames),
            None => "unfinished".into(),
        };
        let validation = selected.map_or("-".into(), |c| {
            format!("{:.1}% / {:.1}%", 100.0 * c.spl, 100.0 * c.success_rate)
        });
        let wall = run.wall_s.map_or("-".into(), format_duration);
        let rate = match (run.wall_s, run.frames_logged) {
            (Some(wall), Some(frames)) if wall > 0.0 => format!("{:.0}", frames as f64 / wall),
            _ => "-".into(),
        };
        let collapsed = run
            .collapsed
            .map_or("-".into(), |share| format!("{:.0}%", 100.0 * share));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            run.name,
            run.config.room,
            run.method(),
            if run.config.with_stop { "yes" } else { "no" },
            run.config.seed,
            format_frames(run.config.frames),
            selected_frames,
            validation,
            wall,
            rate,
            collapsed
        );
    }
    out
}

pub(super) fn format_frames(frames: u64) -> String {
    if frames >= 1_000_000 {
        format!("{:.2}M", frames as f64 / 1e6)
    } else {
        format!("{:.0}k", frames as f64 / 1e3)
    }
}

/// "7m05s" (whole seconds, so 479.6 s is "8m00s", never "7m60s").
fn format_duration(seconds: f64) -> String {
    let total = seconds.max(0.0).round() as u64;
    format!("{}m{:02}s", total / 60, total % 60)
}

/// Budgets and compute: distinct frame budgets per (method, stop) and total wall.
/// The Budgets table: per method, Stop setting and budget, the evaluated runs and
/// their mean training wall time (a run still training is counted apart, and its
/// partial wall time is left out of the mean).
fn budget_summary(runs: &[RunRecord]) -> String {
    struct Group {
        method: String,
        stop: bool,
        frames: u64,
        finished_walls: Vec<f64>,
        unfinished: usize,
    }
    let mut out = String::new();
    let mut groups: Vec<Group> = Vec::new();
    for run in runs {
        let method = canonical_method(&run.method());
        let (stop, frames) = (run.config.with_stop, run.config.frames);
        let index = match groups
            .iter()
            .position(|g| (&g.method, g.stop, g.frames) == (&method, stop, frames))
        {
            Some(index) => index,
            None => {
                groups.push(Group {
                    method,
                    stop,
                    frames,
                    finished_walls: Vec::new(),
                    unfinished: 0,
                });
                groups.len() - 1
            }
        };
        let group = &mut groups[index];
        match (run.report.is_some(), run.wall_s) {
            (true, Some(wall)) => group.finished_walls.push(wall),
            (true, None) => {}
            (false, _) => group.unfinished += 1,
        }
    }
    out.push_str("| Method | Stop | Budget (frames) | Runs | Mean training wall time |\n|---|---|---|---|---|\n");
    for group in &groups {
        let walls = &group.finished_walls;
        let runs = match group.unfinished {
            0 => walls.len().to_string(),
            unfinished => format!("{} (+{unfinished} unfinished)", walls.len()),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {} | {runs} | {} |",
            group.method,
            if group.stop { "yes" } else { "no" },
            format_frames(group.frames),
            if walls.is_empty() {
                "-".into()
            } else {
                format_duration(walls.iter().sum::<f64>() / walls.len() as f64)
            }
        );
    }
    let total: f64 = runs.iter().filter_map(|r| r.wall_s).sum();
    let finished = runs.iter().filter(|r| r.report.is_some()).count();
    let _ = writeln!(
        out,
        "\n{} runs, {} evaluated; {:.1} h of training wall time in total (runs trained \
         two at a time, one per core).",
        runs.len(),
        finished,
        total / 3600.0
    );
    out
}

/// Lists the PNGs under `<results>/figures` whose name starts with `prefix`.
fn figures(results: &Path, prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(results.join("figures")) else {
        return Vec::new();
    };
    let mut found: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| e == "png")
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with(prefix))
        })
        .collect();
    found.sort();
    found
}

/// A path as a Markdown link target relative to the directory of `out`.
fn relative_to(out: &Path, path: &Path) -> String {
    let base = out.parent().filter(|p| !p.as_os_str().is_empty());
    let shown = match base {
        Some(base) => path.strip_prefix(base).unwrap_or(path),
        None => path,
    };
    shown.display().to_string()
}

/// The evaluation protocol, as `learner eval` runs it.
const PROTOCOL: &str = "Protocol (the paper's section 5, docs/WORLD.md): one model per room \
    type; each run is evaluated at the checkpoint with the best SPL (success rate \
    breaking ties) on the validation scenes 21-25 with known objects, chosen among ten \
    snapshots (one per tenth of the budget) and the last kept checkpoints; then on \
    fixed, seeded episodes, 250 per scene, identical for every method and seed: seen \
    scenes (five of the training scenes: 1, 5, 9, 13, 17) or unseen scenes (26-30), \
    known (training) or novel target objects, starting as training starts (Tables 1 \
    and 2) or from any pose that does not see the target (Tables 1b and 2b). Actions \
    are sampled from the policy. Random is the uniform policy on the same episodes. \
    Reproduce with `scripts/reproduce.sh` (resumable); regenerate this file with \
    `scripts/reproduce.sh --report-only`.\n\n";

/// The protocol before episodes were drawn per scene (reports without any-start
/// settings), for results directories evaluated then.
const PROTOCOL_BEFORE_PER_SCENE: &str = "Protocol (the paper's section 5, as evaluated before \
    the per-scene protocol): one model per room type; each run is evaluated at the \
    checkpoint with the best success rate on the validation scenes 21-25 with known \
    objects, chosen among ten snapshots (one per tenth of the budget) and the last kept \
    checkpoints; then on 250 fixed, seeded episodes per setting, identical for every \
    method and seed: seen scenes (1-20) or unseen scenes (26-30), known (training) or \
    novel target objects. Actions are sampled from the policy. Random is the uniform \
    policy on the same episodes. Reproduce with `scripts/reproduce.sh` (resumable); \
    regenerate this file with `scripts/reproduce.sh --report-only`.\n\n";

/// Renders RESULTS.md from the results directory.
pub fn render_results(args: &ResultsArgs) -> Result<String> {
    let results = args.results.as_path();
    let runs = read_runs(results)?;
    let baselines = read_baselines(results)?;
    let machine = std::fs::read_to_string(results.join("machine.txt")).unwrap_or_default();
    let discussion = std::fs::read_to_string(results.join("discussion.md")).unwrap_or_default();

    let mut reports: Vec<EvalReport> = baselines;
    reports.extend(
        runs.iter()
            .filter(|r| is_table_method(&canonical_method(&r.method())))
            .filter_map(|r| r.report.clone()),
    );
    let table = aggregate(&reports);

    let mut out = String::new();
    out.push_str("# Results\n\n");
    let _ = writeln!(
        out,
        "<!-- Generated by `learner results --results {}{} --out {}` (run by \
         scripts/reproduce.sh). Do not edit: the analysis lives in {}/discussion.md. -->\n",
        results.display(),
        args.appendix
            .iter()
            .map(|dir| format!(" --appendix {}", dir.display()))
            .collect::<String>(),
        args.out.display(),
        results.display()
    );
    // The first screen, in the document that gathers several results directories:
    // the findings of all of them together, and summary.md's paragraph.
    if !args.appendix.is_empty() {
        let appendix_runs = args
            .appendix
            .iter()
            .map(|dir| read_runs(dir))
            .collect::<Result<Vec<_>>>()?;
        let every_run: Vec<&RunRecord> =
            runs.iter().chain(appendix_runs.iter().flatten()).collect();
        let paragraph = std::fs::read_to_string(results.join("summary.md")).unwrap_or_default();
        out.push_str(&super::summary::findings(&every_run, &paragraph)?);
    }
    // Reports from before the per-scene protocol have no any-start settings; their
    // directory is described as it was evaluated.
    let per_scene_protocol = reports
        .iter()
        .flat_map(|r| &r.settings)
        .any(|s| s.setting.starts == crate::eval::StartRule::AnyStart);
    out.push_str(if per_scene_protocol {
        PROTOCOL
    } else {
        PROTOCOL_BEFORE_PER_SCENE
    });
    let builds: Vec<super::machine::RunBuilds> = runs
        .iter()
        .map(|run| super::machine::RunBuilds {
            name: &run.name,
            trained: run.config.provenance.as_ref(),
            evaluated: run.report.as_ref().and_then(|r| r.provenance.as_ref()),
        })
        .collect();
    let machine = super::machine::machine_section(&machine, &builds);
    if !machine.is_empty() {
        out.push_str("Machine:\n\n");
        out.push_str(&machine);
        out.push('\n');
    }
    // A registered analysis is reported first, as registered (docs/PREREGISTRATION.md).
    let run_refs: Vec<&RunRecord> = runs.iter().collect();
    if super::preregistered::applies(&run_refs) {
        out.push_str(&super::preregistered::section(&run_refs, "##")?);
    }
    out.push_str("## Budgets\n\n");
    out.push_str(&budget_summary(&runs));
    out.push('\n');

    for with_stop in [true, false] {
        let _ = writeln!(
            out,
            "## {}\n",
            if with_stop {
                "With the stop action"
            } else {
                "Without the stop action"
            }
        );
        if reports.iter().any(|r| r.with_stop == with_stop) {
            out.push_str(&markdown_table(&table, with_stop));
        } else {
            out.push_str("Not run.\n");
        }
        out.push('\n');
    }
    let _ = writeln!(
        out,
        "Cells show SPL / success rate in %, mean ± sample standard deviation over the \
         training seeds ({PAPER_SEEDS} per method unless marked); Random is one \
         evaluation (n=1). \"not run\" marks a cell this results directory has no \
         evaluated run for.\n"
    );

    out.push_str("## GCN against A3C-scores (the paper's claim, with its control)\n\n");
    out.push_str(
        "SPL and SR in %, mean ± sample std over seeds (n seeds), one row per metric: \
         every interval, p and verdict of a row is that row's metric. A3C-scores gets \
         the same detector scores as the GCN through a fully connected layer, without \
         the graph, so a GCN lead over it is what the graph adds. Differences are in \
         points (GCN minus A3C-scores), with two 95% intervals from paired hierarchical \
         bootstraps: the episode-level one (2,000 replicates) resamples each method's \
         seeds and the episodes, which every method shares, once per replicate, as if \
         the episodes were independent; the scene-clustered one (10,000 replicates) \
         resamples the test scenes first, then the episodes within each drawn scene \
         (shared by both methods), then each method's seeds, so the five test scenes \
         count as five draws, not as 1,250 episodes. Welch's t-test and an exact \
         permutation test (every one of the C(n_a + n_b, n_a) relabellings of the \
         seeds' means between the two methods, two-sided) compare the seeds' means of \
         the row's metric; the permutation p cannot go below its floor, shown beside \
         it: 2/252 = 0.008 for 5 vs 5 seeds, 2/20 = 0.1 for 3 vs 3. Methods are paired \
         on identical episodes: the compared runs' eval.json must come from the same \
         episode list (room, eval seed, world seed, world definition, scenes) and agree \
         on every episode's scene, target and start pose (cell and heading), or \
         `learner results` stops with an error naming both runs and the first episode \
         that differs; where either report was written before eval.json recorded start \
         poses, the check is by scene, target and shortest path length L instead (L, \
         the start's distance to the target, is what those records keep of the start).",
    );
    out.push_str(&start_pose_note(&runs));
    out.push_str(
        " The verdict reads the scene-clustered interval: a difference is shown when it \
         excludes zero.\n\n",
    );
    out.push_str(&super::comparisons::claim_table(&runs)?);
    out.push('\n');
    out.push_str("## Novel targets one by one\n\n");
    out.push_str(
        "Per novel category, unseen scenes: success rate and the share of episodes that \
         ran out of steps, over all of a method's seeds (250 episodes per scene each).\n\n",
    );
    out.push_str(&super::comparisons::novel_target_table(&runs));
    let mut comparisons = Vec::new();
    for (kind, identity) in crate::eval::command::identity_controls() {
        let label = kind.label();
        comparisons.push((
            label.to_string(),
            "A3C-scores".to_string(),
            format!("{label} against A3C-scores (what a prior that reaches the target adds)"),
        ));
        comparisons.push((
            label.to_string(),
            identity,
            format!("{label} against its identity graph (what the graph's edges add)"),
        ));
    }
    for (a, b, title) in &comparisons {
        let table = super::comparisons::comparison_table(&runs, a, b)?;
        if !table.starts_with("No room") {
            let _ = write!(out, "## {title}\n\nAs above.\n\n{table}\n");
        }
    }

    out.push_str("## The selected checkpoint and the last\n\n");
    out.push_str(&super::last_checkpoint::last_checkpoint_table(&runs)?);
    out.push('\n');

    out.push_str("## Knowledge-graph ablations\n\n");
    out.push_str(&super::ablations::ablation_table(&runs));
    out.push('\n');
    let variants = super::ablations::graph_variant_tables(&runs)?;
    if !variants.is_empty() {
        out.push_str(
            "### Every graph model's ablations, with intervals\n\n\
             As the comparisons above: per metric, the 95% intervals of the \
             episode-level and the scene-clustered paired hierarchical bootstraps, and \
             Welch's and the exact permutation test's p over the seeds' means of that \
             metric (the permutation p with its floor).\n\n",
        );
        out.push_str(&variants);
    }

    out.push_str("## Learning curves\n\n");
    let curves = figures(results, "curves");
    if curves.is_empty() {
        out.push_str("None drawn yet.\n\n");
    }
    for path in curves {
        let _ = writeln!(
            out,
            "![learning curves]({})\n",
            relative_to(&args.out, &path)
        );
    }
    out.push_str("## Episodes\n\n");
    let episodes = figures(results, "episode");
    if episodes.is_empty() {
        out.push_str("None drawn yet.\n\n");
    } else {
        out.push_str(
            "GCN, seed 1, at its selected checkpoint, in unseen scene 26 with a novel \
             target (the first of the room's novel categories present), start and actions \
             drawn with the seed in the title; one success and one failure per room where \
             the first 40 seeds gave both.\n\n",
        );
    }
    for path in episodes {
        let name = path
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let _ = writeln!(out, "![{name}]({})\n", relative_to(&args.out, &path));
    }
    if !discussion.trim().is_empty() {
        out.push_str(discussion.trim_end());
        out.push_str("\n\n");
    }
    out.push_str("## Every run\n\n");
    out.push_str(&runs_table(&runs));
    for appendix in &args.appendix {
        out.push_str(&render_appendix(appendix, &args.out)?);
    }
    Ok(out)
}

/// `dir`'s results as an appendix of the document written to `out`: its own title
/// and generated-file comment dropped, every heading one level down.
fn render_appendix(dir: &Path, out: &Path) -> Result<String> {
    let body = render_results(&ResultsArgs {
        results: dir.to_path_buf(),
        out: out.to_path_buf(),
        appendix: Vec::new(),
    })?;
    let mut text = format!("\n## Appendix: the runs of `{}`\n\n", dir.display());
    for line in body.lines() {
        if line == "# Results" || line.starts_with("<!-- Generated by") {
            continue;
        }
        if line.starts_with('#') {
            text.push('#');
        }
        text.push_str(line);
        text.push('\n');
    }
    Ok(text)
}

/// `learner results`: writes the regenerated RESULTS.md.
pub fn results_command(args: &ResultsArgs) -> Result<()> {
    let text = render_results(args)?;
    std::fs::write(&args.out, text)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

/// Which pairing check the comparisons of `runs` got, after a space: how many
/// evaluated runs' eval.json record every episode's start pose (nothing without
/// evaluated runs).
fn start_pose_note(runs: &[RunRecord]) -> String {
    let reports: Vec<&EvalReport> = runs.iter().filter_map(|r| r.report.as_ref()).collect();
    let posed = reports
        .iter()
        .filter(|r| r.settings.iter().all(|s| s.starts.is_some()))
        .count();
    if reports.is_empty() {
        String::new()
    } else if posed == reports.len() {
        " Every eval.json here records its start poses.".to_string()
    } else if posed == 0 {
        " No eval.json here records start poses (all were written before), so every pairing \
         here is checked by scene, target and L."
            .to_string()
    } else {
        format!(
            " {posed} of {} runs' eval.json record start poses; a pair with one that does not \
             is checked by scene, target and L.",
            reports.len()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::super::comparisons::{claim_table, novel_target_table};
    use super::*;
    use crate::eval::SettingResult;
    use sim::catalog::names;
    use sim::metrics::EpisodeRecord;

    use super::super::test_runs::{report, temp_dir, write_run};

    #[test]
    fn the_collapsed_share_counts_the_frames_of_rows_with_entropy_near_zero() {
        use crate::metrics_csv::MetricsRow;
        let row = |frames, entropy| MetricsRow {
            frames,
            entropy,
            ..Default::default()
        };
        // 100 healthy, 300 collapsed (two rows), 100 healthy again: 300 of 500.
        let rows = [row(100, 1.2), row(250, 0.001), row(400, 0.0), row(500, 0.4)];
        assert_eq!(collapsed_share(&rows), Some(0.6));
        assert_eq!(collapsed_share(&rows[..1]), Some(0.0));
        assert_eq!(collapsed_share(&[]), None);
    }

    #[test]
    fn durations_round_to_whole_seconds() {
        assert_eq!(format_duration(479.6), "8m00s");
        assert_eq!(format_duration(65.2), "1m05s");
        assert_eq!(format_duration(0.0), "0m00s");
    }

    #[test]
    fn results_put_methods_in_tables_1_2_and_graph_variants_in_table_3() {
        let tmp = temp_dir("results-md");
        let results = tmp.path();
        write_run(
            results,
            "kitchen-gcn-s1",
            &["--model", "gcn", "--seed", "1"],
            Some(&report("GCN", Some(1), 4)),
        );
        write_run(
            results,
            "kitchen-gcn-s2",
            &["--model", "gcn", "--seed", "2"],
            Some(&report("GCN", Some(2), 2)),
        );
        write_run(
            results,
            "kitchen-gcn-drop-nodes-0.2-s1",
            &["--model", "gcn", "--graph", "drop-nodes:0.2"],
            Some(&report("GCN drop-nodes:0.2", Some(1), 1)),
        );
        write_run(results, "kitchen-a3c-s1", &["--model", "a3c"], None);
        report("Random", None, 0)
            .save(&results.join("reports").join("random-kitchen.json"))
            .unwrap();

        let args = ResultsArgs {
            results: results.to_path_buf(),
            out: results.join("RESULTS.md"),
            appendix: Vec::new(),
        };
        let text = render_results(&args).unwrap();

        // Table 2: GCN over its two seeds (SR 100 and 50: mean 75, SPL half of it);
        // the unfinished A3C run is "not run"; the ablation is not a Table 2 row.
        assert!(
            text.contains("| GCN | 37.5 ± 17.7 / 75.0 ± 35.4 (n=2) |"),
            "{text}"
        );
        assert!(text.contains("|  | A3C | not run |"), "{text}");
        let table2 =
            &text[text.find("## Without the stop").unwrap()..text.find("## GCN against").unwrap()];
        assert!(!table2.contains("drop-nodes"), "{table2}");
        // Table 3: 0% is the GCN mean (SPL 37.5), 20% the ablation run (SPL 12.5).
        assert!(
            text.contains("| Objects | 37.5 ± 17.7 (n=2) | 12.5 | not run | not run | not run |"),
            "{text}"
        );
        assert!(
            text.contains("| Relations | 37.5 ± 17.7 (n=2) | not run |"),
            "{text}"
        );
        assert!(
            text.contains("Fully connected graph: SPL not run"),
            "{text}"
        );
        // Every run listed, the unfinished one as such.
        assert!(
            text.contains("| kitchen-a3c-s1 | kitchen | A3C | no | 1 | 1k | unfinished |"),
            "{text}"
        );
    }

    #[test]
    fn budgets_count_a_run_still_training_apart_from_the_mean_wall_time() {
        let tmp = temp_dir("results-budget");
        let results = tmp.path();
        for seed in ["1", "2"] {
            let report = report("GCN", Some(seed.parse().unwrap()), 4);
            let name = format!("kitchen-gcn-s{seed}");
            write_run(
                results,
                &name,
                &["--model", "gcn", "--seed", seed],
                Some(&report),
            );
        }
        // Seed 3 is still training: 30 s so far, no evaluation.
        write_run(
            results,
            "kitchen-gcn-s3",
            &["--model", "gcn", "--seed", "3"],
            None,
        );
        let partial = crate::metrics_csv::MetricsRow {
            wall_s: 30.0,
            frames: 300,
            updates: 7,
            entropy: 1.0,
            ..Default::default()
        };
        std::fs::write(
            results.join("runs/kitchen-gcn-s3/metrics.csv"),
            format!(
                "{}\n{}\n",
                crate::metrics_csv::csv_header(),
                partial.csv_line()
            ),
        )
        .unwrap();
        let table = budget_summary(&read_runs(results).unwrap());
        assert!(
            table.contains("| GCN | no | 1k | 2 (+1 unfinished) | 1m30s |"),
            "{table}"
        );
        assert!(table.contains("3 runs, 2 evaluated"), "{table}");
    }

    #[test]
    fn the_runs_table_shows_the_chosen_checkpoints_validation_spl_and_sr() {
        let tmp = temp_dir("results-runs");
        let results = tmp.path();
        write_run(
            results,
            "kitchen-gcn-s1",
            &["--model", "gcn"],
            Some(&report("GCN", Some(1), 4)),
        );
        let candidate = |frames, success_rate, spl| crate::eval::command::SelectionCandidate {
            checkpoint: PathBuf::from(format!("snapshot-{frames}.ckpt")),
            frames,
            updates: frames / 40,
            success_rate,
            spl,
        };
        // The chosen candidate has the best SPL but not the best SR.
        let selection = Selection {
            setting: "validation".into(),
            episodes: 4,
            eval_seed: 1,
            candidates: vec![candidate(500, 0.75, 0.125), candidate(1000, 0.5, 0.25)],
            chosen: 1,
        };
        let dir = results.join("runs/kitchen-gcn-s1");
        std::fs::write(
            RunDir::new(&dir).selection_path(),
            serde_json::to_string(&selection).unwrap(),
        )
        .unwrap();
        let table = runs_table(&read_runs(results).unwrap());
        assert!(table.contains("Validation SPL / SR"), "{table}");
        assert!(
            table.contains(
                "| kitchen-gcn-s1 | kitchen | GCN | no | 1 | 1k | 1k | 25.0% / 50.0% | 1m30s | 11 | 0% |"
            ),
            "{table}"
        );
    }

    #[test]
    fn the_novel_target_table_splits_failures_into_timeouts_and_the_rest() {
        let tmp = temp_dir("results-novel");
        let results = tmp.path();
        // Every setting: Mug 2 successes, 1 timeout (100 actions, the kitchen's limit),
        // 1 early failure; Apple 1 timeout.
        let mut with_targets = report("GCN", Some(1), 0);
        for setting in &mut with_targets.settings {
            let record = |success: bool, actions: u32, target| EpisodeRecord {
                success,
                actions,
                shortest: 5,
                target,
                scene_index: 26,
            };
            *setting = SettingResult::from_records(
                setting.setting,
                vec![
                    record(true, 10, names::Mug),
                    record(true, 12, names::Mug),
                    record(false, 100, names::Mug),
                    record(false, 7, names::Mug),
                    record(false, 100, names::Apple),
                ],
            );
        }
        write_run(
            results,
            "kitchen-gcn-s1",
            &["--model", "gcn", "--seed", "1"],
            Some(&with_targets),
        );
        let table = novel_target_table(&read_runs(results).unwrap());
        assert!(table.contains("**kitchen, without Stop**"), "{table}");
        assert!(table.contains("| target | GCN |"), "{table}");
        assert!(table.contains("| Mug | 50.0 / 25.0 |"), "{table}");
        assert!(table.contains("| Apple | 0.0 / 100.0 |"), "{table}");
        assert!(table.contains("| Toaster | - |"), "{table}");
        assert!(novel_target_table(&[]).starts_with("No evaluated runs"));
    }

    #[test]
    fn the_claim_table_compares_gcn_with_a3c_scores_with_bootstrap_intervals_and_welch() {
        let tmp = temp_dir("results-claim");
        let results = tmp.path();
        for (seed, gcn, scores) in [(1, 4, 1), (2, 3, 2)] {
            write_run(
                results,
                &format!("kitchen-gcn-s{seed}"),
                &["--model", "gcn", "--seed", &seed.to_string()],
                Some(&report("GCN", Some(seed), gcn)),
            );
            write_run(
                results,
                &format!("kitchen-a3c-scores-s{seed}"),
                &["--model", "a3c-scores", "--seed", &seed.to_string()],
                Some(&report("A3C-scores", Some(seed), scores)),
            );
        }
        let runs = read_runs(results).unwrap();
        let table = claim_table(&runs).unwrap();
        // SPL = SR / 2: GCN 50 and 37.5, A3C-scores 12.5 and 25 (std 8.8 each); SR
        // difference 50 points. Two seeds of four episodes: the bootstrap's interval
        // reaches 0 (both GCN draws the 3-of-4 seed on its failed episode, ...), and
        // Welch's t = 2.83 at df = 2 gives p = 0.106: no difference shown. The four
        // episodes are all in scene 26, so the scene-clustered bootstrap draws that
        // scene every time and differs from the episode-level one only by its stream.
        // The permutation test splits the pooled seed means (SR 1, 0.75, 0.25, 0.5)
        // 2 + 2 in 6 ways; the observed split and its mirror are the most extreme
        // (|difference| 0.5), so p = 2/6, its floor. A decisive case is in
        // `inference`'s tests.
        for row in [
            "| kitchen | no | unseen scenes, novel objects | SPL | 43.8 ± 8.8 (n=2) | 18.8 ± 8.8 (n=2) | +25.0 | [+0.0, +50.0] | [+0.0, +50.0] | 0.106 | 0.333 (floor 0.333) | 2 vs 2 seeds, 1 scene | no difference shown (both 95% CIs include 0) |",
            "| kitchen | no | unseen scenes, novel objects | SR | 87.5 ± 17.7 (n=2) | 37.5 ± 17.7 (n=2) | +50.0 | [+0.0, +100.0] | [+0.0, +100.0] | 0.106 | 0.333 (floor 0.333) | 2 vs 2 seeds, 1 scene | no difference shown (both 95% CIs include 0) |",
        ] {
            assert!(table.contains(row), "{row}\n{table}");
        }
        // One seed each: no verdict.
        std::fs::remove_dir_all(results.join("runs/kitchen-gcn-s2")).unwrap();
        let table = claim_table(&read_runs(results).unwrap()).unwrap();
        assert!(table.contains("fewer than 2 seeds: no verdict"), "{table}");
        std::fs::remove_dir_all(results.join("runs")).unwrap();
        assert!(claim_table(&[]).unwrap().starts_with("No room has"));
    }

    #[test]
    fn an_appendix_follows_the_main_results_one_heading_level_down() {
        let tmp = temp_dir("results-appendix");
        let (main, old) = (tmp.path().join("main"), tmp.path().join("old"));
        write_run(
            &main,
            "kitchen-gcn-s1",
            &["--model", "gcn"],
            Some(&report("GCN", Some(1), 4)),
        );
        write_run(
            &old,
            "kitchen-a3c-s1",
            &["--model", "a3c"],
            Some(&report("A3C", Some(1), 2)),
        );
        std::fs::write(old.join("discussion.md"), "## Discussion\n\nOld world.\n").unwrap();
        let text = render_results(&ResultsArgs {
            results: main.clone(),
            out: tmp.path().join("RESULTS.md"),
            appendix: vec![old.clone(), main.clone()],
        })
        .unwrap();
        assert_eq!(text.matches("# Results").count(), 1, "{text}");
        assert_eq!(text.matches("<!-- Generated by").count(), 1, "{text}");
        assert!(text.contains("--appendix"), "{text}");
        let appendix = &text[text.find("## Appendix: the runs of").expect("appendix")..];
        assert!(!text[..text.len() - appendix.len()].contains("kitchen-a3c-s1"));
        assert!(
            appendix.contains("### Discussion\n\nOld world."),
            "{appendix}"
        );
        assert!(appendix.contains("### Every run"), "{appendix}");
        assert!(appendix.contains("kitchen-a3c-s1"), "{appendix}");
        // Appendices follow in the order given.
        let second = format!("## Appendix: the runs of `{}`", main.display());
        let (first_at, second_at) = (
            text.find("## Appendix: the runs of").unwrap(),
            text.find(&second).unwrap(),
        );
        assert!(first_at < second_at, "{text}");
    }
}
