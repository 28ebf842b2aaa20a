//! RESULTS.md's table of the selected checkpoint against the last one, on unseen
//! scenes with novel objects. Model selection reads the validation scenes with known
//! objects only, so it could favour a checkpoint that happens to be good or bad on
//! novel targets; the last checkpoint (the weights training ended with) is the figure
//! it cannot have chosen. A run's last-checkpoint figure is its `eval-last.json`, or
//! its selected report when selection chose the last candidate; runs evaluated before
//! `eval-last.json` existed, whose selection chose another, have none (their
//! checkpoints are not kept in the repository) and are counted apart.

use super::comparisons::{Evaluated, compare_paired_setting, interval_text, permutation_text};
use super::results::{RunRecord, format_frames};
use crate::eval::command::LAST_CHECKPOINT_SETTING;
use crate::eval::{MeanStd, SettingResult};
use std::fmt::Write as _;

/// A run's evaluations at the selected and at the last checkpoint, when it has both.
struct SelectedAndLast<'a> {
    selected: Evaluated<'a>,
    last: Evaluated<'a>,
}

impl SelectedAndLast<'_> {
    fn selected(&self) -> &SettingResult {
        self.selected
            .report
            .setting(LAST_CHECKPOINT_SETTING)
            .expect("checked by selected_and_last")
    }

    fn last(&self) -> &SettingResult {
        self.last
            .report
            .setting(LAST_CHECKPOINT_SETTING)
            .expect("checked by selected_and_last")
    }
}

/// `run`'s selected and last evaluations with [`LAST_CHECKPOINT_SETTING`]; `None` when
/// it is unevaluated or its last checkpoint was never evaluated.
fn selected_and_last(run: &RunRecord) -> Option<SelectedAndLast<'_>> {
    let report = run.report.as_ref()?;
    report.setting(LAST_CHECKPOINT_SETTING)?;
    let selected = Evaluated {
        run,
        report,
        file: "eval.json",
    };
    let last = match (&run.last_report, &run.selection) {
        (Some(last), _) => {
            last.setting(LAST_CHECKPOINT_SETTING)?;
            Evaluated {
                run,
                report: last,
                file: "eval-last.json",
            }
        }
        (None, Some(selection)) if selection.chosen + 1 == selection.candidates.len() => selected,
        _ => return None,
    };
    Some(SelectedAndLast { selected, last })
}

/// One row per room, method and Stop setting with an evaluated run: the runs with a
/// last-checkpoint figure, where their selected checkpoints were, SPL / SR in % at
/// the selected and the last checkpoint (mean ± sample std over those runs), and per
/// metric the last minus the selected with the 95% interval of the scene-clustered
/// paired bootstrap (scenes, episodes within them, and runs, each run's two
/// checkpoints drawn together) and the exact sign-flip permutation test over the
/// runs' differences. An error names the runs when two evaluations of a row were not
/// on the same episodes.
pub fn last_checkpoint_table(runs: &[RunRecord]) -> anyhow::Result<String> {
    struct Row<'a> {
        key: (String, String, bool),
        evaluated: usize,
        selected_frames: Vec<u64>,
        pairs: Vec<SelectedAndLast<'a>>,
    }
    let mut rows: Vec<Row> = Vec::new();
    for run in runs.iter().filter(|run| run.report.is_some()) {
        let key = (
            run.config.room.to_string(),
            run.method(),
            run.config.with_stop,
        );
        let index = match rows.iter().position(|row| row.key == key) {
            Some(index) => index,
            None => {
                rows.push(Row {
                    key,
                    evaluated: 0,
                    selected_frames: Vec::new(),
                    pairs: Vec::new(),
                });
                rows.len() - 1
            }
        };
        rows[index].evaluated += 1;
        rows[index]
            .selected_frames
            .extend(run.report.as_ref().and_then(|r| r.frames_trained));
        rows[index].pairs.extend(selected_and_last(run));
    }
    if rows.is_empty() {
        return Ok("No evaluated run yet.\n".to_string());
    }
    let mut out = format!(
        "Unseen scenes with novel objects ({LAST_CHECKPOINT_SETTING}), SPL / success rate \
         in %, mean ± sample std over the runs that have both figures, on the same \
         episodes. Model selection reads known objects only, so the last checkpoint \
         (the weights training ended with) is the figure it cannot have favoured; a run \
         whose selection chose the last checkpoint counts with the same figure twice. \
         \"Runs\" is runs with both figures of the evaluated ones: runs evaluated before \
         `learner eval` wrote `eval-last.json`, whose selection chose an earlier \
         checkpoint, have no last-checkpoint figure (checkpoints are not kept). \
         \"Selected at\" is the range of the selected checkpoints' frames over every \
         evaluated run. Last minus selected is in points per metric, with the 95% \
         interval of a scene-clustered paired bootstrap (the test scenes, the episodes \
         within them and the runs resampled, each run's two checkpoints together) and \
         the p of an exact sign-flip permutation test over the runs' differences of that \
         metric (all 2^runs sign patterns; its floor, 2 / 2^runs, beside it).\n\n\
         | Room | Method | Stop | Runs | Selected at (frames) | Selected | Last | \
         Last minus selected, SPL [95% CI, scenes] | SPL p (sign-flip) | \
         Last minus selected, SR [95% CI, scenes] | SR p (sign-flip) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for row in &rows {
        let (room, method, stop) = &row.key;
        let stop = if *stop { "yes" } else { "no" };
        let runs = format!("{} of {}", row.pairs.len(), row.evaluated);
        let frames = match (
            row.selected_frames.iter().min(),
            row.selected_frames.iter().max(),
        ) {
            (Some(&low), Some(&high)) => {
                // Frames as shown: 7,997,120 and 8,000,000 are both "8.00M".
                let (low, high) = (format_frames(low), format_frames(high));
                if low == high {
                    low
                } else {
                    format!("{low}-{high}")
                }
            }
            _ => "-".to_string(),
        };
        if row.pairs.is_empty() {
            let _ = writeln!(
                out,
                "| {room} | {method} | {stop} | {runs} | {frames} | - | - | - | - | - | - |"
            );
            continue;
        }
        let of = |value: &dyn Fn(&SelectedAndLast) -> f64| -> Option<MeanStd> {
            MeanStd::of(&row.pairs.iter().map(value).collect::<Vec<_>>())
        };
        let figures = |spl: Option<MeanStd>, sr: Option<MeanStd>| match (spl, sr) {
            (Some(spl), Some(sr)) => format!(
                "{:.1} ± {:.1} / {:.1} ± {:.1}",
                spl.mean, spl.std, sr.mean, sr.std
            ),
            _ => "-".to_string(),
        };
        let selected = figures(
            of(&|p| 100.0 * p.selected().spl),
            of(&|p| 100.0 * p.selected().success_rate),
        );
        let last = figures(
            of(&|p| 100.0 * p.last().spl),
            of(&|p| 100.0 * p.last().success_rate),
        );
        let lasts: Vec<Evaluated> = row.pairs.iter().map(|p| p.last).collect();
        let selecteds: Vec<Evaluated> = row.pairs.iter().map(|p| p.selected).collect();
        let mut cells = Vec::new();
        match compare_paired_setting(&lasts, &selecteds, LAST_CHECKPOINT_SETTING)? {
            Some((spl, sr)) => {
                for c in [spl, sr] {
                    cells.push(format!(
                        "{:+.1} {}",
                        100.0 * c.difference,
                        interval_text(c.scene_ci_low, c.scene_ci_high)
                    ));
                    cells.push(permutation_text(c.permutation));
                }
            }
            None => cells.extend(["-".to_string(), "-".into(), "-".into(), "-".into()]),
        }
        let _ = writeln!(
            out,
            "| {room} | {method} | {stop} | {runs} | {frames} | {selected} | {last} | {} |",
            cells.join(" | ")
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::results::read_runs;
    use super::super::test_runs::{report, temp_dir, write_run};
    use super::*;
    use crate::eval::command::{Selection, SelectionCandidate};
    use runtime::run_dir::RunDir;

    fn selection(chosen: usize, candidates: usize) -> Selection {
        Selection {
            setting: "validation-known".into(),
            episodes: 4,
            eval_seed: 1,
            candidates: (0..candidates)
                .map(|i| SelectionCandidate {
                    checkpoint: format!("snapshots/snapshot-{i}.ckpt").into(),
                    frames: 100 * (i as u64 + 1),
                    updates: i as u64 + 1,
                    success_rate: 0.5,
                    spl: 0.25,
                })
                .collect(),
            chosen,
        }
    }

    fn write_selection(results: &std::path::Path, name: &str, selection: &Selection) {
        let path = RunDir::new(results.join("runs").join(name)).selection_path();
        std::fs::write(path, serde_json::to_string(selection).unwrap()).unwrap();
    }

    #[test]
    fn the_last_checkpoint_comes_from_eval_last_or_from_a_selection_that_chose_it() {
        let tmp = temp_dir("priornav-last-checkpoint");
        let results = tmp.path();
        // Seed 1: selection chose an earlier checkpoint; its last one, 1 success of 4
        // (SPL 12.5%), is in eval-last.json. Selected: 3 of 4 (SPL 37.5%).
        write_run(
            results,
            "kitchen-a3c-s1",
            &["--model", "a3c", "--seed", "1"],
            Some(&report("A3C", Some(1), 3)),
        );
        write_selection(results, "kitchen-a3c-s1", &selection(1, 3));
        let mut last = report("A3C", Some(1), 1);
        last.settings
            .retain(|s| s.setting == LAST_CHECKPOINT_SETTING);
        last.save(&RunDir::new(results.join("runs/kitchen-a3c-s1")).last_checkpoint_report_path())
            .unwrap();
        // Seed 2: selection chose the last candidate, so its figures count twice.
        write_run(
            results,
            "kitchen-a3c-s2",
            &["--model", "a3c", "--seed", "2"],
            Some(&report("A3C", Some(2), 3)),
        );
        write_selection(results, "kitchen-a3c-s2", &selection(2, 3));
        // Seed 3: an earlier choice (at 2,000 frames) and no eval-last.json: no last
        // figure, but its selected frames count in the range.
        let mut early = report("A3C", Some(3), 4);
        early.frames_trained = Some(2000);
        write_run(
            results,
            "kitchen-a3c-s3",
            &["--model", "a3c", "--seed", "3"],
            Some(&early),
        );
        write_selection(results, "kitchen-a3c-s3", &selection(0, 3));
        // Unevaluated: counted nowhere.
        write_run(
            results,
            "kitchen-a3c-s4",
            &["--model", "a3c", "--seed", "4"],
            None,
        );
        // A method whose runs have no last figure gets a row of dashes.
        write_run(
            results,
            "kitchen-gcn-s1",
            &["--model", "gcn"],
            Some(&report("GCN", Some(1), 2)),
        );
        // Selected frames that print alike (1,000 and 1,001: "1k") are one figure.
        let mut later = report("GCN", Some(2), 2);
        later.frames_trained = Some(1001);
        write_run(
            results,
            "kitchen-gcn-s2",
            &["--model", "gcn", "--seed", "2"],
            Some(&later),
        );

        let table = last_checkpoint_table(&read_runs(results).unwrap()).unwrap();
        let row = |method: &str| {
            table
                .lines()
                .find(|l| l.starts_with(&format!("| kitchen | {method} |")))
                .unwrap_or_else(|| panic!("no {method} row in\n{table}"))
                .to_string()
        };
        // Seeds 1 and 2: selected 37.5 and 37.5 SPL (75 and 75 SR); last 12.5 and 37.5
        // (25 and 75 SR); selected at 1,000 frames (the fixture's) and 2,000 (seed 3).
        // Last minus selected: -25 and 0 SPL points, the four sign patterns all as
        // far from 0 (|sum| 25): sign-flip p = 1, floor 2/4. The scene-clustered
        // interval resamples the two runs together with their two checkpoints.
        assert_eq!(
            row("A3C"),
            "| kitchen | A3C | no | 2 of 3 | 1k-2k | 37.5 ± 0.0 / 75.0 ± 0.0 | \
             25.0 ± 17.7 / 50.0 ± 35.4 | -12.5 [-37.5, +0.0] | 1.000 (floor 0.500) | \
             -25.0 [-75.0, +0.0] | 1.000 (floor 0.500) |"
        );
        assert_eq!(
            row("GCN"),
            "| kitchen | GCN | no | 0 of 2 | 1k | - | - | - | - | - | - |"
        );
    }
    #[test]
    fn a_last_checkpoint_evaluated_on_other_episodes_is_refused() {
        let tmp = temp_dir("priornav-last-checkpoint-pairing");
        let results = tmp.path();
        write_run(
            results,
            "kitchen-a3c-s1",
            &["--model", "a3c", "--seed", "1"],
            Some(&report("A3C", Some(1), 3)),
        );
        write_selection(results, "kitchen-a3c-s1", &selection(1, 3));
        let mut last = report("A3C", Some(1), 1);
        last.settings
            .retain(|s| s.setting == LAST_CHECKPOINT_SETTING);
        last.eval_seed = 5;
        last.save(&RunDir::new(results.join("runs/kitchen-a3c-s1")).last_checkpoint_report_path())
            .unwrap();
        let error = last_checkpoint_table(&read_runs(results).unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            error.contains(
                "refusing to compare kitchen-a3c-s1 (eval-last.json) with kitchen-a3c-s1 \
                 (eval.json) on unseen-novel"
            ) && error.contains("eval seed 5 against 1"),
            "{error}"
        );
    }
}
