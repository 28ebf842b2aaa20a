//! Tests of the evaluation protocol: metric aggregation on hand-built records and
//! reports, the fixed episode lists, the random baseline's plausibility, and an
//! oracle that follows the shortest path and must score SR = SPL = 100% (which shows
//! the evaluator counts actions and successes correctly), at any batch size.

use learner::eval::{
    AverageCell, EpisodeActor, EpisodeSpec, EvalError, EvalOptions, EvalProtocol, EvalReport,
    EvalSetting, MeanStd, SEEN_EVAL_SCENES, SceneSet, SceneSplit, SettingResult, StartRule, Table,
    TableCell, TableEntry, aggregate, draw_episode_specs, episode_specs, evaluate,
    evaluate_random_baseline, evaluate_with, markdown_table, plain_table,
};
use learning::model::Policy;
use rand_chacha::ChaCha8Rng;
use sim::RoomType;
use sim::action::Action;
use sim::catalog::names;
use sim::env::{Env, EnvConfig, ObjectSplit};
use sim::generator::DEFAULT_WORLD_SEED;
use sim::metrics::EpisodeRecord;
use sim::scene::Cell;
use std::sync::OnceLock;
use std::time::Instant;

/// The environment of these tests: the default world (v2), Stop or not.
fn env_config(with_stop: bool) -> sim::env::EnvConfig {
    runtime::setup::env_config(with_stop, &sim::world::WorldConfig::default())
}

const SEEN_KNOWN: EvalSetting = EvalSetting::PAPER[0];
const UNSEEN_NOVEL: EvalSetting = EvalSetting::PAPER[3];

/// The kitchen scenes of a split, compiled once for the whole test binary.
fn kitchen(scenes: SceneSplit) -> &'static SceneSet {
    static SEEN: OnceLock<SceneSet> = OnceLock::new();
    static UNSEEN: OnceLock<SceneSet> = OnceLock::new();
    let cell = match scenes {
        SceneSplit::Seen => &SEEN,
        SceneSplit::Unseen => &UNSEEN,
        SceneSplit::Validation => panic!("tests use seen and unseen kitchens only"),
    };
    cell.get_or_init(|| {
        SceneSet::generate(
            RoomType::Kitchen,
            scenes,
            DEFAULT_WORLD_SEED,
            &EnvConfig::default().world,
        )
        .expect("kitchen scenes compile")
    })
}

fn specs(setting: EvalSetting, per_scene: usize, eval_seed: u64) -> Vec<EpisodeSpec> {
    draw_episode_specs(
        kitchen(setting.scenes),
        setting.objects,
        setting.starts,
        per_scene,
        eval_seed,
    )
    .unwrap()
}

/// Follows the shortest path: the move whose successor is closest to seeing the
/// target, and Stop (with the stop action) once the target is visible.
struct ShortestPathOracle {
    with_stop: bool,
}

impl EpisodeActor for ShortestPathOracle {
    fn num_actions(&self) -> usize {
        Action::action_set(self.with_stop).len()
    }

    fn choose_actions(
        &mut self,
        envs: &[Env],
        _rngs: &mut [ChaCha8Rng],
        actions: &mut [usize],
    ) -> Result<(), EvalError> {
        for (env, action) in envs.iter().zip(actions.iter_mut()) {
            let world = env.world().expect("a running episode has a world");
            let (state, target) = (env.state(), env.target());
            if self.with_stop && world.is_visible(state, target) {
                *action = Action::Stop.index();
                continue;
            }
            *action = Action::ALL[..4]
                .iter()
                .min_by_key(|a| {
                    world
                        .shortest_path_len(world.successor(state, **a), target, false)
                        .unwrap_or(u32::MAX)
                })
                .expect("four moves")
                .index();
        }
        Ok(())
    }
}

fn record(success: bool, actions: u32, shortest: u32) -> EpisodeRecord {
    EpisodeRecord {
        success,
        actions,
        shortest,
        target: names::Mug,
        scene_index: 3,
    }
}

fn report(
    room: RoomType,
    method: &str,
    seed: Option<u64>,
    with_stop: bool,
    settings: Vec<SettingResult>,
) -> EvalReport {
    EvalReport {
        room,
        method: method.to_string(),
        seed,
        with_stop,
        frames_trained: seed.map(|_| 1_000_000),
        eval_seed: 7,
        action_seed: 1,
        world_seed: DEFAULT_WORLD_SEED,
        scene_files: None,
        settings,
        provenance: None,
    }
}

fn close(actual: f64, expected: f64) -> bool {
    (actual - expected).abs() < 1e-9
}

#[test]
fn setting_metrics_match_hand_computed_values() {
    // SPL terms: 6/6 = 1, 5/10 = 0.5, failure 0, 4/5 = 0.8: SPL 2.3 / 4 = 0.575.
    let result = SettingResult::from_records(
        SEEN_KNOWN,
        vec![
            record(true, 6, 6),
            record(true, 10, 5),
            record(false, 100, 7),
            record(true, 5, 4),
        ],
    );
    assert_eq!(result.episodes, 4);
    assert!(close(result.success_rate, 0.75));
    assert!(close(result.spl, 0.575));
    assert!(close(result.mean_length, 121.0 / 4.0));
    assert!(close(result.mean_shortest, 22.0 / 4.0));
}

#[test]
fn aggregation_gives_mean_and_sample_std_over_three_seeds() {
    // Seed 1: SR 75%, SPL 57.5%. Seed 2: SR 50%, SPL 50%. Seed 3: SR 100%, SPL 25%.
    let seeds = [
        vec![
            record(true, 6, 6),
            record(true, 10, 5),
            record(false, 100, 7),
            record(true, 5, 4),
        ],
        vec![record(true, 4, 4), record(false, 100, 9)],
        vec![record(true, 8, 2)],
    ];
    let mut reports: Vec<EvalReport> = seeds
        .iter()
        .enumerate()
        .map(|(i, records)| {
            report(
                RoomType::Kitchen,
                "gcn",
                Some(i as u64 + 1),
                true,
                vec![SettingResult::from_records(SEEN_KNOWN, records.clone())],
            )
        })
        .collect();
    // One random-baseline report: a single sample, std 0, n = 1.
    reports.push(report(
        RoomType::Kitchen,
        "Random",
        None,
        true,
        vec![SettingResult::from_records(
            SEEN_KNOWN,
            vec![record(true, 20, 5), record(false, 3, 3)],
        )],
    ));
    let table = aggregate(&reports);

    let gcn = table
        .cell("GCN", RoomType::Kitchen, true, SEEN_KNOWN)
        .expect("GCN kitchen cell");
    // SR: mean 75, deviations 0, -25, 25: sqrt(1250 / 2) = 25.
    assert!(close(gcn.success_rate.mean, 75.0));
    assert!(close(gcn.success_rate.std, 25.0));
    assert_eq!(gcn.success_rate.n, 3);
    // SPL: mean (57.5 + 50 + 25) / 3 = 44.1667; sqrt(579.1667 / 2) = 17.01715.
    assert!((gcn.spl.mean - 44.166_666_7).abs() < 1e-6);
    assert!((gcn.spl.std - 17.017_148_2).abs() < 1e-6);

    let random = table
        .cell("random", RoomType::Kitchen, true, SEEN_KNOWN)
        .expect("random kitchen cell");
    assert!(close(random.spl.mean, 12.5) && close(random.success_rate.mean, 50.0));
    assert_eq!((random.spl.std, random.spl.n), (0.0, 1));
    assert!(
        table
            .cell("GCN", RoomType::Kitchen, false, SEEN_KNOWN)
            .is_none()
    );
    assert!(
        table
            .cell("A3C", RoomType::Kitchen, true, SEEN_KNOWN)
            .is_none()
    );

    let markdown = markdown_table(&table, true);
    assert!(
        markdown.contains("| GCN | 44.2 ± 17.0 / 75.0 ± 25.0 | not run | not run | not run | incomplete (1/4 rooms) |"),
        "GCN row missing or wrong in\n{markdown}"
    );
    assert!(
        markdown.contains(
            "| Seen scenes, known objects | Random | 12.5 ± 0.0 / 50.0 ± 0.0 (n=1) | not run |"
        ),
        "{markdown}"
    );
    assert!(
        markdown.contains("|  | A3C | not run | not run | not run | not run | not run |"),
        "{markdown}"
    );
    assert!(
        markdown.contains("|  | A3C-scores | not run | not run | not run | not run | not run |"),
        "every table has the A3C-scores control:\n{markdown}"
    );
    // Header, separator, 4 settings x every method (Random and the model registry's:
    // A3C, A3C-blind, A3C-scores, GCN, TC-GCN, TC-GCN-self).
    let methods = learner::eval::tables::table_methods().count();
    assert_eq!(methods, 7);
    let table_lines = markdown.lines().filter(|l| l.starts_with('|')).count();
    assert_eq!(table_lines, 2 + 4 * methods, "{markdown}");
    let order: Vec<usize> = [
        "Seen scenes, known objects",
        "Seen scenes, novel objects",
        "Unseen scenes, known objects",
        "Unseen scenes, novel objects",
    ]
    .iter()
    .map(|label| markdown.find(label).expect(label))
    .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "paper row order");

    let plain = plain_table(&table, true);
    assert!(plain.contains("44.2 ± 17.0 / 75.0 ± 25.0"), "{plain}");
    assert!(plain.contains("Living room") && plain.contains("not run"));
    // Without Stop nothing was run.
    let no_stop = markdown_table(&aggregate(&reports), false);
    assert!(
        no_stop
            .lines()
            .filter(|l| l.starts_with('|'))
            .all(|l| !l.contains('±')),
        "{no_stop}"
    );
}

#[test]
fn average_column_needs_all_rooms_and_propagates_the_std() {
    let cell = |mean: f64, std: f64| TableCell {
        spl: MeanStd { mean, std, n: 3 },
        success_rate: MeanStd {
            mean: 2.0 * mean,
            std,
            n: 3,
        },
    };
    let entry = |room, mean, std| TableEntry {
        method: "A3C".into(),
        room,
        with_stop: false,
        setting: SEEN_KNOWN,
        cell: cell(mean, std),
    };
    let mut table = Table {
        entries: vec![
            entry(RoomType::Kitchen, 10.0, 3.0),
            entry(RoomType::LivingRoom, 20.0, 4.0),
            entry(RoomType::Bedroom, 30.0, 0.0),
        ],
    };
    assert_eq!(
        table.average("A3C", false, SEEN_KNOWN),
        AverageCell::Incomplete { rooms: 3 }
    );
    assert_eq!(table.average("GCN", false, SEEN_KNOWN), AverageCell::NotRun);
    table.entries.push(entry(RoomType::Bathroom, 40.0, 0.0));
    let AverageCell::Complete(avg) = table.average("a3c", false, SEEN_KNOWN) else {
        panic!("all four rooms are there");
    };
    // Mean of 10, 20, 30, 40 = 25; std sqrt(3² + 4²) / 4 = 1.25.
    assert!(close(avg.spl.mean, 25.0) && close(avg.spl.std, 1.25));
    assert!(close(avg.success_rate.mean, 50.0));
    let markdown = markdown_table(&table, false);
    assert!(
        markdown.contains("| 25.0 ± 1.2 / 50.0 ± 1.2 |"),
        "{markdown}"
    );
}

#[test]
fn reports_round_trip_through_json_and_bad_files_are_named() {
    let tmp = tempfile::Builder::new()
        .prefix("priornav-eval-test-")
        .tempdir()
        .unwrap();
    let dir = tmp.path();
    let path = dir.join("nested").join("eval.json");
    let original = report(
        RoomType::Bathroom,
        "GCN",
        Some(2),
        false,
        vec![SettingResult::from_records(
            UNSEEN_NOVEL,
            vec![record(true, 7, 5), record(false, 100, 4)],
        )],
    );
    original.save(&path).unwrap();
    assert_eq!(EvalReport::load(&path).unwrap(), original);
    assert_eq!(original.setting(UNSEEN_NOVEL).unwrap().episodes, 2);
    assert!(original.setting(SEEN_KNOWN).is_none());

    // Saved as columns; a report written as a list of records still loads, and
    // columns that disagree are named.
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(r#""success":"10""#), "{text}");
    let mut rows: serde_json::Value = serde_json::from_str(&text).unwrap();
    rows["settings"][0]["records"] = serde_json::to_value(&original.settings[0].records).unwrap();
    let old = dir.join("rows.json");
    std::fs::write(&old, rows.to_string()).unwrap();
    assert_eq!(EvalReport::load(&old).unwrap(), original);
    for (field, value, problem) in [
        (
            "actions",
            serde_json::json!([7]),
            "records.actions has 1 entries",
        ),
        ("success", serde_json::json!("1x"), "not 0 or 1"),
    ] {
        let mut bad: serde_json::Value = serde_json::from_str(&text).unwrap();
        bad["settings"][0]["records"][field] = value;
        let file = dir.join(format!("bad-{field}.json"));
        std::fs::write(&file, bad.to_string()).unwrap();
        let err = EvalReport::load(&file).unwrap_err().to_string();
        assert!(err.contains(problem), "{err}");
    }

    let garbage = dir.join("garbage.json");
    std::fs::write(&garbage, "{\"room\": 3}").unwrap();
    let err = EvalReport::load(&garbage).unwrap_err();
    assert!(matches!(err, EvalError::Json { .. }), "{err}");
    assert!(err.to_string().contains("garbage.json"), "{err}");
    let err = EvalReport::load(&dir.join("missing.json")).unwrap_err();
    assert!(matches!(err, EvalError::Io { .. }) && err.to_string().contains("missing.json"));
}

#[test]
fn episode_lists_are_fixed_by_their_seeds_and_start_out_of_sight() {
    let with_stop = env_config(true);
    let first = episode_specs(
        RoomType::Kitchen,
        SEEN_KNOWN,
        50,
        7,
        DEFAULT_WORLD_SEED,
        &with_stop,
    )
    .unwrap();
    // Drawn again (scenes regenerated), and under the no-stop action set: identical.
    let again = episode_specs(
        RoomType::Kitchen,
        SEEN_KNOWN,
        50,
        7,
        DEFAULT_WORLD_SEED,
        &env_config(false),
    )
    .unwrap();
    assert_eq!(first, again);
    assert_eq!(first, specs(SEEN_KNOWN, 50, 7));
    // A prefix property per scene: fewer episodes are each scene's first ones.
    let fewer = specs(SEEN_KNOWN, 8, 7);
    for (scene, chunk) in fewer.chunks(8).enumerate() {
        assert_eq!(chunk, &first[scene * 50..scene * 50 + 8]);
    }
    let other_seed = specs(SEEN_KNOWN, 50, 8);
    let same = first
        .iter()
        .zip(&other_seed)
        .filter(|(a, b)| a == b)
        .count();
    assert!(same < 10, "{same} of 250 episodes equal under another seed");

    let min_start = with_stop.world.min_start_actions.of(RoomType::Kitchen);
    assert!(min_start >= 5, "world v2 kitchens start at L >= 5");
    for (setting, indices) in [
        (SEEN_KNOWN, SEEN_EVAL_SCENES.to_vec()),
        (UNSEEN_NOVEL, (26..=30).collect()),
    ] {
        let scenes = kitchen(setting.scenes);
        for starts in [StartRule::Training, StartRule::AnyStart] {
            let setting = EvalSetting { starts, ..setting };
            let list = specs(setting, 50, 7);
            // Every evaluated scene that holds a target of the split gets exactly 50.
            let with_targets: Vec<u32> = indices
                .iter()
                .copied()
                .filter(|&i| {
                    setting
                        .objects
                        .categories(EnvConfig::default().world.layout, RoomType::Kitchen)
                        .iter()
                        .any(|c| !scenes.world(i).unwrap().start_states(*c).is_empty())
                })
                .collect();
            assert!(!with_targets.is_empty());
            for &index in &with_targets {
                let here = list.iter().filter(|s| s.scene_index == index).count();
                assert_eq!(here, 50, "{setting} scene {index}");
            }
            assert_eq!(list.len(), 50 * with_targets.len(), "{setting}");
            let mut shortest = Vec::new();
            for spec in &list {
                assert!(
                    setting
                        .objects
                        .categories(EnvConfig::default().world.layout, RoomType::Kitchen)
                        .contains(&spec.target)
                );
                let world = scenes.world(spec.scene_index).unwrap();
                let state = world
                    .state_index(spec.cell, spec.heading)
                    .expect("start pose in the agent's region");
                assert!(
                    !world.is_visible(state, spec.target),
                    "{spec:?} starts with the target in sight"
                );
                shortest.push(world.shortest_path_len(state, spec.target, false).unwrap());
            }
            let below_minimum = shortest.iter().filter(|&&l| l < min_start).count();
            match starts {
                // The training starts keep the minimum; any start reaches below it.
                StartRule::Training => assert_eq!(below_minimum, 0, "{setting}"),
                StartRule::AnyStart => {
                    assert!(shortest.iter().all(|&l| l >= 1));
                    assert!(below_minimum > 0, "{setting}: no start below L {min_start}");
                }
            }
            // Several distinct targets are drawn.
            let mut targets: Vec<_> = list.iter().map(|s| s.target).collect();
            targets.sort();
            targets.dedup();
            assert!(targets.len() >= 2, "{targets:?}");
        }
    }
}

#[test]
fn the_shortest_path_oracle_scores_one_hundred_percent() {
    for with_stop in [true, false] {
        let config = env_config(with_stop);
        for setting in [SEEN_KNOWN, UNSEEN_NOVEL] {
            let list = specs(setting, 50, 7);
            let result = evaluate_with(
                &mut ShortestPathOracle { with_stop },
                kitchen(setting.scenes),
                setting,
                &list,
                &config,
                &EvalOptions::default(),
            )
            .unwrap();
            assert_eq!(result.episodes, 250);
            assert_eq!(result.success_rate, 1.0, "{setting} stop {with_stop}");
            assert_eq!(result.spl, 1.0, "{setting} stop {with_stop}");
            assert!(result.records.iter().all(|r| r.actions == r.shortest));
            assert!(close(result.mean_length, result.mean_shortest));
            // Records come back in episode-list order.
            for (spec, record) in list.iter().zip(&result.records) {
                assert_eq!(
                    (record.scene_index, record.target),
                    (spec.scene_index, spec.target)
                );
            }
        }
    }
}

#[test]
fn results_do_not_depend_on_the_batch_size() {
    let list = specs(SEEN_KNOWN, 24, 3);
    let scenes = kitchen(SceneSplit::Seen);
    for with_stop in [true, false] {
        let config = env_config(with_stop);
        let options = |batch| EvalOptions {
            batch,
            action_seed: 5,
        };
        let oracle = |batch| {
            evaluate_with(
                &mut ShortestPathOracle { with_stop },
                scenes,
                SEEN_KNOWN,
                &list,
                &config,
                &options(batch),
            )
            .unwrap()
        };
        assert_eq!(oracle(1), oracle(32));
        let random = Policy::random(config.num_actions());
        let run = |batch| {
            evaluate(
                &random,
                &[],
                scenes,
                SEEN_KNOWN,
                &list,
                &config,
                &options(batch),
            )
        };
        let one = run(1).unwrap();
        assert_eq!(one, run(7).unwrap());
        assert_eq!(one, run(32).unwrap());
        assert_eq!(one, run(500).unwrap());
        // The action seed does change a stochastic policy's episodes.
        let reseeded = evaluate(
            &random,
            &[],
            scenes,
            SEEN_KNOWN,
            &list,
            &config,
            &EvalOptions {
                batch: 32,
                action_seed: 6,
            },
        )
        .unwrap();
        assert_ne!(one.records, reseeded.records);
    }
}

#[test]
fn the_random_baseline_is_plausible_in_the_kitchen() {
    let list = specs(SEEN_KNOWN, 50, 7);
    let scenes = kitchen(SceneSplit::Seen);
    // World v2 (the default): starts at least 5 actions away, so a random agent with
    // Stop (which must stop while the target is visible) almost never succeeds.
    for (with_stop, band) in [(true, 0.0..0.10), (false, 0.15..0.60)] {
        let config = env_config(with_stop);
        let random = Policy::random(config.num_actions());
        let result = evaluate(
            &random,
            &[],
            scenes,
            SEEN_KNOWN,
            &list,
            &config,
            &EvalOptions::default(),
        )
        .unwrap();
        assert!(
            band.contains(&result.success_rate),
            "random SR {} (stop {with_stop}) outside {band:?}",
            result.success_rate
        );
        assert!(result.spl <= result.success_rate);
        assert_eq!(result.spl > 0.0, result.success_rate > 0.0);
        let limit = config.step_limit_for(RoomType::Kitchen);
        assert!(
            result
                .records
                .iter()
                .all(|r| r.actions <= limit && r.actions >= 1)
        );
        if with_stop {
            // Stop has probability 1/5 per step: the mean length is near 5, and some
            // episodes end at the step limit only with probability (4/5)^100.
            assert!(
                (3.5..7.0).contains(&result.mean_length),
                "{}",
                result.mean_length
            );
        } else {
            // Without Stop a failure always runs to the step limit.
            assert!(
                result
                    .records
                    .iter()
                    .all(|r| r.success || r.actions == limit)
            );
        }
    }
}

#[test]
fn the_random_baseline_measures_every_reported_setting() {
    let protocol = EvalProtocol {
        eval_seed: 7,
        episodes: 10,
        ..EvalProtocol::default()
    };
    let report =
        evaluate_random_baseline(RoomType::Kitchen, &env_config(false), &protocol).unwrap();
    let settings: Vec<EvalSetting> = report.settings.iter().map(|s| s.setting).collect();
    assert_eq!(settings, EvalSetting::reported());
    // Ten episodes in each of five scenes (all five kitchens hold targets of both splits).
    assert!(report.settings.iter().all(|s| s.episodes == 50));
    assert_eq!(
        (report.method.as_str(), report.seed, report.with_stop),
        ("Random", None, false)
    );
    // The same episodes as drawing them directly.
    let direct = specs(SEEN_KNOWN, 10, 7);
    for (spec, record) in direct.iter().zip(&report.settings[0].records) {
        assert_eq!(record.scene_index, spec.scene_index);
        assert_eq!(record.target, spec.target);
    }
}

#[test]
fn bad_inputs_are_named_errors() {
    let scenes = kitchen(SceneSplit::Seen);
    let config = env_config(true);
    let random = Policy::random(5);
    let list = specs(SEEN_KNOWN, 4, 7);
    let options = EvalOptions::default();
    let run = |policy: &Policy<f32>, setting, specs: &[EpisodeSpec], config: &EnvConfig, batch| {
        evaluate(
            policy,
            &[],
            scenes,
            setting,
            specs,
            config,
            &EvalOptions { batch, ..options },
        )
    };

    let err = run(&random, SEEN_KNOWN, &list, &env_config(false), 32).unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::ActionCount {
                actor: 5,
                expected: 4,
                ..
            }
        ),
        "{err}"
    );
    let err = run(&random, SEEN_KNOWN, &list, &config, 0).unwrap_err();
    assert!(matches!(err, EvalError::ZeroBatch), "{err}");
    let err = run(&random, SEEN_KNOWN, &[], &config, 32).unwrap_err();
    assert!(matches!(err, EvalError::NoEpisodes), "{err}");
    let err = run(&random, UNSEEN_NOVEL, &list, &config, 32).unwrap_err();
    assert!(matches!(err, EvalError::SettingMismatch { .. }), "{err}");

    let mut wrong_scene = list.clone();
    wrong_scene[2].scene_index = 27;
    let err = run(&random, SEEN_KNOWN, &wrong_scene, &config, 32).unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::UnknownScene {
                scene_index: 27,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("27"), "{err}");

    let mut off_grid = list.clone();
    off_grid[1].cell = Cell::new(500, 500);
    let err = run(&random, SEEN_KNOWN, &off_grid, &config, 32).unwrap_err();
    assert!(matches!(err, EvalError::Env(_)), "{err}");

    struct OutOfRange;
    impl EpisodeActor for OutOfRange {
        fn num_actions(&self) -> usize {
            5
        }
        fn choose_actions(
            &mut self,
            _envs: &[Env],
            _rngs: &mut [ChaCha8Rng],
            actions: &mut [usize],
        ) -> Result<(), EvalError> {
            actions.fill(9);
            Ok(())
        }
    }
    let err = evaluate_with(
        &mut OutOfRange,
        scenes,
        SEEN_KNOWN,
        &list,
        &config,
        &options,
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::ActionOutOfRange {
                action: 9,
                num_actions: 5
            }
        ),
        "{err}"
    );

    let err =
        draw_episode_specs(scenes, ObjectSplit::Known, StartRule::Training, 0, 7).unwrap_err();
    assert!(matches!(err, EvalError::NoEpisodes), "{err}");
    let unseen = kitchen(SceneSplit::Unseen);
    let twice = [unseen.worlds(), &unseen.worlds()[..1]].concat();
    let err = SceneSet::from_worlds(RoomType::Kitchen, SceneSplit::Unseen, twice).unwrap_err();
    assert!(
        matches!(
            err,
            EvalError::DuplicateScene {
                scene_index: 26,
                ..
            }
        ),
        "{err}"
    );
    let err = SceneSet::from_worlds(
        RoomType::Bedroom,
        SceneSplit::Unseen,
        unseen.worlds().to_vec(),
    )
    .unwrap_err();
    assert!(matches!(err, EvalError::MixedRooms { .. }), "{err}");
}

/// The random baseline of every room type, both stop settings, the paper's four
/// settings: `cargo test --release -p learner --test integration eval:: -- --ignored --nocapture`.
#[test]
#[ignore = "measurement: prints the random baseline's tables"]
fn measure_the_random_baseline() {
    let protocol = EvalProtocol::default();
    let mut reports = Vec::new();
    let started = Instant::now();
    for with_stop in [true, false] {
        for room in RoomType::ALL {
            let t = Instant::now();
            let report = evaluate_random_baseline(room, &env_config(with_stop), &protocol).unwrap();
            println!(
                "{}({:.2} s)",
                learner::eval::report_summary(&report),
                t.elapsed().as_secs_f64()
            );
            reports.push(report);
        }
    }
    println!("total {:.1} s", started.elapsed().as_secs_f64());
    let table = aggregate(&reports);
    println!("{}", markdown_table(&table, true));
    println!("{}", markdown_table(&table, false));
}

/// Mean novel-target success rate of a calibration oracle in the kitchen with Stop
/// (40 episodes per scene), and the report's method name.
fn oracle_novel_sr(
    world: sim::world::WorldVersion,
    oracle: learner::eval::oracle::OracleKind,
    dir: &std::path::Path,
) -> (f64, String) {
    let report = learner::eval::OracleArgs {
        oracle,
        room: RoomType::Kitchen,
        stop: true,
        world_seed: DEFAULT_WORLD_SEED,
        world,
        world_file: None,
        out: Some(dir.join(format!("{world}-{oracle:?}.json"))),
        protocol: learner::eval::ProtocolArgs {
            episodes: 40,
            eval_seed: 3,
            action_seed: 1,
            batch: 8,
            scenes: None,
        },
    }
    .run()
    .unwrap();
    let novel: Vec<_> = report
        .settings
        .iter()
        .filter(|r| r.setting.objects == ObjectSplit::Novel)
        .collect();
    let sr = novel.iter().map(|r| r.success_rate).sum::<f64>() / novel.len() as f64;
    (sr, report.method)
}

/// The anchor world's calibration oracles (eval::oracle): sent to the target's
/// anchor, the oracle's search of the anchor's neighbourhood finds almost every novel
/// kitchen target (so it covers every spot the layout could use), far more often than
/// when sent to a random graph neighbour or to a random category.
#[test]
fn the_anchor_oracle_finds_novel_targets_that_a_random_neighbour_oracle_misses() {
    use learner::eval::oracle::OracleKind;
    use sim::world::WorldVersion;
    let dir = tempfile::Builder::new()
        .prefix("priornav-oracle-")
        .tempdir()
        .unwrap();
    let dir = dir.path();
    let (a, method) = oracle_novel_sr(WorldVersion::Anchor, OracleKind::Anchor, dir);
    let (n, _) = oracle_novel_sr(WorldVersion::Anchor, OracleKind::RandomNeighbour, dir);
    let (c, _) = oracle_novel_sr(WorldVersion::Anchor, OracleKind::RandomCategory, dir);
    assert_eq!(method, "Oracle (anchor)");
    println!("novel SR: anchor {a}, random neighbour {n}, random category {c}");
    assert!(a > 0.95, "anchor oracle novel SR {a}");
    assert!(a > n + 0.1, "anchor {a} vs random neighbour {n}");
    assert!(a > c + 0.3, "anchor {a} vs random category {c}");
}

/// The spread anchor world (calibration round 3): the oracle reads each target's
/// anchor from the world's own layout (Toaster by the Cabinet, Apple by the TableTop,
/// which the anchor layout places elsewhere) and finds every novel target, while a
/// guide without a prior finds few: the random-category bound (at most 30%) the world
/// was built to meet.
#[test]
fn in_the_spread_world_the_anchor_oracle_finds_novel_targets_and_a_random_guide_does_not() {
    use learner::eval::oracle::OracleKind;
    use sim::world::WorldVersion;
    let dir = tempfile::Builder::new()
        .prefix("priornav-oracle-spread-")
        .tempdir()
        .unwrap();
    let dir = dir.path();
    let (a, _) = oracle_novel_sr(WorldVersion::AnchorSpread, OracleKind::Anchor, dir);
    let (c, _) = oracle_novel_sr(WorldVersion::AnchorSpread, OracleKind::RandomCategory, dir);
    println!("spread world, novel SR: anchor {a}, random category {c}");
    assert!(a > 0.95, "anchor oracle novel SR {a}");
    assert!(c < 0.3, "random-category oracle novel SR {c}");
}
