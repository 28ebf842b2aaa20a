//! End-to-end tests of the `sim` binary: what a person types, what they get back.

use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .output()
        .expect("the sim binary runs")
}

/// A fresh directory for one test, removed when the guard drops (even on failure).
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-cli-{name}-"))
        .tempdir()
        .unwrap()
}

#[test]
fn stats_json_reports_every_room_near_the_spec_sizes() {
    // World v1: starts at any distance, so the share of long ones is informative.
    let out = sim(&["--world", "v1", "stats", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rooms = stats["rooms"].as_array().unwrap();
    assert_eq!(rooms.len(), 4);
    // Medians of reachable cells (docs/WORLD.md, Scenes), +-30%.
    let expected = [
        ("Kitchen", 95.0),
        ("LivingRoom", 220.0),
        ("Bedroom", 95.0),
        ("Bathroom", 35.0),
    ];
    for (room, (name, median)) in rooms.iter().zip(expected) {
        assert_eq!(room["room"], name);
        assert_eq!(room["scenes"], 30);
        let got = room["reachable_cells"]["median"].as_f64().unwrap();
        assert!(
            (got - median).abs() <= 0.3 * median,
            "{name}: median {got} vs {median}"
        );
        let share = room["share_path_at_least_5"].as_f64().unwrap();
        assert!(
            share > 0.1 && share < 1.0,
            "{name}: share of paths >= 5 is {share}"
        );
    }
}

#[test]
fn stats_json_reports_world_v2_starts_and_the_random_policy() {
    let out = sim(&["stats", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(stats["world"], "v2");
    for room in stats["rooms"].as_array().unwrap() {
        let minimum = room["min_start_actions"].as_u64().unwrap() as usize;
        let histogram: Vec<u64> = room["start_distance_histogram"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert!(histogram.len() > minimum, "{room}");
        assert!(histogram[..minimum].iter().all(|&n| n == 0), "{room}");
        assert!(histogram[minimum..].iter().sum::<u64>() > 0, "{room}");
        let sr = room["random_success_rate"].as_f64().unwrap();
        let spl = room["random_spl"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&sr) && spl <= sr, "{room}");
        assert!(room["random_episodes"].as_u64().unwrap() > 0);
    }
    let density = stats["graph"]["density"].as_f64().unwrap();
    assert_eq!(stats["graph"]["nodes"], 53);
    assert!((0.05..=0.15).contains(&density), "graph density {density}");
}

#[test]
fn render_writes_a_png() {
    let dir = temp_dir("render");
    let png = dir.path().join("k7.png");
    let out = sim(&[
        "render",
        "--room",
        "kitchen",
        "--scene",
        "7",
        "--target",
        "Mug",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn exported_scene_checks_and_an_edited_one_names_its_error() {
    let dir = temp_dir("export");
    let file = dir.path().join("bath26.json");
    let out = sim(&[
        "export",
        "--room",
        "bathroom",
        "--scene",
        "26",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = sim(&["check", file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("ok"));

    // Move the first object far off the grid: the check must fail, name the object, not panic.
    let mut scene: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    let first = &mut scene["objects"][0]["placement"];
    let placement = first.as_object_mut().unwrap().values_mut().next().unwrap();
    let cell = if placement.get("cells").is_some() {
        &mut placement["cells"][0]
    } else {
        &mut placement["cell"]
    };
    *cell = serde_json::json!([500, 500]);
    let broken = dir.path().join("broken.json");
    std::fs::write(&broken, serde_json::to_vec_pretty(&scene).unwrap()).unwrap();
    let out = sim(&["check", broken.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("object #0") && stderr.contains("(500, 500)"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn missing_scene_file_is_a_clear_error() {
    let out = sim(&["check", "/nonexistent/scene.json"]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("/nonexistent/scene.json"), "{stderr}");
    // The cause is said once, though the error also carries it as its source.
    assert_eq!(
        stderr.matches("No such file or directory").count(),
        1,
        "{stderr}"
    );
}

#[test]
fn a_malformed_scene_names_its_problem_once() {
    let dir = temp_dir("malformed-scene");
    let path = dir.path().join("scene.json");
    std::fs::write(
        &path,
        r#"{"room": "Kitchen", "objects": [{"class": "Blah"}]}"#,
    )
    .unwrap();
    let out = sim(&["check", path.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(
        stderr.matches("unknown object class 'Blah'").count(),
        1,
        "{stderr}"
    );
    assert!(stderr.contains(path.to_str().unwrap()), "{stderr}");
}

#[test]
fn unknown_room_is_rejected_with_the_choices() {
    let out = sim(&[
        "render",
        "--room",
        "garage",
        "--scene",
        "1",
        "--out",
        "/tmp/x.png",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("kitchen, living_room"));
}

#[test]
fn a_world_file_replaces_the_preset_and_a_bad_one_is_named() {
    let dir = temp_dir("world-file");
    // World v2 with kitchens' starts at least 8 actions away.
    let mut world = serde_json::to_value(sim::world::WorldConfig::default()).unwrap();
    world["min_start_actions"]["kitchen"] = 8.into();
    let path = dir.path().join("world.json");
    std::fs::write(&path, world.to_string()).unwrap();
    let out = sim(&["--world-file", path.to_str().unwrap(), "stats", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stats: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let kitchen = &stats["rooms"][0];
    assert_eq!(kitchen["room"], "Kitchen");
    assert_eq!(kitchen["min_start_actions"], 8);
    let histogram = kitchen["start_distance_histogram"].as_array().unwrap();
    assert!(histogram[..8].iter().all(|n| n == 0), "{histogram:?}");

    // Out of range, not JSON of a world, missing: each names the file and the problem.
    world["appearance"]["family_weight"] = 2.0.into();
    std::fs::write(&path, world.to_string()).unwrap();
    let truncated = dir.path().join("truncated.json");
    std::fs::write(&truncated, r#"{"version": "v2"}"#).unwrap();
    for (file, problem) in [
        (path.clone(), "family_weight must be in [0, 1]"),
        (truncated, "missing field `visibility_m`"),
        (dir.path().join("missing.json"), "cannot read world file"),
    ] {
        let out = sim(&["--world-file", file.to_str().unwrap(), "stats"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert!(stderr.contains(problem), "{stderr}");
        assert!(stderr.contains(file.to_str().unwrap()), "{stderr}");
        assert_eq!(stderr.matches(problem).count(), 1, "said once: {stderr}");
    }
}

#[test]
fn graph_variant_writes_the_graph_a_run_trains_on_and_names_a_bad_one() {
    use sim::graph::{GraphVariant, KnowledgeGraph};
    let dir = temp_dir("graph-variant");
    let mined = KnowledgeGraph::builtin(sim::generator::DEFAULT_WORLD_SEED);
    for variant in [
        "random:2",
        "drop-edges:0.4",
        "drop-nodes:0.4",
        "full",
        "identity",
    ] {
        let path = dir
            .path()
            .join(format!("{}.json", variant.replace(':', "-")));
        let out = sim(&[
            "graph",
            "--variant",
            variant,
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{variant}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let expected = variant
            .parse::<GraphVariant>()
            .unwrap()
            .apply(&mined)
            .unwrap();
        let written = KnowledgeGraph::load_json(&path).unwrap();
        assert_eq!(written, expected, "{variant}");
        assert_ne!(written, mined, "{variant} differs from the mined graph");
    }
    // The default is the mined graph itself.
    let path = dir.path().join("default.json");
    let out = sim(&["graph", "--out", path.to_str().unwrap()]);
    assert!(out.status.success());
    assert_eq!(KnowledgeGraph::load_json(&path).unwrap(), mined);

    let out = sim(&[
        "graph",
        "--variant",
        "drop-edges:1.5",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("drop-edges:1.5"), "{stderr}");
    assert!(stderr.contains("[0, 1]"), "{stderr}");
}

#[test]
fn graph_json_and_a_visual_genome_graph_are_written_for_training() {
    let dir = temp_dir("graph-json");
    let mined = dir.path().join("mined.json");
    let out = sim(&["graph", "--json", "--out", mined.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let graph = sim::graph::KnowledgeGraph::load_json(&mined).unwrap();
    assert_eq!(
        graph,
        sim::graph::KnowledgeGraph::builtin(sim::generator::DEFAULT_WORLD_SEED)
    );

    let vg = dir.path().join("relationships.json");
    let rel = r#"{"predicate": "on", "subject": {"name": "mug"}, "object": {"name": "counter"}}"#;
    let icebox =
        r#"{"predicate": "in", "subject": {"name": "apple"}, "object": {"name": "icebox"}}"#;
    let man = r#"{"predicate": "holding", "subject": {"name": "man"}, "object": {"name": "mug"}}"#;
    std::fs::write(
        &vg,
        format!(r#"[{{"image_id": 1, "relationships": [{rel}, {rel}, {icebox}, {man}]}}]"#),
    )
    .unwrap();
    let synonyms = dir.path().join("synonyms.json");
    std::fs::write(&synonyms, r#"{"icebox": "Fridge"}"#).unwrap();
    let built = dir.path().join("vg-graph.json");
    let out = sim(&[
        "graph",
        "--visual-genome",
        vg.to_str().unwrap(),
        "--threshold",
        "0",
        "--synonyms",
        synonyms.to_str().unwrap(),
        "--out",
        built.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("1 images, 4 relationships, 3 between two categories")
            && stdout.contains("2 edges")
            && stdout.contains("1 names map to no category")
            && stdout.contains("man (1)"),
        "{stdout}"
    );
    let graph = sim::graph::KnowledgeGraph::load_json(&built).unwrap();
    use sim::catalog::names::{Apple, Fridge, Mug, TableTop};
    assert!(graph.has_edge(Mug, TableTop) && graph.has_edge(Apple, Fridge));

    // The built-in synonym table prints in the format --synonyms reads.
    let out = sim(&["synonyms"]);
    let table: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(table["refrigerator"], "Fridge");
    // A missing Visual Genome file is named.
    let out = sim(&[
        "graph",
        "--visual-genome",
        "/nonexistent/vg.json",
        "--out",
        "x.json",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/vg.json"));
}
