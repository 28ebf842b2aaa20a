//! A researcher's own data, end to end through the binaries (README, "Your own
//! data"): a Visual Genome file becomes a graph (`sim graph --visual-genome`), a
//! whole split becomes a scene directory (`sim export --split`), and `learner train
//! --serial` trains on them with a 100-d word-vector file; config.json records all
//! three, `learner eval` evaluates in the run's own scenes, and the run's config.json
//! given to `--config` trains a second run with the same configuration. Bad files
//! stop `learner train` with a message naming the file before any run directory
//! exists.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use system_tests::binaries;

/// A fresh directory, removed when the guard drops, even when the test fails.
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-own-{name}-"))
        .tempdir()
        .unwrap()
}

fn run(binary: &Path, args: &[&str]) -> Output {
    Command::new(binary)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", binary.display()))
}

fn ok(binary: &Path, args: &[&str]) -> String {
    let out = run(binary, args);
    assert!(
        out.status.success(),
        "{} {args:?} failed:\n{}",
        binary.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn sim_binary() -> PathBuf {
    binaries().learner.with_file_name("sim")
}

/// Five images of Visual Genome relationships: towels (a plural) on a towel holder
/// five times, so "on" is counted more than the paper's threshold of 3.
fn visual_genome(path: &Path) {
    let rel = |subject: &str, object: &str| {
        format!(
            r#"{{"predicate": "on", "subject": {{"name": "{subject}"}}, "object": {{"names": ["{object}"]}}}}"#
        )
    };
    let images: Vec<String> = (0..5)
        .map(|i| {
            let subject = if i % 2 == 0 { "towels" } else { "towel" };
            format!(
                r#"{{"image_id": {i}, "relationships": [{}, {}]}}"#,
                rel(subject, "towel holder"),
                rel("soap", "sink")
            )
        })
        .collect();
    std::fs::write(path, format!("[{}]", images.join(", "))).unwrap();
}

/// A fastText `.vec` file of dimension `dim` holding every word of every category
/// name (and one more word), deterministic values.
fn word_vectors(path: &Path, dim: usize) {
    let mut words: Vec<String> = sim::Class::categories()
        .flat_map(|c| sim::wordvec::split_class_name(c.name()))
        .collect();
    words.sort();
    words.dedup();
    words.push("zebra".to_string());
    let mut text = format!("{} {dim}\n", words.len());
    for (i, word) in words.iter().enumerate() {
        let values: Vec<String> = (0..dim)
            .map(|j| format!("{:.4}", (((i * 31 + j * 7) % 97) as f32 / 97.0) - 0.5))
            .collect();
        text.push_str(&format!("{word} {}\n", values.join(" ")));
    }
    std::fs::write(path, text).unwrap();
}

/// `learner train --serial` with `args`, expected to fail before training: the error
/// holds every one of `expected`, and `run_dir` was never created.
fn refused(args: &[&str], run_dir: &Path, expected: &[&str]) {
    let run_dir_text = run_dir.to_str().unwrap();
    let all: Vec<&str> = ["train", "--serial", "--room", "bathroom", "--frames", "400"]
        .into_iter()
        .chain(args.iter().copied())
        .chain(["--run-dir", run_dir_text])
        .collect();
    let out = run(&binaries().learner, &all);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} was accepted");
    for text in expected {
        assert!(stderr.contains(text), "{args:?}: '{text}' not in: {stderr}");
    }
    assert!(
        !stderr.contains("panicked"),
        "{args:?} panicked instead of refusing: {stderr}"
    );
    assert!(!run_dir.exists(), "{args:?} left {run_dir_text} behind");
}

#[test]
fn own_graph_vectors_and_scenes_train_evaluate_and_reproduce_a_run() {
    let dir = temp_dir("train");
    let (learner, sim) = (&binaries().learner, sim_binary());
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();

    visual_genome(&dir.path().join("relationships.json"));
    let printed = ok(
        &sim,
        &[
            "graph",
            "--visual-genome",
            &path("relationships.json"),
            "--out",
            &path("g.json"),
        ],
    );
    assert!(printed.contains("edges"), "{printed}");
    let graph = read_json(&dir.path().join("g.json"));
    let edges = graph["edges"].as_array().unwrap();
    assert!(
        edges
            .iter()
            .any(|e| e == &serde_json::json!(["TowelHolder", "Towel"])
                || e == &serde_json::json!(["Towel", "TowelHolder"])),
        "towels on the towel holder make an edge: {edges:?}"
    );
    word_vectors(&dir.path().join("v.vec"), 100);
    let exported = ok(
        &sim,
        &[
            "export",
            "--split",
            "all",
            "--room",
            "bathroom",
            "--out",
            &path("scenes"),
        ],
    );
    assert!(exported.contains("30 scenes"), "{exported}");
    ok(&sim, &["check", &path("scenes")]);

    let first = path("run-x");
    let train = |extra: &[&str]| {
        let mut args = vec!["train", "--serial", "--envs", "4", "--rollout", "5"];
        args.extend_from_slice(extra);
        ok(learner, &args)
    };
    train(&[
        "--room",
        "bathroom",
        "--graph-file",
        &path("g.json"),
        "--word-vectors",
        &path("v.vec"),
        "--scenes",
        &path("scenes"),
        "--frames",
        "1000",
        "--run-dir",
        &first,
    ]);
    let config = read_json(&dir.path().join("run-x/config.json"));
    let ends_with =
        |value: &Value, suffix: &str| value.as_str().is_some_and(|p| p.ends_with(suffix));
    assert!(
        ends_with(&config["graph_file"]["path"], "g.json"),
        "{config}"
    );
    assert_eq!(config["word_vectors"]["dim"], 100);
    assert!(
        ends_with(&config["word_vectors"]["path"], "v.vec"),
        "{config}"
    );
    assert!(
        ends_with(&config["scenes"]["manifest"], "scenes/scenes.json"),
        "{config}"
    );

    // Evaluation runs in the run's own scenes and says so.
    ok(
        learner,
        &["eval", "--run-dir", &first, "--latest", "--episodes", "2"],
    );
    let report = read_json(&dir.path().join("run-x/eval.json"));
    assert!(ends_with(&report["scene_files"], "scenes.json"), "{report}");

    // The run's config.json is a valid --config: the second run is the first's twin.
    let second = path("run-y");
    train(&["--config", &path("run-x/config.json"), "--run-dir", &second]);
    // Each records the command that made it: the twin's is its own.
    let mut twin = read_json(&dir.path().join("run-y/config.json"));
    let mut original = config.clone();
    let made_by = |value: &Value| value["provenance"]["created_by"]["command_line"].clone();
    assert!(
        made_by(&original).to_string().contains("run-x"),
        "{original}"
    );
    assert!(made_by(&twin).to_string().contains("--config"), "{twin}");
    for value in [&mut twin, &mut original] {
        let keys = value.as_object_mut().unwrap();
        keys.remove("run_dir");
        keys.remove("provenance");
    }
    assert_eq!(twin, original);

    // A scene changed since the run recorded it: evaluation refuses, naming the manifest.
    let scene_path = dir.path().join("scenes/bathroom-26.json");
    let mut scene = read_json(&scene_path);
    scene["objects"].as_array_mut().unwrap().pop();
    std::fs::write(&scene_path, scene.to_string()).unwrap();
    let out = run(
        learner,
        &["eval", "--run-dir", &first, "--latest", "--episodes", "2"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("lists other scenes than the run was trained with")
            && stderr.contains("scenes.json"),
        "{stderr}"
    );
}

#[test]
fn bad_files_stop_training_naming_the_file_before_a_run_directory_exists() {
    let dir = temp_dir("bad");
    let sim = sim_binary();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let run_dir = dir.path().join("never");
    let export = |name: &str| {
        ok(
            &sim,
            &[
                "export",
                "--split",
                "all",
                "--room",
                "bathroom",
                "--out",
                &path(name),
            ],
        );
    };

    // A scene with an object off the grid: the file, the object and the reason.
    export("off-grid");
    let file = dir.path().join("off-grid/bathroom-03.json");
    let mut scene = read_json(&file);
    let objects = scene["objects"].as_array_mut().unwrap();
    let (index, object) = objects
        .iter_mut()
        .enumerate()
        .find(|(_, o)| o["placement"].get("surface").is_some())
        .expect("a bathroom holds a small object on a surface");
    object["placement"]["surface"]["cell"] = serde_json::json!([200, 200]);
    let class = object["class"].as_str().unwrap().to_string();
    std::fs::write(&file, scene.to_string()).unwrap();
    refused(
        &["--scenes", &path("off-grid")],
        &run_dir,
        &[
            "bathroom-03.json",
            &format!("object #{index} ({class}) is off the grid"),
        ],
    );

    // A manifest naming a file that is not there.
    export("missing");
    let manifest = dir.path().join("missing/scenes.json");
    let mut listed = read_json(&manifest);
    listed["train"]
        .as_array_mut()
        .unwrap()
        .push("bathroom-99.json".into());
    std::fs::write(&manifest, listed.to_string()).unwrap();
    refused(
        &["--scenes", &path("missing")],
        &run_dir,
        &["bathroom-99.json", "cannot access scene file"],
    );

    // A training scene without any known target category (small objects go too, as
    // some stand on known furniture).
    export("no-target");
    let file = dir.path().join("no-target/bathroom-01.json");
    let mut scene = read_json(&file);
    let known: Vec<&str> = sim::RoomType::Bathroom
        .train_categories()
        .iter()
        .map(|c| c.name())
        .collect();
    scene["objects"].as_array_mut().unwrap().retain(|o| {
        !known.contains(&o["class"].as_str().unwrap()) && o["placement"].get("surface").is_none()
    });
    std::fs::write(&file, scene.to_string()).unwrap();
    refused(
        &["--scenes", &path("no-target")],
        &run_dir,
        &["bathroom-01.json", "no known target category"],
    );

    // Word vectors: truncated, and of the wrong dimension on one line.
    word_vectors(&dir.path().join("v.vec"), 100);
    let text = std::fs::read_to_string(dir.path().join("v.vec")).unwrap();
    std::fs::write(dir.path().join("truncated.vec"), &text[..text.len() / 2]).unwrap();
    refused(
        &["--word-vectors", &path("truncated.vec")],
        &run_dir,
        &["truncated.vec"],
    );
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let short = lines[3].rsplit_once(' ').unwrap().0.to_string();
    lines[3] = short;
    std::fs::write(dir.path().join("short.vec"), lines.join("\n") + "\n").unwrap();
    refused(
        &["--word-vectors", &path("short.vec")],
        &run_dir,
        &["short.vec", "has 99 values, expected dimension 100"],
    );

    // A graph naming a category there is not.
    let nodes: Vec<&str> = sim::Class::categories().map(|c| c.name()).collect();
    let graph = serde_json::json!({"nodes": nodes, "edges": [["Towel", "Unicorn"]]});
    std::fs::write(dir.path().join("g.json"), graph.to_string()).unwrap();
    refused(
        &["--graph-file", &path("g.json")],
        &run_dir,
        &["g.json", "Unicorn"],
    );

    // A config file asking for zero environments, and one with a misspelt key.
    std::fs::write(dir.path().join("zero.json"), r#"{"envs": 0}"#).unwrap();
    refused(
        &["--config", &path("zero.json")],
        &run_dir,
        &["zero.json", "envs (--envs) must be in 1..=4096, got 0"],
    );
    std::fs::write(
        dir.path().join("typo.toml"),
        "frames = 100\nlerning_rate = 0.1\n",
    )
    .unwrap();
    refused(
        &["--config", &path("typo.toml")],
        &run_dir,
        &["typo.toml", "unknown key 'lerning_rate'"],
    );
}
