//! Table 3 of RESULTS.md: the knowledge-graph ablations (kitchen without stop, SPL on
//! unseen scenes with novel objects, as in the paper), read from a results directory's
//! runs.

use crate::eval::command::run_method_name;
use crate::eval::{EvalReport, EvalSetting, SceneSplit, canonical_method};
use sim::RoomType;
use sim::env::ObjectSplit;
use sim::graph::GraphVariant;
use std::fmt::Write as _;

use super::results::{RunRecord, setting_stats, stats_text};

/// The kitchen no-stop graph variants of Table 3, in its layout.
const DROP_FRACTIONS: [f32; 4] = [0.2, 0.4, 0.6, 0.8];

/// The setting Table 3 reports (the paper's 38.5 is kitchen unseen/novel SPL).
const ABLATION_SETTING: EvalSetting = EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel);

/// Kitchen, no-stop reports of one method name.
fn kitchen_reports<'a>(runs: &'a [RunRecord], method: &str) -> Vec<&'a EvalReport> {
    runs.iter()
        .filter(|r| r.config.room == RoomType::Kitchen && !r.config.with_stop)
        .filter(|r| canonical_method(&r.method()) == canonical_method(method))
        .filter_map(|r| r.report.as_ref())
        .collect()
}

/// Table 3: kitchen, no stop, SPL on unseen scenes / novel objects, for dropped
/// nodes and edges, plus the fully connected and random graphs.
pub fn ablation_table(runs: &[RunRecord]) -> String {
    let spl =
        |method: &str| setting_stats(&kitchen_reports(runs, method), ABLATION_SETTING, |s| s.spl);
    let mut out = String::from(
        "Table 3: knowledge-graph ablations, kitchen without stop. SPL (%) on unseen \
         scenes with novel objects (the paper's Table 3 and its 38.5 for the full graph \
         use this setting), one seed per cell unless n says otherwise; 0% is the mined \
         graph (Table 2's GCN kitchen runs).\n\n",
    );
    out.push_str("| Drop % | 0% | 20% | 40% | 60% | 80% |\n|---|---|---|---|---|---|\n");
    for (label, make) in [
        (
            "Objects",
            GraphVariant::DropNodes as fn(f32) -> GraphVariant,
        ),
        (
            "Relations",
            GraphVariant::DropEdges as fn(f32) -> GraphVariant,
        ),
    ] {
        let mut row = format!("| {label} | {} |", stats_text(spl("GCN")));
        for fraction in DROP_FRACTIONS {
            let method = run_method_name(learning::model::ModelKind::Gcn, &make(fraction));
            let _ = write!(row, " {} |", stats_text(spl(&method)));
        }
        out.push_str(&row);
        out.push('\n');
    }
    let random: Vec<&EvalReport> = runs
        .iter()
        .filter(|r| r.config.room == RoomType::Kitchen && !r.config.with_stop)
        .filter(|r| matches!(r.config.graph, GraphVariant::Random { .. }))
        .filter(|r| r.config.model == learning::model::ModelKind::Gcn)
        .filter_map(|r| r.report.as_ref())
        .collect();
    // The single-seed ablations are seed 1: the mined graph's seed-1 run is their
    // like-for-like reference.
    let mined_seed_1: Vec<&EvalReport> = kitchen_reports(runs, "GCN")
        .into_iter()
        .filter(|r| r.seed == Some(1))
        .collect();
    let _ = write!(
        out,
        "\nMined graph, seed 1 alone (the seed of the single-seed ablations): SPL {}.\n",
        stats_text(setting_stats(&mined_seed_1, ABLATION_SETTING, |s| s.spl))
    );
    let _ = write!(
        out,
        "\nFully connected graph: SPL {}. Random graph: SPL {} (paper: 32.5 and 30.1 ± 0.6 \
         against 38.5 for its knowledge graph).\n",
        stats_text(spl(&run_method_name(
            learning::model::ModelKind::Gcn,
            &GraphVariant::FullyConnected
        ))),
        stats_text(setting_stats(&random, ABLATION_SETTING, |s| s.spl)),
    );

    // All four settings per variant, SPL / SR.
    out.push_str(
        "\nEvery ablation run on the four settings, SPL / SR (%), mean over its seeds:\n\n\
         | Graph | Seeds | Seen, known | Seen, novel | Unseen, known | Unseen, novel |\n\
         |---|---|---|---|---|---|\n",
    );
    let mut groups: Vec<(String, Vec<&EvalReport>)> =
        vec![("mined".into(), kitchen_reports(runs, "GCN"))];
    for make in [GraphVariant::DropNodes, GraphVariant::DropEdges] {
        for fraction in DROP_FRACTIONS {
            let variant = make(fraction);
            let method = run_method_name(learning::model::ModelKind::Gcn, &variant);
            groups.push((variant.to_string(), kitchen_reports(runs, &method)));
        }
    }
    let full = GraphVariant::FullyConnected;
    groups.push((
        full.to_string(),
        kitchen_reports(
            runs,
            &run_method_name(learning::model::ModelKind::Gcn, &full),
        ),
    ));
    groups.push(("random (seed = run seed)".into(), random));
    for (label, reports) in groups {
        let mut row = format!("| {label} | {} |", reports.len());
        for setting in EvalSetting::PAPER {
            let spl = setting_stats(&reports, setting, |s| s.spl);
            let sr = setting_stats(&reports, setting, |s| s.success_rate);
            match (spl, sr) {
                (Some(spl), Some(sr)) => {
                    let _ = write!(row, " {:.1} / {:.1} |", spl.mean, sr.mean);
                }
                _ => row.push_str(" not run |"),
            }
        }
        out.push_str(&row);
        out.push('\n');
    }
    out
}

/// Where a graph variant's row goes in [`graph_variant_tables`]: the mined graph, its
/// identity control, dropped nodes then dropped edges by fraction, the fully
/// connected graph, the random graphs.
fn variant_order(variant: &GraphVariant) -> (u8, u32) {
    match *variant {
        GraphVariant::Mined => (0, 0),
        GraphVariant::Identity => (1, 0),
        GraphVariant::DropNodes(fraction) => (2, (fraction * 1000.0).round() as u32),
        GraphVariant::DropEdges(fraction) => (3, (fraction * 1000.0).round() as u32),
        GraphVariant::FullyConnected => (4, 0),
        GraphVariant::Random { .. } => (5, 0),
    }
}

/// A variant's row label; the random graphs (one per run seed) share one row.
fn variant_label(variant: &GraphVariant) -> String {
    match variant {
        GraphVariant::Random { .. } => "random (seed = run seed)".into(),
        other => other.to_string(),
    }
}

/// One row of [`graph_variant_tables`]: a graph's label, its place in the table
/// ([`variant_order`]) and its evaluated runs.
type GraphRow<'a> = (String, (u8, u32), Vec<&'a RunRecord>);

/// Every graph model's ablations with the statistics of the comparisons: for each
/// model, room and Stop setting with evaluated runs on a graph other than the mined
/// one and its identity control, one row per graph (the random graphs pooled) with
/// its seeds, its unseen/novel and unseen/known SPL and SR, and its difference from
/// the mined graph on unseen/novel, per metric: the 95% intervals of the episode-level
/// and the scene-clustered paired hierarchical bootstraps, Welch's p and the exact
/// permutation p over seed means. Runs on a user's graph file are left out (their
/// "mined" graph is another graph). An error names the runs when two of them were not
/// evaluated on the same episodes.
pub fn graph_variant_tables(runs: &[RunRecord]) -> anyhow::Result<String> {
    use super::comparisons::{Metric, compare_setting, difference_text, p_values_text, selected};
    let novel = ABLATION_SETTING;
    let known = EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Known);
    type Key = (learning::model::ModelKind, RoomType, bool);
    let mut groups: Vec<(Key, Vec<GraphRow>)> = Vec::new();
    for run in runs {
        let config = &run.config;
        if run.report.is_none() {
            continue;
        }
        if !config.model.uses_graph() || config.graph_file.is_some() {
            continue;
        }
        let key = (config.model, config.room, config.with_stop);
        let rows = match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, rows)) => rows,
            None => {
                groups.push((key, Vec::new()));
                &mut groups.last_mut().expect("just pushed").1
            }
        };
        let label = variant_label(&config.graph);
        match rows.iter_mut().find(|(l, _, _)| *l == label) {
            Some((_, _, members)) => members.push(run),
            None => rows.push((label, variant_order(&config.graph), vec![run])),
        }
    }
    let mut out = String::new();
    for ((model, room, with_stop), mut rows) in groups {
        // Only the mined graph and its identity control: the comparisons above hold it.
        if rows.iter().all(|(_, order, _)| order.0 <= 1) {
            continue;
        }
        rows.sort_by_key(|(_, order, _)| *order);
        let mined: Vec<&RunRecord> = rows
            .iter()
            .find(|(_, order, _)| order.0 == 0)
            .map(|(_, _, members)| members.clone())
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "**{}, {room}, {}**: SPL / SR (%) mean ± std over seeds; the differences are \
             unseen/novel, this graph minus the mined graph, in points with the 95% \
             intervals of the episode-level bootstrap and of the scene-clustered one \
             (\"scenes\"); the p-values are Welch's and the exact permutation test's over \
             the seeds' means of the column's metric (for a graph with one seed the \
             intervals hold only the episodes' and scenes' noise, not the seeds').\n\n\
             | graph | seeds | unseen/novel SPL | unseen/novel SR | unseen/known SPL | \
             SPL vs mined [95% CI] | SPL p | SR vs mined [95% CI] | SR p |\n\
             |---|---|---|---|---|---|---|---|---|",
            model.label(),
            if with_stop {
                "with Stop"
            } else {
                "without Stop"
            },
        );
        for (label, order, members) in &rows {
            let mut cells = Vec::new();
            if order.0 == 0 {
                cells.extend([
                    "reference".to_string(),
                    String::new(),
                    String::new(),
                    String::new(),
                ]);
            } else {
                match compare_setting(&selected(members), &selected(&mined), novel)? {
                    Some((spl, sr)) => {
                        for c in [spl, sr] {
                            cells.push(difference_text(&c));
                            cells.push(p_values_text(&c));
                        }
                    }
                    None => cells.extend(["-".to_string(), "-".into(), "-".into(), "-".into()]),
                }
            }
            let reports: Vec<&EvalReport> =
                members.iter().filter_map(|r| r.report.as_ref()).collect();
            let stats = |setting, metric: Metric| {
                stats_text(setting_stats(&reports, setting, |s| metric.of_setting(s)))
            };
            let _ = writeln!(
                out,
                "| {label} | {} | {} | {} | {} | {} |",
                members.len(),
                stats(novel, Metric::Spl),
                stats(novel, Metric::Sr),
                stats(known, Metric::Spl),
                cells.join(" | "),
            );
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::test_runs::{report, temp_dir, write_run};
    use super::*;

    #[test]
    fn every_graph_models_ablations_are_compared_with_its_mined_graph_with_intervals() {
        let tmp = temp_dir("results-variants");
        let results = tmp.path();
        let model = ["--model", "tc-gcn-self", "--stop"];
        for (seed, mined, random) in [(1, 4, 1), (2, 3, 2)] {
            let seed_text = seed.to_string();
            let mut flags = model.to_vec();
            flags.extend(["--seed", &seed_text]);
            write_run(
                results,
                &format!("kitchen-tc-gcn-self-stop-s{seed}"),
                &flags,
                Some(&report("TC-GCN-self", Some(seed), mined)),
            );
            let graph = format!("random:{seed}");
            flags.extend(["--graph", &graph]);
            write_run(
                results,
                &format!("kitchen-tc-gcn-self-random-stop-s{seed}"),
                &flags,
                Some(&report("TC-GCN-self random", Some(seed), random)),
            );
        }
        let mut flags = model.to_vec();
        flags.extend(["--seed", "1", "--graph", "full"]);
        write_run(
            results,
            "kitchen-tc-gcn-self-full-stop-s1",
            &flags,
            Some(&report("TC-GCN-self full", Some(1), 2)),
        );
        // Only the mined graph and its identity control: no ablation table.
        let mut flags = vec!["--model", "tc-gcn", "--stop", "--graph", "identity"];
        write_run(
            results,
            "kitchen-tc-gcn-identity-stop-s1",
            &flags,
            Some(&report("TC-GCN identity", Some(1), 2)),
        );
        flags.truncate(3);
        write_run(
            results,
            "kitchen-tc-gcn-stop-s1",
            &flags,
            Some(&report("TC-GCN", Some(1), 4)),
        );

        let table =
            graph_variant_tables(&crate::reporting::results::read_runs(results).unwrap()).unwrap();
        assert!(
            table.contains("**TC-GCN-self, kitchen, with Stop**"),
            "{table}"
        );
        assert!(!table.contains("**TC-GCN, kitchen"), "{table}");
        // The mined graph: SPL 50 and 37.5, SR 100 and 75; the random graphs pooled
        // over their two seeds (SPL 12.5 and 25), 25 points behind; Welch's p and the
        // permutation p (2/6, its floor) are those of the claim table's test (the
        // same numbers the other way round), each named by its metric's column.
        assert!(
            table.contains(
                "| mined | 2 | 43.8 ± 8.8 (n=2) | 87.5 ± 17.7 (n=2) | 43.8 ± 8.8 (n=2) | reference |  |  |  |"
            ),
            "{table}"
        );
        assert!(
            table.contains("| SPL vs mined [95% CI] | SPL p | SR vs mined [95% CI] | SR p |"),
            "{table}"
        );
        let random = table
            .lines()
            .find(|l| l.starts_with("| random (seed = run seed) | 2 | 18.8 ± 8.8 (n=2) |"))
            .unwrap_or_else(|| panic!("{table}"));
        assert!(
            random.ends_with(
                "| -25.0 [-50.0, +0.0]; scenes [-50.0, +0.0] | Welch 0.106; permutation 0.333 (floor 0.333) \
                 | -50.0 [-100.0, +0.0]; scenes [-100.0, +0.0] | Welch 0.106; permutation 0.333 (floor 0.333) |"
            ),
            "{random}"
        );
        // One seed of the full graph (SR 50) against the mined graph's two (100, 75):
        // Welch undefined; the permutation test's 3 relabellings have |difference|
        // 0.375, 0.375 and 0: p = 2/3, floor 1/3. Rows in graph order.
        let full = table
            .lines()
            .find(|l| l.starts_with("| full | 1 | 25.0 | 50.0 | 25.0 | -18.8 ["))
            .unwrap_or_else(|| panic!("{table}"));
        assert!(
            full.ends_with("| Welch -; permutation 0.667 (floor 0.333) |"),
            "{full}"
        );
        assert!(table.find("| mined").unwrap() < table.find("| full").unwrap());
        assert!(table.find("| full").unwrap() < table.find("| random").unwrap());
        assert!(graph_variant_tables(&[]).unwrap().is_empty());
    }
}
