//! RESULTS.md's first screen: the findings in one short table, generated from the
//! runs of the main results directory (world v2) and of its appendices (the positive
//! control's kitchen, `anchor-spread`; its registered replication,
//! `anchor-spread-bathroom`), then the hand-written paragraph of
//! `<results>/summary.md`. Every row is one comparison on unseen scenes with novel
//! targets (training starts), on SR: the difference in points with its
//! scene-clustered 95% interval, the exact permutation p with its floor, and n.

use super::comparisons::{Evaluated, compare_setting, interval_text, permutation_text, selected};
use super::inference::Comparison;
use super::preregistered;
use super::results::RunRecord;
use crate::eval::canonical_method;
use anyhow::Result;
use sim::RoomType;
use sim::world::WorldVersion;
use std::fmt::Write as _;

/// One finding: `a` against `b` in `room` (with Stop when any such runs exist, else
/// without) of the runs of `world`.
struct Finding {
    setting: &'static str,
    world: WorldVersion,
    room: RoomType,
    a: &'static str,
    b: &'static str,
}

/// The findings, in table order: the positive control's two comparisons, then the
/// paper's claim in each room of world v2. (The replication's rows come from
/// [`preregistered::analyse`], which applies the registered run filter.)
const FINDINGS: [Finding; 6] = [
    Finding {
        setting: "positive control (anchor-spread kitchen)",
        world: WorldVersion::AnchorSpread,
        room: RoomType::Kitchen,
        a: "TC-GCN-self",
        b: "A3C-scores",
    },
    Finding {
        setting: "positive control (anchor-spread kitchen)",
        world: WorldVersion::AnchorSpread,
        room: RoomType::Kitchen,
        a: "TC-GCN-self",
        b: "TC-GCN-self identity",
    },
    Finding {
        setting: "world v2",
        world: WorldVersion::V2,
        room: RoomType::Kitchen,
        a: "GCN",
        b: "A3C-scores",
    },
    Finding {
        setting: "world v2",
        world: WorldVersion::V2,
        room: RoomType::LivingRoom,
        a: "GCN",
        b: "A3C-scores",
    },
    Finding {
        setting: "world v2",
        world: WorldVersion::V2,
        room: RoomType::Bedroom,
        a: "GCN",
        b: "A3C-scores",
    },
    Finding {
        setting: "world v2",
        world: WorldVersion::V2,
        room: RoomType::Bathroom,
        a: "GCN",
        b: "A3C-scores",
    },
];

/// The evaluated runs of `method` among `runs` in `world` and `room`, with or without
/// Stop.
fn runs_of<'a>(
    runs: &[&'a RunRecord],
    world: WorldVersion,
    room: RoomType,
    with_stop: bool,
    method: &str,
) -> Vec<&'a RunRecord> {
    runs.iter()
        .copied()
        .filter(|r| r.config.world.version == world && r.config.room == room)
        .filter(|r| r.config.with_stop == with_stop && r.report.is_some())
        .filter(|r| canonical_method(&r.method()) == canonical_method(method))
        .collect()
}

/// A finding's SR comparison and whether it is with Stop; `None` where one side has
/// no evaluated run.
fn compare(runs: &[&RunRecord], f: &Finding) -> Result<Option<(bool, Comparison)>> {
    for with_stop in [true, false] {
        let a: Vec<Evaluated> = selected(&runs_of(runs, f.world, f.room, with_stop, f.a));
        let b: Vec<Evaluated> = selected(&runs_of(runs, f.world, f.room, with_stop, f.b));
        if a.is_empty() || b.is_empty() {
            continue;
        }
        if let Some((_, sr)) = compare_setting(&a, &b, preregistered::setting())? {
            return Ok(Some((with_stop, sr)));
        }
    }
    Ok(None)
}

fn row(out: &mut String, setting: &str, room: &str, comparison: &str, c: &Comparison) {
    let _ = writeln!(
        out,
        "| {setting} | {room} | {comparison} | {:+.1} | {} | {} | {} vs {} |",
        100.0 * c.difference,
        interval_text(c.scene_ci_low, c.scene_ci_high),
        permutation_text(c.permutation),
        c.n_a,
        c.n_b
    );
}

/// The first screen: the findings table over `runs` (every results directory's runs
/// together) and `paragraph` (summary.md, may be empty). Empty when no finding has
/// runs, so results directories of one world alone get no summary.
pub fn findings(runs: &[&RunRecord], paragraph: &str) -> Result<String> {
    let mut table = String::new();
    for f in &FINDINGS {
        if let Some((with_stop, c)) = compare(runs, f)? {
            let room = format!("{}{}", f.room, if with_stop { ", Stop" } else { "" });
            row(
                &mut table,
                f.setting,
                &room,
                &format!("{} − {}", f.a, f.b),
                &c,
            );
        }
        // The replication's rows follow the positive control's.
        if f.b == "TC-GCN-self identity" {
            replication_rows(runs, &mut table)?;
        }
    }
    if table.is_empty() {
        return Ok(String::new());
    }
    let mut out = String::from("## The answer on one screen\n\n");
    out.push_str(
        "Unseen scenes, novel targets, training starts; SR difference in points, its \
         95% interval from the scene-clustered paired bootstrap (test scenes, episodes \
         within them, seeds), the exact permutation p over seed means with its floor, \
         and n (seeds per method). The full tables follow; every comparison there has \
         SPL as well.\n\n\
         | setting | room | comparison | SR difference | 95% CI, scene-clustered | \
         permutation p (floor) | n |\n|---|---|---|---|---|---|---|\n",
    );
    out.push_str(&table);
    out.push('\n');
    if !paragraph.trim().is_empty() {
        out.push_str(paragraph.trim_end());
        out.push_str("\n\n");
    }
    Ok(out)
}

/// The replication's two registered SR rows, or one row saying how many of its runs
/// are in.
fn replication_rows(runs: &[&RunRecord], table: &mut String) -> Result<()> {
    // From the world's first run on (the calibration's), so that the row says where
    // the registered runs stand before they exist.
    if !runs.iter().any(|r| {
        r.config.world.version == preregistered::WORLD && r.config.room == preregistered::ROOM
    }) {
        return Ok(());
    }
    let setting = "replication, registered (anchor-spread-bathroom)";
    match preregistered::analyse(runs)? {
        Some(analysis) => {
            row(
                table,
                setting,
                "bathroom, Stop",
                "TC-GCN-self − A3C-scores (D1)",
                &analysis.d1.1,
            );
            row(
                table,
                setting,
                "bathroom, Stop",
                "TC-GCN-self − TC-GCN-self identity (D2)",
                &analysis.d2.1,
            );
            let _ = writeln!(
                table,
                "| {setting} | bathroom, Stop | outcome | {} | | | |",
                analysis.outcome.text()
            );
        }
        None => {
            let _ = writeln!(
                table,
                "| {setting} | bathroom, Stop | D1, D2 | in progress: {} | | | |",
                preregistered::progress(runs)
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reporting::results::read_runs;
    use crate::reporting::test_runs::{report, temp_dir, write_run};

    #[test]
    fn the_first_screen_has_a_row_per_finding_with_runs_and_says_where_the_replication_stands() {
        let dir = temp_dir("summary");
        let results = dir.path();
        assert_eq!(findings(&[], "").unwrap(), "", "no runs, no summary");
        for seed in [1u64, 2] {
            let gcn = report("GCN", Some(seed), 3);
            let scores = report("A3C-scores", Some(seed), 1);
            let s = seed.to_string();
            write_run(
                results,
                &format!("kitchen-gcn-s{seed}"),
                &["--model", "gcn", "--seed", &s],
                Some(&gcn),
            );
            write_run(
                results,
                &format!("kitchen-a3c-scores-s{seed}"),
                &["--model", "a3c-scores", "--seed", &s],
                Some(&scores),
            );
        }
        let runs = read_runs(results).unwrap();
        let refs: Vec<&RunRecord> = runs.iter().collect();
        let text = findings(&refs, "The paragraph.").unwrap();
        // 3 of 4 against 1 of 4 successes: +50 points, without Stop (no Stop runs).
        assert!(
            text.contains("| world v2 | kitchen | GCN − A3C-scores | +50.0 |"),
            "{text}"
        );
        assert!(text.contains("2 vs 2"), "{text}");
        assert!(text.trim_end().ends_with("The paragraph."), "{text}");
        assert!(!text.contains("replication"), "no run of its world yet");
        // A calibration run of the replication's world: the row says none is in.
        write_run(
            results,
            "bathroom-a3c-stop-s1",
            &[
                "--world",
                "anchor-spread-bathroom",
                "--room",
                "bathroom",
                "--stop",
            ],
            None,
        );
        let runs = read_runs(results).unwrap();
        let refs: Vec<&RunRecord> = runs.iter().collect();
        let text = findings(&refs, "").unwrap();
        assert!(
            text.contains("in progress: TC-GCN-self 0 of 5, A3C-scores 0 of 5"),
            "{text}"
        );
    }
}
