//! Knowledge-graph tests: mining hand-built scenes with known counts (and the
//! threshold boundary), the Visual Genome loader on fixtures, Kipf normalisation,
//! the ablations, JSON and Graphviz output.

use sim::catalog::NUM_CATEGORIES;
use sim::catalog::names::*;
use sim::graph::{
    ABLATION_SEED, GraphError, GraphVariant, KnowledgeGraph, NUM_NODE_PAIRS, PAPER_THRESHOLD,
    Synonyms,
};
use sim::priors::PlacementLayout;
use sim::scene::Object;
use sim::{Cell, Class, Placement, RoomType, Scene, Side};
use std::path::PathBuf;

fn furniture(class: Class, cells: &[(u16, u16)]) -> Object {
    Object {
        class,
        placement: Placement::Furniture {
            cells: cells.iter().map(|&(x, y)| Cell::new(x, y)).collect(),
        },
    }
}

fn surface(class: Class, x: u16, y: u16) -> Object {
    Object {
        class,
        placement: Placement::Surface {
            cell: Cell::new(x, y),
        },
    }
}

fn wall(class: Class, x: u16, y: u16, side: Side) -> Object {
    Object {
        class,
        placement: Placement::Wall {
            cell: Cell::new(x, y),
            side,
        },
    }
}

fn scene(objects: Vec<Object>) -> Scene {
    Scene {
        room: RoomType::Bedroom,
        index: 1000,
        seed: 0,
        width: 10,
        height: 10,
        footprint: vec![".".repeat(10); 10],
        objects,
    }
}

/// Per copy: on(Mug, TableTop) 2, on(Apple, TableTop) 1, next to(Mug, Apple) 2,
/// next to(Chair, TableTop) 1, next to(Chair, Apple) 1, above(Painting, Bed) 1,
/// above(PaintingHanger, Bed) 1, next to(Painting, PaintingHanger) 1; plus a
/// Statue on a Sofa (structural: not counted) and two adjacent Mugs (same class).
fn scene_a() -> Scene {
    scene(vec![
        furniture(TableTop, &[(2, 2), (3, 2), (2, 3)]),
        surface(Mug, 2, 2),
        surface(Apple, 3, 2),
        surface(Mug, 2, 3),
        // Both chair cells touch the table; the instance pair counts once.
        furniture(Chair, &[(4, 2), (4, 3)]),
        furniture(Bed, &[(5, 0), (6, 0)]),
        wall(Painting, 5, 0, Side::North),
        wall(PaintingHanger, 6, 0, Side::North),
        furniture(Sofa, &[(8, 8)]),
        surface(Statue, 8, 8),
    ])
}

/// One Mug on a TableTop, nothing else.
fn scene_b() -> Scene {
    scene(vec![furniture(TableTop, &[(1, 1)]), surface(Mug, 1, 1)])
}

#[test]
fn mining_counts_each_relation_per_instance_pair() {
    let (graph, report) = KnowledgeGraph::mine(&[scene_a()], 0);
    let count = |a, b, relation| report.count(a, b, relation);
    assert_eq!(count(Mug, TableTop, "on"), 2);
    assert_eq!(count(TableTop, Mug, "on"), 2, "pairs are unordered");
    assert_eq!(count(Apple, TableTop, "on"), 1);
    assert_eq!(count(Mug, Apple, "next to"), 2);
    assert_eq!(count(Chair, TableTop, "next to"), 1);
    assert_eq!(count(Chair, Apple, "next to"), 1);
    assert_eq!(count(Painting, Bed, "above"), 1);
    assert_eq!(count(PaintingHanger, Bed, "above"), 1);
    assert_eq!(count(Painting, PaintingHanger, "next to"), 1);
    // "on"/"above" pairs are not also "next to"; far pairs are nothing.
    assert_eq!(count(Mug, TableTop, "next to"), 0);
    assert_eq!(count(Painting, Bed, "next to"), 0);
    assert_eq!(count(Mug, Chair, "next to"), 0);
    assert_eq!(count(Statue, Mug, "next to"), 0);
    assert_eq!(report.pairs.len(), 8);
    // 4 on + 2 above + 6 next-to found; Statue-Sofa and Mug-Mug are not counted.
    assert_eq!(report.relations_seen, 12);
    assert_eq!(report.relations_counted, 10);
    assert_eq!(report.scene_count, 1);
    // Threshold 0: every counted pair is an edge.
    assert_eq!(graph.num_edges(), 8);
    assert_eq!(report.num_edges, 8);
    assert!(graph.has_edge(Painting, PaintingHanger));
    assert!(
        !graph.has_edge(Statue, Sofa),
        "structural classes are no nodes"
    );
    // Threshold 1: only the pairs counted twice.
    let (graph, _) = KnowledgeGraph::mine(&[scene_a()], 1);
    assert_eq!(graph.edges(), vec![(TableTop, Mug), (Mug, Apple)]);
}

#[test]
fn mining_threshold_is_strictly_more_than() {
    // on(Mug, TableTop): 2 + 1 = 3 -> not more than three -> no edge.
    let (graph, report) = KnowledgeGraph::mine(&[scene_a(), scene_b()], PAPER_THRESHOLD);
    assert_eq!(report.count(Mug, TableTop, "on"), 3);
    assert!(!graph.has_edge(Mug, TableTop));
    assert_eq!(graph.num_edges(), 0);
    // 2 + 1 + 1 = 4 -> edge.
    let (graph, report) = KnowledgeGraph::mine(&[scene_a(), scene_b(), scene_b()], PAPER_THRESHOLD);
    assert_eq!(report.count(Mug, TableTop, "on"), 4);
    assert!(graph.has_edge(Mug, TableTop));
    assert!(graph.has_edge(TableTop, Mug));
    assert_eq!(graph.num_edges(), 1);
    assert_eq!(report.threshold, PAPER_THRESHOLD);
    assert_eq!(report.scene_count, 3);
    assert!((report.density - 1.0 / NUM_NODE_PAIRS as f64).abs() < 1e-12);
}

#[test]
fn one_relation_must_pass_the_threshold_alone() {
    // Mug on one table and next to a second table: 1 "on" + 1 "next to" per scene.
    let two_tables = scene(vec![
        furniture(TableTop, &[(2, 2)]),
        furniture(TableTop, &[(3, 2)]),
        surface(Mug, 2, 2),
    ]);
    let (graph, report) = KnowledgeGraph::mine(&vec![two_tables.clone(); 2], PAPER_THRESHOLD);
    assert_eq!(report.count(Mug, TableTop, "on"), 2);
    assert_eq!(report.count(Mug, TableTop, "next to"), 2);
    assert!(
        !graph.has_edge(Mug, TableTop),
        "2 + 2 must not add up to an edge"
    );
    let (graph, _) = KnowledgeGraph::mine(&vec![two_tables; 4], PAPER_THRESHOLD);
    assert!(graph.has_edge(Mug, TableTop));
}

/// A fresh directory of its own, removed when the guard drops (pass or fail).
fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-graph-{name}-"))
        .tempdir()
        .unwrap()
}

/// Writes `text` to `file` in `dir`; its path.
fn write_in(dir: &tempfile::TempDir, file: &str, text: &str) -> PathBuf {
    let path = dir.path().join(file);
    std::fs::write(&path, text).unwrap();
    path
}

/// A Visual Genome fixture: both object spellings (`name`, `names`), synonyms,
/// plurals, head nouns, mixed-case predicates, unmapped and structural names, and
/// fields the loader must ignore.
fn visual_genome_fixture() -> String {
    let rel = |predicate: &str, subject: &str, object: &str| {
        format!(
            r#"{{"relationship_id": 7, "predicate": "{predicate}", "synsets": ["on.r.01"],
                "subject": {{"object_id": 1, "name": "{subject}", "x": 3, "y": 4}},
                "object": {{"object_id": 2, "names": ["{object}"]}}}}"#
        )
    };
    let images = [
        vec![
            rel("on", "mug", "table"),
            rel("next to", "coffee mug", "refrigerator"),
        ],
        vec![
            rel("ON", "Mugs", "coffee table"),
            rel("sitting on", "cat", "couch"),
        ],
        vec![
            rel("on ", "cup", "counter"),
            rel("next  to", "mug", "fridge"),
        ],
        vec![
            rel("on", "mug", "kitchen counter"),
            rel("near", "mug", "fridge"),
        ],
        vec![
            rel("on", "tv", "sofa"),
            rel("", "mug", "bowl"),
            rel("on", "mug", "mug"),
        ],
    ];
    let body: Vec<String> = images
        .iter()
        .enumerate()
        .map(|(i, rels)| {
            let id = if i == 2 {
                String::new()
            } else {
                format!(r#""image_id": {i}, "#)
            };
            format!(r#"{{{id}"relationships": [{}]}}"#, rels.join(", "))
        })
        .collect();
    format!("[{}]", body.join(",\n"))
}

#[test]
fn visual_genome_fixture_builds_the_graph() {
    let dir = temp_dir("vg");
    let path = write_in(&dir, "relationships.json", &visual_genome_fixture());
    let synonyms = Synonyms::default();
    let (graph, report) =
        KnowledgeGraph::from_visual_genome(&path, &synonyms, PAPER_THRESHOLD).unwrap();
    assert_eq!(report.scene_count, 5);
    // mug/Mugs/cup on table/coffee table/counter/kitchen counter: 4 x "on".
    assert_eq!(report.count(Mug, TableTop, "on"), 4);
    // "next to" twice (spacing normalised), "near" once: per predicate, no edge.
    assert_eq!(report.count(Mug, Fridge, "next to"), 2);
    assert_eq!(report.count(Mug, Fridge, "near"), 1);
    assert_eq!(graph.edges(), vec![(TableTop, Mug)]);
    // 10 relationships with a predicate (the empty one is skipped); of those
    // tv-on-sofa, cat-on-couch and mug-on-mug are not counted.
    assert_eq!(report.relations_seen, 10);
    assert_eq!(report.relations_counted, 7);
    // Names that map to no category (Sofa is furniture, not a node) are reported.
    let unmapped: Vec<(&str, u64)> = report
        .unmapped_names
        .iter()
        .map(|(n, c)| (n.as_str(), *c))
        .collect();
    assert_eq!(unmapped, [("cat", 1), ("couch", 1), ("sofa", 1)]);
    // A lower threshold connects Mug-Fridge too.
    let (graph, _) = KnowledgeGraph::from_visual_genome(&path, &synonyms, 1).unwrap();
    assert!(graph.has_edge(Mug, Fridge));
    assert_eq!(graph.num_edges(), 2);
}

#[test]
fn synonyms_map_common_names_and_skip_structural_ones() {
    let synonyms = Synonyms::default();
    let check = |name: &str, expected: Option<Class>| {
        assert_eq!(synonyms.lookup(name), expected, "name '{name}'");
    };
    check("refrigerator", Some(Fridge));
    check("Television", Some(Television));
    check("TV", Some(Television));
    check("countertop", Some(TableTop));
    check("dining table", Some(TableTop));
    check("potted plant", Some(HousePlant));
    check("cellphone", Some(CellPhone));
    check("Coffee Machine", Some(CoffeeMachine));
    check("coffeemachine", Some(CoffeeMachine));
    check("tomatoes", Some(Tomato));
    check("boxes", Some(Box));
    check("watering_can", Some(WateringCan));
    check("couch", None);
    check("sofa", None);
    check("toilet", None);
    check("giraffe", None);
    let mut custom = Synonyms::empty();
    assert!(custom.is_empty());
    custom.insert("Moka Pot", CoffeeMachine).unwrap();
    assert_eq!(custom.lookup("moka  pot"), Some(CoffeeMachine));
    assert!(matches!(
        custom.insert("couch", Sofa),
        Err(GraphError::NotACategory { .. })
    ));
}

#[test]
fn malformed_visual_genome_files_name_file_and_problem() {
    let dir = temp_dir("vg-bad");
    let synonyms = Synonyms::default();
    let check = |file: &str, text: &str, fragments: &[&str]| {
        let path = write_in(&dir, file, text);
        let error = KnowledgeGraph::from_visual_genome(&path, &synonyms, 3).unwrap_err();
        assert!(
            matches!(error, GraphError::VisualGenome { .. }),
            "{error:?}"
        );
        let message = error.to_string();
        for fragment in [file].iter().chain(fragments) {
            assert!(message.contains(fragment), "'{message}' lacks '{fragment}'");
        }
    };
    check(
        "object.json",
        r#"{"relationships": []}"#,
        &["array of Visual Genome images"],
    );
    check(
        "no-predicate.json",
        r#"[{"image_id": 1, "relationships": [{"subject": {"name": "a"}, "object": {"name": "b"}}]}]"#,
        &["predicate"],
    );
    check(
        "no-name.json",
        r#"[{"image_id": 42, "relationships": [{"predicate": "on", "subject": {"name": "mug"}, "object": {"object_id": 9}}]}]"#,
        &["image 42", "relationship #0", "object has neither"],
    );
    check(
        "truncated.json",
        r#"[{"image_id": 1, "relationships": ["#,
        &["line 1"],
    );
    check("trailing.json", "[] []", &["trailing"]);

    let missing = dir.path().join("absent.json");
    let error = KnowledgeGraph::from_visual_genome(&missing, &synonyms, 3).unwrap_err();
    assert!(matches!(error, GraphError::Io { .. }));
    assert!(error.to_string().contains("absent.json"));
}

#[test]
fn kipf_normalisation_matches_a_hand_computed_path() {
    // HousePlant - StoveKnob - Sink, a 3-node path; everything else isolated.
    let graph = KnowledgeGraph::from_edges([(HousePlant, StoveKnob), (StoveKnob, Sink)]).unwrap();
    let n = NUM_CATEGORIES;
    let adj_norm = graph.normalized_adjacency();
    assert_eq!(adj_norm.len(), n * n);
    let at = |a: Class, b: Class| adj_norm[a.index() * n + b.index()];
    // Degrees with self loops: 2, 3, 2.
    let expected = [
        [1.0 / 2.0, 1.0 / 6f32.sqrt(), 0.0],
        [1.0 / 6f32.sqrt(), 1.0 / 3.0, 1.0 / 6f32.sqrt()],
        [0.0, 1.0 / 6f32.sqrt(), 1.0 / 2.0],
    ];
    let nodes = [HousePlant, StoveKnob, Sink];
    for (i, a) in nodes.iter().enumerate() {
        for (j, b) in nodes.iter().enumerate() {
            assert!(
                (at(*a, *b) - expected[i][j]).abs() < 1e-6,
                "{a}-{b}: {}",
                at(*a, *b)
            );
        }
    }
    // An isolated node's row is its self loop alone.
    let row = &adj_norm[Mug.index() * n..(Mug.index() + 1) * n];
    assert_eq!(row.iter().filter(|v| **v != 0.0).count(), 1);
    assert_eq!(row[Mug.index()], 1.0);
}

#[test]
fn normalised_adjacency_is_symmetric_with_sqrt_degree_eigenvector() {
    let graph = ring_graph().drop_edges(0.3, 9).unwrap();
    let n = NUM_CATEGORIES;
    let adj_norm = graph.normalized_adjacency();
    for i in 0..n {
        for j in 0..n {
            assert_eq!(adj_norm[i * n + j], adj_norm[j * n + i]);
        }
        // sqrt(d) is an eigenvector with eigenvalue 1 of D^-1/2 (A+I) D^-1/2:
        // sum_j Â_ij sqrt(d_j) = sqrt(d_i), with d the degrees of A + I.
        let degree = |k: usize| {
            1.0 + (0..n)
                .filter(|&m| m != k && adj_norm[k * n + m] != 0.0)
                .count() as f32
        };
        let weighted: f32 = (0..n).map(|j| adj_norm[i * n + j] * degree(j).sqrt()).sum();
        assert!((weighted - degree(i).sqrt()).abs() < 1e-5);
    }
}

/// Node i connected to i+1 and i+2 (mod 53): 106 edges, no isolated node.
fn ring_graph() -> KnowledgeGraph {
    let node = |i: usize| Class((i % NUM_CATEGORIES) as u8);
    KnowledgeGraph::from_edges(
        (0..NUM_CATEGORIES).flat_map(|i| [(node(i), node(i + 1)), (node(i), node(i + 2))]),
    )
    .unwrap()
}

#[test]
fn graph_basics() {
    let graph = ring_graph();
    assert_eq!(graph.num_nodes(), NUM_CATEGORIES);
    assert_eq!(graph.num_edges(), 2 * NUM_CATEGORIES);
    assert!((graph.density() - 106.0 / 1378.0).abs() < 1e-12);
    assert_eq!(
        graph.neighbours(Class(0)),
        vec![Class(1), Class(2), Class(51), Class(52)]
    );
    assert!(graph.has_edge(Class(52), Class(0)) && graph.has_edge(Class(0), Class(52)));
    assert!(!graph.has_edge(Class(0), Class(3)));
    assert!(!graph.has_edge(Class(0), Class(0)));
    assert!(graph.neighbours(Sofa).is_empty());
    let edges = graph.edges();
    assert_eq!(edges.len(), 106);
    assert!(edges.iter().all(|(a, b)| a < b));

    let mut graph = KnowledgeGraph::empty();
    assert!(graph.add_edge(Mug, Sink).unwrap());
    assert!(!graph.add_edge(Sink, Mug).unwrap(), "same undirected edge");
    assert_eq!(graph.num_edges(), 1);
    assert!(matches!(
        graph.add_edge(Mug, Mug),
        Err(GraphError::SelfLoop { .. })
    ));
    assert!(matches!(
        graph.add_edge(Mug, Sofa),
        Err(GraphError::NotACategory { .. })
    ));
    assert!(graph.remove_edge(Sink, Mug));
    assert_eq!(graph.num_edges(), 0);
}

#[test]
fn drop_edges_removes_the_fraction_deterministically() {
    let base = ring_graph();
    let dropped = base.drop_edges(0.5, 7).unwrap();
    assert_eq!(dropped.num_edges(), 53);
    assert!(
        dropped.edges().iter().all(|(a, b)| base.has_edge(*a, *b)),
        "only removes"
    );
    assert_eq!(dropped, base.drop_edges(0.5, 7).unwrap());
    assert_ne!(dropped, base.drop_edges(0.5, 8).unwrap());
    assert_eq!(base.drop_edges(0.0, 7).unwrap(), base);
    assert_eq!(base.drop_edges(1.0, 7).unwrap().num_edges(), 0);
    // round(0.2 * 106) = 21 removed.
    assert_eq!(base.drop_edges(0.2, 1).unwrap().num_edges(), 106 - 21);
    assert!(matches!(
        base.drop_edges(1.5, 7),
        Err(GraphError::BadFraction { .. })
    ));
    assert!(matches!(
        base.drop_edges(f32::NAN, 7),
        Err(GraphError::BadFraction { .. })
    ));
}

#[test]
fn drop_nodes_isolates_the_fraction_and_keeps_every_node() {
    let full = KnowledgeGraph::fully_connected();
    assert_eq!(full.num_edges(), NUM_NODE_PAIRS);
    assert_eq!(full.num_edges(), 53 * 52 / 2);
    let dropped = full.drop_nodes(0.4, 3).unwrap();
    // round(0.4 * 53) = 21 nodes isolated; the other 32 stay fully connected.
    let isolated = Class::categories()
        .filter(|c| dropped.degree(*c) == 0)
        .count();
    assert_eq!(isolated, 21);
    assert_eq!(dropped.num_edges(), 32 * 31 / 2);
    assert_eq!(dropped.num_nodes(), NUM_CATEGORIES);
    assert_eq!(
        dropped.normalized_adjacency().len(),
        NUM_CATEGORIES * NUM_CATEGORIES
    );
    assert_eq!(dropped, full.drop_nodes(0.4, 3).unwrap());
    assert_ne!(dropped, full.drop_nodes(0.4, 4).unwrap());
    assert!(matches!(
        full.drop_nodes(-0.1, 3),
        Err(GraphError::BadFraction { .. })
    ));
}

#[test]
fn random_graph_keeps_the_edge_count_and_differs() {
    let base = ring_graph();
    let random = base.random_like(5);
    assert_eq!(random.num_edges(), base.num_edges());
    assert_ne!(random, base);
    assert_eq!(random, base.random_like(5));
    assert_ne!(random, base.random_like(6));
    // Not just a relabelling of the ring: some node's degree differs from 4.
    assert!(Class::categories().any(|c| random.degree(c) != 4));
}

#[test]
fn graph_variants_parse_apply_and_round_trip() {
    let check = |text: &str, expected: GraphVariant| {
        let parsed: GraphVariant = text.parse().unwrap();
        assert_eq!(parsed, expected, "'{text}'");
        let again: GraphVariant = parsed.to_string().parse().unwrap();
        assert_eq!(again, expected, "display of '{text}' round-trips");
        let json = serde_json::to_string(&parsed).unwrap();
        assert_eq!(
            serde_json::from_str::<GraphVariant>(&json).unwrap(),
            expected
        );
    };
    check("mined", GraphVariant::Mined);
    check("drop-nodes:0.4", GraphVariant::DropNodes(0.4));
    check("drop-edges:0.2", GraphVariant::DropEdges(0.2));
    check("full", GraphVariant::FullyConnected);
    check("fully-connected", GraphVariant::FullyConnected);
    check("random", GraphVariant::Random { seed: 1 });
    check("random:42", GraphVariant::Random { seed: 42 });
    check("identity", GraphVariant::Identity);
    assert_eq!(
        serde_json::to_string(&GraphVariant::DropNodes(0.4)).unwrap(),
        "\"drop-nodes:0.4\""
    );
    for bad in [
        "drop-nodes",
        "drop-nodes:x",
        "drop-edges:1.2",
        "full:1",
        "identity:1",
        "random:-1",
        "tree",
        "",
    ] {
        let error = bad.parse::<GraphVariant>().unwrap_err();
        assert!(matches!(error, GraphError::BadVariant { .. }), "'{bad}'");
        assert!(error.to_string().contains(&format!("'{bad}'")), "{error}");
    }
    assert!(serde_json::from_str::<GraphVariant>("\"tree\"").is_err());

    let base = ring_graph();
    assert_eq!(GraphVariant::Mined.apply(&base).unwrap(), base);
    assert_eq!(
        GraphVariant::DropEdges(0.5).apply(&base).unwrap(),
        base.drop_edges(0.5, ABLATION_SEED).unwrap()
    );
    assert_eq!(
        GraphVariant::DropNodes(0.4).apply(&base).unwrap(),
        base.drop_nodes(0.4, ABLATION_SEED).unwrap()
    );
    assert_eq!(
        GraphVariant::FullyConnected
            .apply(&base)
            .unwrap()
            .num_edges(),
        NUM_NODE_PAIRS
    );
    assert_eq!(
        GraphVariant::Random { seed: 3 }.apply(&base).unwrap(),
        base.random_like(3)
    );
    // The identity graph has no edges, so its normalised adjacency is the identity.
    let identity = GraphVariant::Identity.apply(&base).unwrap();
    assert_eq!(identity.num_edges(), 0);
    let n = NUM_CATEGORIES;
    let adj = identity.normalized_adjacency();
    for (index, value) in adj.iter().enumerate() {
        let expected = if index / n == index % n { 1.0 } else { 0.0 };
        assert_eq!(*value, expected, "entry {index}");
    }
}

#[test]
fn json_round_trip_and_load_errors() {
    let dir = temp_dir("json");
    let graph = ring_graph().drop_edges(0.4, 2).unwrap();
    let path = dir.path().join("graph.json");
    graph.save_json(&path).unwrap();
    assert_eq!(KnowledgeGraph::load_json(&path).unwrap(), graph);
    // Serde (for embedding in configs) uses the same form.
    let via_serde: KnowledgeGraph =
        serde_json::from_str(&serde_json::to_string(&graph).unwrap()).unwrap();
    assert_eq!(via_serde, graph);

    let nodes: Vec<String> = Class::categories().map(|c| format!("\"{c}\"")).collect();
    let with_edges =
        |edges: &str| format!(r#"{{"nodes": [{}], "edges": [{edges}]}}"#, nodes.join(","));
    let check = |text: &str, fragment: &str| {
        let error = KnowledgeGraph::from_json(text, "my-graph.json").unwrap_err();
        let message = error.to_string();
        assert!(message.contains(fragment), "'{message}' lacks '{fragment}'");
        error
    };
    assert!(matches!(
        check(&with_edges(r#"["Mug", "Spoon"]"#), "'Spoon'"),
        GraphError::UnknownClass { .. }
    ));
    assert!(matches!(
        check(
            &with_edges(r#"["Mug", "Sofa"]"#),
            "Sofa is a structural class"
        ),
        GraphError::NotACategory { .. }
    ));
    assert!(matches!(
        check(&with_edges(r#"["Mug", "Mug"]"#), "self loop on Mug"),
        GraphError::SelfLoop { .. }
    ));
    let swapped = with_edges("").replacen(
        "\"HousePlant\",\"StoveKnob\"",
        "\"StoveKnob\",\"HousePlant\"",
        1,
    );
    assert!(matches!(
        check(&swapped, "position 0"),
        GraphError::NodeMismatch { position: 0, .. }
    ));
    assert!(matches!(
        check(
            r#"{"nodes": ["HousePlant"], "edges": []}"#,
            "1 nodes, expected 53"
        ),
        GraphError::NodeMismatch { .. }
    ));
    assert!(matches!(
        check("{\"nodes\": [", "my-graph.json"),
        GraphError::Json { .. }
    ));
    let error = KnowledgeGraph::load_json(&dir.path().join("absent.json")).unwrap_err();
    assert!(matches!(error, GraphError::Io { .. }) && error.to_string().contains("absent.json"));
}

#[test]
fn dot_output_lists_nodes_edges_and_highlights() {
    let graph = KnowledgeGraph::from_edges([(Mug, CoffeeMachine), (Sink, TableTop)]).unwrap();
    let dot = graph.to_dot(&[Mug, Apple]);
    assert!(dot.starts_with("graph knowledge {"));
    assert!(dot.trim_end().ends_with('}'));
    assert!(dot.contains("\"CoffeeMachine\" -- \"Mug\";"), "{dot}");
    assert!(dot.contains("\"Sink\" -- \"TableTop\";"));
    assert_eq!(dot.matches(" -- ").count(), 2);
    assert!(dot.contains("\"Mug\" [style=filled"));
    assert!(dot.contains("\"Apple\" [style=filled"));
    assert!(dot.contains("  \"Sink\";"));
    assert!(!dot.contains("\"Sink\" [style=filled"));
    let node_lines = dot
        .lines()
        .filter(|l| l.starts_with("  \"") && !l.contains(" -- "))
        .count();
    assert_eq!(node_lines, NUM_CATEGORIES);
}

/// How the builtin corpus size and threshold were chosen: prints the density of
/// the graph mined from `n` prior-corpus scenes per room at several thresholds,
/// and how much of the edge set survives a change of world seed (Jaccard).
/// Run with `cargo test --release -p sim --test integration density_sweep -- --ignored --nocapture`.
#[test]
#[ignore = "prints a table for choosing constants; takes ~30 s"]
fn density_sweep() {
    use sim::generator::{DEFAULT_WORLD_SEED, prior_corpus};
    let corpus = |per_room: usize, world_seed: u64| -> Vec<Scene> {
        RoomType::ALL
            .into_iter()
            .flat_map(|room| prior_corpus(PlacementLayout::Standard, room, per_room, world_seed))
            .collect()
    };
    for per_room in [10, 25, 50, 100, 200] {
        let (scenes, other_seed) = (corpus(per_room, DEFAULT_WORLD_SEED), corpus(per_room, 7));
        println!("{per_room} scenes/room:");
        for threshold in [3, 5, 10, 20, 40, 80] {
            let (graph, _) = KnowledgeGraph::mine(&scenes, threshold);
            let (other, _) = KnowledgeGraph::mine(&other_seed, threshold);
            let common = graph
                .edges()
                .iter()
                .filter(|(a, b)| other.has_edge(*a, *b))
                .count();
            let union = graph.num_edges() + other.num_edges() - common;
            println!(
                "  threshold {threshold:>2}: {:>3} edges, density {:>4.1}%, Jaccard vs world seed 7: {:.2}",
                graph.num_edges(),
                100.0 * graph.density(),
                common as f64 / union.max(1) as f64
            );
        }
    }
}

#[test]
fn builtin_graph_is_deterministic_sensible_and_in_the_density_band() {
    use sim::generator::DEFAULT_WORLD_SEED;
    use sim::graph::{BUILTIN_CORPUS_SCENES_PER_ROOM, BUILTIN_THRESHOLD};
    let (graph, report) = KnowledgeGraph::builtin_with_report(DEFAULT_WORLD_SEED);
    println!(
        "builtin graph: {} scenes, threshold {}, {} edges, density {:.1}%",
        report.scene_count,
        report.threshold,
        graph.num_edges(),
        100.0 * graph.density()
    );
    let names = |classes: Vec<Class>| classes.iter().map(|c| c.name()).collect::<Vec<_>>();
    let isolated: Vec<Class> = Class::categories()
        .filter(|c| graph.degree(*c) == 0)
        .collect();
    println!("isolated nodes: {:?}", names(isolated));
    for class in Class::categories() {
        println!("  {class}: {:?}", names(graph.neighbours(class)));
    }
    assert_eq!(report.scene_count, 4 * BUILTIN_CORPUS_SCENES_PER_ROOM);
    assert_eq!(report.threshold, BUILTIN_THRESHOLD);
    assert!(
        (0.05..=0.15).contains(&graph.density()),
        "density {:.3} outside the 5-15% band",
        graph.density()
    );
    assert_eq!(
        graph,
        KnowledgeGraph::builtin(DEFAULT_WORLD_SEED),
        "deterministic"
    );
    // Every edge is backed by a count above the threshold.
    for (a, b) in graph.edges() {
        assert!(
            report
                .pairs
                .iter()
                .any(|p| p.a == a && p.b == b && p.count > BUILTIN_THRESHOLD),
            "{a}-{b}"
        );
    }
    // The strongest placement priors (docs/WORLD.md, Placement priors) show up as edges.
    for (a, b) in [
        (Pan, StoveBurner),
        (StoveKnob, StoveBurner),
        (Mug, CoffeeMachine),
        (Painting, PaintingHanger),
        (Towel, TowelHolder),
        (Mirror, Sink),
    ] {
        assert!(graph.has_edge(a, b), "expected edge {a}-{b}");
    }
    // Every novel category is connected, so knowledge can reach it.
    for room in RoomType::ALL {
        for &novel in room.test_categories() {
            assert!(graph.degree(novel) > 0, "novel {novel} is isolated");
        }
    }
    // Cross-room nonsense does not.
    for (a, b) in [(Pan, Bed), (Toaster, ShowerDoor), (Lettuce, Laptop)] {
        assert!(!graph.has_edge(a, b), "unexpected edge {a}-{b}");
    }
}

#[test]
fn a_synonyms_file_extends_the_built_in_table_and_bad_entries_are_named() {
    let dir = temp_dir("synonyms");
    let path = write_in(
        &dir,
        "synonyms.json",
        r#"{"kitty": "HousePlant", "icebox": "Fridge"}"#,
    );
    let synonyms = Synonyms::load_json(&path).unwrap();
    assert_eq!(synonyms.lookup("icebox"), Some(Fridge));
    assert_eq!(synonyms.lookup("kitty"), Some(HousePlant));
    // The built-in names stay.
    assert_eq!(synonyms.lookup("refrigerator"), Some(Fridge));
    assert!(synonyms.len() > Synonyms::default().len());
    // The built-in extra table, written in the file format, loads back unchanged.
    let table = write_in(&dir, "builtin.json", &Synonyms::extra_table_json());
    assert_eq!(Synonyms::load_json(&table).unwrap(), Synonyms::default());

    for (text, problem) in [
        (r#"{"icebox": "Fridgee"}"#, "entry 'icebox'"),
        (r#"{"doorway": "Door"}"#, "structural class"),
        (r#"["icebox"]"#, "malformed"),
    ] {
        let bad = write_in(&dir, "bad.json", text);
        let error = Synonyms::load_json(&bad).unwrap_err().to_string();
        assert!(error.contains(problem), "{error}");
    }
}
