//! The replication's registered analysis (docs/PREREGISTRATION.md), computed exactly
//! as registered and nothing else: on the bathroom of `anchor-spread-bathroom` with
//! Stop, unseen scenes, novel targets, training starts, seeds 1-5 of each method,
//!
//! - D1 = TC-GCN-self minus A3C-scores and D2 = TC-GCN-self minus TC-GCN-self on the
//!   identity graph, on SR and on SPL, each with the scene-clustered paired bootstrap
//!   interval and the exact permutation p over seed means (`inference::compare`);
//! - H1: D1 on SR is at least [`SMALLEST_GAIN`] (20 points), its scene-clustered
//!   interval excludes 0 and its permutation p is below [`ALPHA`];
//! - H2: D2 on SR is at least half of D1 on SR, its scene-clustered interval excludes
//!   0 and its permutation p is below [`ALPHA`];
//! - the outcome: replicated (H1 and H2), a gain without the graph (H1 only), or a
//!   failed replication (not H1).
//!
//! Until every registered run has its evaluation the analysis is not computed: the
//! section says how many runs are in, so that no partial figure is read as the
//! registered one.

use super::comparisons::{Evaluated, compare_setting, permutation_text, selected};
use super::inference::Comparison;
use super::results::RunRecord;
use crate::eval::{EvalSetting, SceneSplit};
use anyhow::Result;
use learning::model::ModelKind;
use sim::RoomType;
use sim::env::ObjectSplit;
use sim::graph::GraphVariant;
use sim::world::WorldVersion;
use std::fmt::Write as _;

/// The registered world and room (with Stop).
pub const WORLD: WorldVersion = WorldVersion::AnchorSpreadBathroom;
pub const ROOM: RoomType = RoomType::Bathroom;
/// The registered seeds of every method.
pub const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
/// The registered budget per run.
pub const FRAMES: u64 = 8_000_000;
/// H1's smallest effect that counts: 20 SR points, as a fraction.
pub const SMALLEST_GAIN: f64 = 0.20;
/// The share of D1 the identity graph must lose for H2.
pub const SHARE_LOST: f64 = 0.5;
/// The tests' level.
pub const ALPHA: f64 = 0.05;

/// The primary outcome's setting: unseen scenes, novel targets, training starts.
pub fn setting() -> EvalSetting {
    EvalSetting::new(SceneSplit::Unseen, ObjectSplit::Novel)
}

/// The three methods the primary outcome compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arm {
    TcGcnSelf,
    A3cScores,
    Identity,
}

impl Arm {
    pub const ALL: [Arm; 3] = [Arm::TcGcnSelf, Arm::A3cScores, Arm::Identity];

    pub fn label(self) -> &'static str {
        match self {
            Arm::TcGcnSelf => "TC-GCN-self",
            Arm::A3cScores => "A3C-scores",
            Arm::Identity => "TC-GCN-self identity",
        }
    }

    /// Whether `run` is one of this arm's registered runs (world, room, Stop, budget,
    /// model, graph, seed).
    fn holds(self, run: &RunRecord) -> bool {
        let c = &run.config;
        let (kind, graph) = match self {
            Arm::TcGcnSelf => (ModelKind::TcGcnSelf, GraphVariant::Mined),
            Arm::A3cScores => (ModelKind::A3cScores, GraphVariant::Mined),
            Arm::Identity => (ModelKind::TcGcnSelf, GraphVariant::Identity),
        };
        c.world.version == WORLD
            && c.room == ROOM
            && c.with_stop
            && c.frames == FRAMES
            && c.model == kind
            && (c.graph == graph || !kind.uses_graph())
            && c.graph_file.is_none()
            && SEEDS.contains(&c.seed)
    }
}

/// What the registered analysis found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// H1 and H2 hold.
    Replicated,
    /// H1 holds, H2 does not.
    GainWithoutGraph,
    /// H1 does not hold.
    Failed,
}

impl Outcome {
    pub fn text(self) -> &'static str {
        match self {
            Outcome::Replicated => "**replicated** (H1 and H2 hold)",
            Outcome::GainWithoutGraph => {
                "**a gain without the graph** (H1 holds, H2 does not): the kitchen's finding \
                 does not replicate as a finding about the knowledge graph"
            }
            Outcome::Failed => "**failed replication** (H1 does not hold)",
        }
    }
}

/// A registered test's p: the permutation p (`1.0` where the test could not run, which
/// fails it).
fn permutation_p(c: &Comparison) -> f64 {
    c.permutation.map_or(1.0, |p| p.p)
}

/// H1 on D1's SR comparison.
pub fn h1(d1_sr: &Comparison) -> bool {
    d1_sr.difference >= SMALLEST_GAIN && d1_sr.decided_by_scenes() && permutation_p(d1_sr) < ALPHA
}

/// H2 on D2's SR comparison, given D1's.
pub fn h2(d1_sr: &Comparison, d2_sr: &Comparison) -> bool {
    d2_sr.difference >= SHARE_LOST * d1_sr.difference
        && d2_sr.decided_by_scenes()
        && permutation_p(d2_sr) < ALPHA
}

/// The outcome the registration assigns to D1 and D2 on SR.
pub fn outcome(d1_sr: &Comparison, d2_sr: &Comparison) -> Outcome {
    match (h1(d1_sr), h2(d1_sr, d2_sr)) {
        (true, true) => Outcome::Replicated,
        (true, false) => Outcome::GainWithoutGraph,
        (false, _) => Outcome::Failed,
    }
}

/// The registered analysis of `runs`, once complete.
pub struct Analysis {
    /// (SPL, SR) of D1 and of D2.
    pub d1: (Comparison, Comparison),
    pub d2: (Comparison, Comparison),
    pub outcome: Outcome,
}

/// The registered runs of `arm` among `runs` that have their evaluation.
fn evaluated<'a>(runs: &[&'a RunRecord], arm: Arm) -> Vec<&'a RunRecord> {
    runs.iter()
        .copied()
        .filter(|run| arm.holds(run) && run.report.is_some())
        .collect()
}

/// Whether `runs` hold any of the registered runs (finished or not).
pub fn applies(runs: &[&RunRecord]) -> bool {
    runs.iter()
        .any(|run| Arm::ALL.iter().any(|arm| arm.holds(run)))
}

/// How many registered runs of each arm are evaluated: `TC-GCN-self 2 of 5, ...`.
pub fn progress(runs: &[&RunRecord]) -> String {
    Arm::ALL
        .iter()
        .map(|&arm| {
            format!(
                "{} {} of {}",
                arm.label(),
                evaluated(runs, arm).len(),
                SEEDS.len()
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The analysis, `None` until every arm has an evaluated run for every registered
/// seed; an error where the runs were not evaluated on the same episodes.
pub fn analyse(runs: &[&RunRecord]) -> Result<Option<Analysis>> {
    let arms: Vec<Vec<&RunRecord>> = Arm::ALL.iter().map(|&a| evaluated(runs, a)).collect();
    if arms.iter().any(|runs| runs.len() < SEEDS.len()) {
        return Ok(None);
    }
    let arm = |i: usize| -> Vec<Evaluated> { selected(&arms[i]) };
    let (ours, scores, identity) = (arm(0), arm(1), arm(2));
    let (Some(d1), Some(d2)) = (
        compare_setting(&ours, &scores, setting())?,
        compare_setting(&ours, &identity, setting())?,
    ) else {
        return Ok(None);
    };
    let outcome = outcome(&d1.1, &d2.1);
    Ok(Some(Analysis { d1, d2, outcome }))
}

fn points(value: f64) -> String {
    format!("{:+.1}", 100.0 * value)
}

fn row(out: &mut String, name: &str, metric: &str, c: &Comparison) {
    let _ = writeln!(
        out,
        "| {name} | {metric} | {} | [{}, {}] | {} | [{}, {}] | {} | {} vs {} |",
        points(c.difference),
        points(c.scene_ci_low),
        points(c.scene_ci_high),
        permutation_text(c.permutation),
        points(c.ci_low),
        points(c.ci_high),
        super::comparisons::p_text(c),
        c.n_a,
        c.n_b,
    );
}

/// The section's Markdown: the registered analysis, or how many registered runs are
/// in while it is incomplete.
pub fn section(runs: &[&RunRecord], heading: &str) -> Result<String> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{heading} The pre-registered analysis (docs/PREREGISTRATION.md)\n\n\
         Registered before any learned model trained in this world. World \
         `anchor-spread-bathroom`, bathroom with Stop, {} frames per run, seeds 1-5; \
         unseen scenes (26-30), novel targets (SoapBar, Towel, SprayBottle, Watch), \
         training starts. D1 = TC-GCN-self minus A3C-scores, D2 = TC-GCN-self minus \
         TC-GCN-self on the identity graph, in points (SR %, SPL x 100). H1: D1 on SR \
         ≥ +20, its scene-clustered interval excludes 0, permutation p < 0.05. H2: D2 \
         on SR ≥ half of D1 on SR, its scene-clustered interval excludes 0, \
         permutation p < 0.05.\n",
        FRAMES
    );
    let Some(analysis) = analyse(runs)? else {
        let _ = writeln!(
            out,
            "Not yet computed: the registered runs evaluated so far are {}. The analysis \
             is reported when every one is in; the tables below show what has finished, \
             with its n.\n",
            progress(runs)
        );
        return Ok(out);
    };
    let _ = writeln!(
        out,
        "| difference | metric | value | scene-clustered 95% CI | permutation p (floor) \
         | episode-level 95% CI | Welch p | n |\n|---|---|---|---|---|---|---|---|"
    );
    row(
        &mut out,
        "D1: TC-GCN-self − A3C-scores",
        "SR",
        &analysis.d1.1,
    );
    row(
        &mut out,
        "D1: TC-GCN-self − A3C-scores",
        "SPL",
        &analysis.d1.0,
    );
    row(&mut out, "D2: TC-GCN-self − identity", "SR", &analysis.d2.1);
    row(
        &mut out,
        "D2: TC-GCN-self − identity",
        "SPL",
        &analysis.d2.0,
    );
    let yes_no = |b: bool| if b { "holds" } else { "does not hold" };
    let _ = writeln!(
        out,
        "\nH1 {}; H2 {}. Outcome, as registered: {}.\n",
        yes_no(h1(&analysis.d1.1)),
        yes_no(h2(&analysis.d1.1, &analysis.d2.1)),
        analysis.outcome.text()
    );
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reporting::inference::Permutation;

    fn comparison(difference: f64, scene_ci: (f64, f64), p: f64) -> Comparison {
        Comparison {
            difference,
            ci_low: scene_ci.0,
            ci_high: scene_ci.1,
            scene_ci_low: scene_ci.0,
            scene_ci_high: scene_ci.1,
            welch_p: Some(p),
            permutation: Some(Permutation {
                p,
                floor: 2.0 / 252.0,
                relabellings: 252,
            }),
            n_a: 5,
            n_b: 5,
            scenes: 5,
        }
    }

    #[test]
    fn h1_needs_twenty_points_an_interval_above_zero_and_a_small_permutation_p() {
        assert!(h1(&comparison(0.20, (0.05, 0.35), 0.008)));
        assert!(!h1(&comparison(0.199, (0.05, 0.35), 0.008)), "below +20");
        assert!(
            !h1(&comparison(0.30, (-0.01, 0.5), 0.008)),
            "interval has 0"
        );
        assert!(!h1(&comparison(0.30, (0.1, 0.5), 0.05)), "p not below 0.05");
        let mut untested = comparison(0.30, (0.1, 0.5), 0.008);
        untested.permutation = None;
        assert!(!h1(&untested), "no permutation test, no H1");
    }

    #[test]
    fn h2_needs_the_identity_graph_to_lose_half_of_the_gain() {
        let d1 = comparison(0.40, (0.2, 0.6), 0.008);
        assert!(h2(&d1, &comparison(0.20, (0.05, 0.35), 0.008)));
        assert!(
            !h2(&d1, &comparison(0.19, (0.05, 0.35), 0.008)),
            "under half"
        );
        assert!(!h2(&d1, &comparison(0.30, (-0.05, 0.6), 0.008)), "interval");
        assert!(!h2(&d1, &comparison(0.30, (0.1, 0.6), 0.06)), "p");
    }

    #[test]
    fn the_outcome_follows_the_registration() {
        let gain = comparison(0.40, (0.2, 0.6), 0.008);
        let graph = comparison(0.30, (0.1, 0.5), 0.008);
        let none = comparison(0.05, (-0.1, 0.2), 0.6);
        assert_eq!(outcome(&gain, &graph), Outcome::Replicated);
        assert_eq!(outcome(&gain, &none), Outcome::GainWithoutGraph);
        assert_eq!(outcome(&none, &graph), Outcome::Failed);
        assert_eq!(outcome(&none, &none), Outcome::Failed);
    }
}
