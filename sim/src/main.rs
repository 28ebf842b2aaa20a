//! `sim`: look at the world. Scene statistics, top-down pictures, the knowledge
//! graph, and scene files (export, check).
//!
//! Thin binary: flags are parsed here; the work lives in the `sim` library.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use serde::Serialize;
use sim::catalog::{Class, NUM_CATEGORIES, RoomType};
use sim::generator::{DEFAULT_WORLD_SEED, Split, generate_scene_in, split_scenes_in};
use sim::graph::{GraphVariant, KnowledgeGraph};
use sim::render::{ScenePicture, render_graph_png, render_scene_png};
use sim::scene_library::{SceneLibrary, write_library};
use sim::validate::{load_scene, save_scene};
use sim::world::{World, WorldConfig, WorldVersion};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "sim",
    version,
    about = "Inspect priornav's simulated rooms and scene priors"
)]
struct Cli {
    /// World seed: with (room, scene index) it determines every generated scene.
    #[arg(long, global = true, default_value_t = DEFAULT_WORLD_SEED)]
    world_seed: u64,
    /// World definition: v2 (default), v1, anchor, anchor-spread or anchor-spread-bathroom (docs/WORLD.md).
    #[arg(long, global = true, default_value = "v2")]
    world: WorldVersion,
    /// A world definition as JSON (the `world` object of a run's config.json) instead
    /// of --world's preset; `probe` keeps to the presets.
    #[arg(long, global = true, conflicts_with = "world")]
    world_file: Option<std::path::PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Per room type: reachable cells, shortest-path lengths, categories per scene, graph density.
    Stats {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Draw a scene top-down as a PNG (walls, furniture, objects, agent and field of view).
    Render {
        /// Room type: kitchen, living_room, bedroom, bathroom.
        #[arg(long)]
        room: Option<RoomType>,
        /// Scene index 1-30 (1-20 train, 21-25 validation, 26-30 test).
        #[arg(long)]
        scene: Option<u32>,
        /// Draw a scene file instead of a generated scene.
        #[arg(long, conflicts_with_all = ["room", "scene"])]
        file: Option<PathBuf>,
        /// Agent pose `x,y,heading` (heading 0-7, 0 = north, clockwise in 45 degree steps).
        #[arg(long, value_parser = parse_pose)]
        agent: Option<(u16, u16, u8)>,
        /// Highlight the instances of this category.
        #[arg(long, value_parser = parse_class)]
        target: Option<Class>,
        /// Output PNG path.
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw the knowledge graph (PNG, or Graphviz DOT with --dot); novel categories are marked.
    Graph {
        /// Output path: PNG, or with --dot DOT text, or with --json (or a name ending
        /// in .json) the graph as JSON.
        #[arg(long)]
        out: PathBuf,
        /// Write Graphviz DOT text instead of a PNG.
        #[arg(long, conflicts_with = "json")]
        dot: bool,
        /// Write the graph as JSON (nodes and edges by name), the format `learner
        /// train --graph-file` reads.
        #[arg(long)]
        json: bool,
        /// Build the graph from Visual Genome's relationships.json the paper's way
        /// instead of mining the built-in scene corpus.
        #[arg(long)]
        visual_genome: Option<PathBuf>,
        /// With --visual-genome: an edge needs one relation counted more than this
        /// many times (the paper: 3).
        #[arg(long, default_value_t = 3, requires = "visual_genome")]
        threshold: u32,
        /// With --visual-genome: extra object names as JSON, {"refrigerator":
        /// "Fridge", ..}, on top of the built-in table (`sim synonyms` prints it).
        #[arg(long, requires = "visual_genome")]
        synonyms: Option<PathBuf>,
        /// Mark the novel (test) categories of this room type; default: all rooms' novel categories.
        #[arg(long)]
        room: Option<RoomType>,
        /// The graph a run trains on with `learner train --graph VARIANT`, made from
        /// the mined (or Visual Genome) graph: mined (default), drop-nodes:F,
        /// drop-edges:F, full, random[:SEED] or identity (the ablations of Table 3).
        #[arg(long, default_value = "mined")]
        variant: GraphVariant,
    },
    /// Print the built-in synonym table (object names -> categories) in the format
    /// `sim graph --synonyms FILE` reads, as an example to extend.
    Synonyms,
    /// Write a generated scene as editable JSON, or with --split a whole split as a
    /// scene directory (scene files and the scenes.json manifest `--scenes DIR` reads).
    Export {
        /// Room type; with --split, default: all four.
        #[arg(long)]
        room: Option<RoomType>,
        /// Scene index 1-30 (1-20 train, 21-25 validation, 26-30 test).
        #[arg(long, required_unless_present = "split", conflicts_with = "split")]
        scene: Option<u32>,
        /// Write every scene of this split (train, val, test, or all) into the
        /// directory --out, with a manifest assigning each to its split.
        #[arg(long, value_parser = parse_export_split)]
        split: Option<Splits>,
        /// The scene file, or with --split the directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate a scene file (structure, then that every present target can be found),
    /// or a scene directory: its manifest and every scene it lists.
    Check { file: PathBuf },
    /// What the world gives away: names -> looks of novel categories, one ray -> class
    /// up close and beyond the recognition range (the acceptance probe of world v2).
    Probe {
        /// World seeds averaged over for names -> looks (seeds 1..=N).
        #[arg(long, default_value_t = 20)]
        seeds: u64,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// The world's edges, measured over every scene (1-30) and pose: how far small
    /// targets are recognised against the success distance, and whether a wall object
    /// beyond the recognition range shows (sim::edges). Measures the worlds of
    /// --worlds (the global --world is not read), or the one of --world-file.
    Edges {
        /// Worlds to measure, comma-separated.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "v2,anchor,anchor-spread,anchor-spread-bathroom"
        )]
        worlds: Vec<WorldVersion>,
        /// Print JSON instead of tables.
        #[arg(long)]
        json: bool,
    },
}

/// The splits `sim export --split` writes.
#[derive(Clone, Debug)]
struct Splits(Vec<Split>);

fn parse_export_split(text: &str) -> Result<Splits, String> {
    if text.eq_ignore_ascii_case("all") {
        return Ok(Splits(Split::ALL.to_vec()));
    }
    Split::parse(text)
        .map(|split| Splits(vec![split]))
        .ok_or_else(|| format!("unknown split '{text}' (train, val, test or all)"))
}

fn parse_class(text: &str) -> Result<Class, String> {
    Class::from_name(text)
        .ok_or_else(|| format!("unknown category '{text}' (CamelCase, e.g. CoffeeMachine)"))
}

fn parse_pose(text: &str) -> Result<(u16, u16, u8), String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, h] = parts.as_slice() else {
        return Err(format!("expected x,y,heading, got '{text}'"));
    };
    let x = x.parse().map_err(|_| format!("bad x in '{text}'"))?;
    let y = y.parse().map_err(|_| format!("bad y in '{text}'"))?;
    let h: u8 = h.parse().map_err(|_| format!("bad heading in '{text}'"))?;
    if h >= 8 {
        return Err(format!("heading must be 0-7, got {h}"));
    }
    Ok((x, y, h))
}

/// `RUST_LOG` (tracing-subscriber's filter syntax) turns on diagnostics on stderr;
/// without it nothing is printed. The other binaries install theirs with
/// `runtime::diagnostics::install`; sim depends on no workspace crate, so it installs
/// the same filter and output here.
fn install_diagnostics() {
    use tracing_subscriber::EnvFilter;
    let filter = match std::env::var("RUST_LOG") {
        Ok(text) if !text.trim().is_empty() => {
            EnvFilter::builder().parse(&text).unwrap_or_else(|error| {
                eprintln!(
                    "warning: RUST_LOG={text:?} is not a valid filter ({error}); diagnostics stay off"
                );
                EnvFilter::new("off")
            })
        }
        _ => EnvFilter::new("off"),
    };
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_env_filter(filter)
        .try_init();
}

fn main() -> ExitCode {
    install_diagnostics();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", sim::error_text::error_text(&err));
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    let world_config = match &cli.world_file {
        Some(path) => WorldConfig::load(path)?,
        None => WorldConfig::of_version(cli.world, cli.world_seed),
    };
    tracing::debug!(
        world = ?cli.world,
        world_file = ?cli.world_file,
        world_seed = cli.world_seed,
        "world configuration ready"
    );
    match cli.command {
        Command::Stats { json } => stats(cli.world_seed, &world_config, json),
        Command::Probe { seeds, json } => probe(cli.world, seeds, json),
        Command::Edges { worlds, json } => {
            let configs = match cli.world_file {
                Some(_) => vec![world_config],
                None => worlds
                    .iter()
                    .map(|v| WorldConfig::of_version(*v, cli.world_seed))
                    .collect(),
            };
            edges(&configs, cli.world_seed, json)
        }
        Command::Render {
            room,
            scene,
            file,
            agent,
            target,
            out,
        } => render(
            (file, room, scene),
            agent,
            target,
            &out,
            cli.world_seed,
            &world_config,
        ),
        Command::Graph {
            out,
            dot,
            json,
            visual_genome,
            threshold,
            synonyms,
            room,
            variant,
        } => {
            let base = match &visual_genome {
                Some(path) => graph_from_visual_genome(path, synonyms.as_deref(), threshold)?,
                None => KnowledgeGraph::builtin_in(world_config.layout, cli.world_seed),
            };
            let graph = variant
                .apply(&base)
                .with_context(|| format!("building the {variant} graph"))?;
            write_graph(&graph, room, dot, json, &out)
        }
        Command::Synonyms => {
            println!("{}", sim::graph::Synonyms::extra_table_json());
            Ok(())
        }
        Command::Export {
            room,
            scene,
            split,
            out,
        } => {
            let Some(Splits(splits)) = split else {
                let room = room.context("give --room with --scene")?;
                let index = scene.context("give --scene or --split")?;
                save_scene(
                    &out,
                    &generate_scene_in(world_config.layout, room, index, cli.world_seed),
                )?;
                println!("wrote {}", out.display());
                return Ok(());
            };
            let rooms = room.map_or(RoomType::ALL.to_vec(), |room| vec![room]);
            let mut scenes = Vec::new();
            for split in splits {
                for room in &rooms {
                    for scene in split_scenes_in(world_config.layout, *room, split, cli.world_seed)
                    {
                        scenes.push((split, scene));
                    }
                }
            }
            let manifest = write_library(&out, &scenes)?;
            println!("wrote {} scenes and {}", scenes.len(), manifest.display());
            Ok(())
        }
        Command::Check { file } if file.is_dir() => {
            let library = SceneLibrary::load(&file, &world_config)?;
            for room in library.rooms() {
                let counts: Vec<String> = Split::ALL
                    .iter()
                    .map(|split| {
                        let n = library.scenes(room, *split).len();
                        format!("{n} {}", split.name())
                    })
                    .collect();
                let trainable = match library.check_trainable(room, &world_config) {
                    Ok(()) => "ready to train".to_string(),
                    Err(error) => format!("cannot train: {error}"),
                };
                println!("{room}: {} scenes; {trainable}", counts.join(", "));
            }
            println!(
                "{}: ok ({} scenes)",
                library.manifest_path().display(),
                library.all().len()
            );
            Ok(())
        }
        Command::Check { file } => {
            let scene = load_scene(&file)?;
            let world = World::compile(&scene, &world_config)?;
            println!(
                "{}: ok ({} scene {}, {} reachable cells, {} target categories present)",
                file.display(),
                scene.room,
                scene.index,
                world.region_cells().len(),
                world.categories_present().len()
            );
            Ok(())
        }
    }
}

/// `sim render`: a scene (from a file, or generated) top-down as a PNG.
fn render(
    source: (Option<PathBuf>, Option<RoomType>, Option<u32>),
    agent: Option<(u16, u16, u8)>,
    target: Option<Class>,
    out: &Path,
    world_seed: u64,
    world_config: &WorldConfig,
) -> Result<()> {
    let scene = match source {
        (Some(path), _, _) => load_scene(&path)?,
        (None, Some(room), Some(index)) => {
            generate_scene_in(world_config.layout, room, index, world_seed)
        }
        _ => bail!("give --room and --scene, or --file"),
    };
    let mut picture = ScenePicture::new(&scene);
    picture.title = format!("{} scene {}", scene.room, scene.index);
    if let Some((x, y, heading)) = agent {
        let cell = sim::Cell::new(x, y);
        if !scene.is_inside(cell) {
            bail!("agent cell ({x}, {y}) is not inside the room");
        }
        picture.agent = Some((cell, heading));
        picture.fov = Some((world_config.fov_deg, world_config.visibility_m));
    }
    picture.target = target;
    render_scene_png(&picture, out)?;
    println!("wrote {}", out.display());
    Ok(())
}

/// `sim graph --visual-genome FILE`: the paper's graph from Visual Genome, with what
/// was counted and which names did not map printed.
fn graph_from_visual_genome(
    path: &Path,
    synonyms: Option<&Path>,
    threshold: u32,
) -> Result<KnowledgeGraph> {
    let synonyms = match synonyms {
        Some(file) => sim::graph::Synonyms::load_json(file)?,
        None => sim::graph::Synonyms::default(),
    };
    let (graph, report) = KnowledgeGraph::from_visual_genome(path, &synonyms, threshold)?;
    println!(
        "{}: {} images, {} relationships, {} between two categories; \
         threshold {threshold}: {} nodes, {} edges, density {:.1}%",
        path.display(),
        report.scene_count,
        report.relations_seen,
        report.relations_counted,
        graph.num_nodes(),
        graph.num_edges(),
        100.0 * graph.density()
    );
    if !report.unmapped_names.is_empty() {
        let shown: Vec<String> = report
            .unmapped_names
            .iter()
            .take(20)
            .map(|(name, count)| format!("{name} ({count})"))
            .collect();
        println!(
            "{} names map to no category (add them with --synonyms); most \
             frequent: {}",
            report.unmapped_names.len(),
            shown.join(", ")
        );
    }
    Ok(graph)
}

/// Writes `graph` as JSON (`--json`, or an output named *.json), Graphviz (`--dot`)
/// or a PNG, novel categories (of `room`, or of every room) highlighted.
fn write_graph(
    graph: &KnowledgeGraph,
    room: Option<RoomType>,
    dot: bool,
    json: bool,
    out: &Path,
) -> Result<()> {
    let novel: Vec<Class> = match room {
        Some(room) => room.test_categories().to_vec(),
        None => RoomType::ALL
            .iter()
            .flat_map(|r| r.test_categories())
            .copied()
            .collect(),
    };
    // An output named *.json gets the JSON form without asking for it.
    if json || out.extension().is_some_and(|e| e == "json") {
        graph.save_json(out)?;
    } else if dot {
        std::fs::write(out, graph.to_dot(&novel))
            .with_context(|| format!("cannot write {}", out.display()))?;
    } else {
        let names: Vec<&str> = Class::categories().map(Class::name).collect();
        let edges: Vec<(usize, usize)> = graph
            .edges()
            .into_iter()
            .map(|(a, b)| (a.index(), b.index()))
            .collect();
        let highlighted: Vec<bool> = Class::categories().map(|c| novel.contains(&c)).collect();
        let title = "knowledge graph (novel categories highlighted)";
        render_graph_png(&names, &edges, &highlighted, title, out)?;
    }
    println!("wrote {}", out.display());
    Ok(())
}

/// Summary of one room type's 30 scenes.
#[derive(Serialize)]
struct RoomStats {
    room: RoomType,
    scenes: usize,
    reachable_cells: Summary,
    /// Shortest path (actions, no stop) from every start state to every present category.
    shortest_path: Summary,
    /// Share of (start state, category) pairs whose shortest path is at least 5 actions.
    share_path_at_least_5: f64,
    /// The least start distance this world allows in the room type.
    min_start_actions: u32,
    /// (scene, present room category) pairs with no start that far away: that
    /// category is not a target in that scene.
    targets_without_starts: usize,
    /// (scene, present room category) pairs in all.
    targets_present: usize,
    /// `start_distance_histogram[L]`: (start state, category) pairs at shortest path L.
    start_distance_histogram: Vec<usize>,
    /// The random policy without Stop on training scenes, known objects, starts drawn
    /// as in training (`sim::probe::random_policy_without_stop`).
    random_success_rate: f64,
    random_spl: f64,
    random_episodes: usize,
    categories_per_scene: Summary,
    generate_ms_per_scene: f64,
    compile_ms_per_scene: f64,
}

#[derive(Serialize)]
struct GraphStats {
    nodes: usize,
    edges: usize,
    density: f64,
}

#[derive(Serialize)]
struct Stats {
    world_seed: u64,
    world: &'static str,
    rooms: Vec<RoomStats>,
    graph: GraphStats,
}

#[derive(Serialize, Clone, Copy)]
struct Summary {
    median: f64,
    min: f64,
    max: f64,
    mean: f64,
}

impl Summary {
    fn of(values: &mut [f64]) -> Summary {
        if values.is_empty() {
            return Summary {
                median: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                mean: f64::NAN,
            };
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        let median = if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        };
        Summary {
            median,
            min: values[0],
            max: values[n - 1],
            mean: values.iter().sum::<f64>() / n as f64,
        }
    }
}

/// Episodes of the random-policy estimate in `sim stats`.
const RANDOM_EPISODES: usize = 2000;

fn stats(world_seed: u64, cfg: &WorldConfig, json: bool) -> Result<()> {
    let mut rooms = Vec::new();
    for room in RoomType::ALL {
        let (mut cells, mut paths, mut cats) = (Vec::new(), Vec::new(), Vec::new());
        let (mut gen_s, mut compile_s) = (0.0, 0.0);
        let (mut targets_present, mut targets_without_starts) = (0, 0);
        let mut count = 0;
        for split in [Split::Train, Split::Val, Split::Test] {
            for index in split.indices() {
                let t0 = std::time::Instant::now();
                let scene = generate_scene_in(cfg.layout, room, index, world_seed);
                let t1 = std::time::Instant::now();
                let world = World::compile(&scene, cfg)
                    .with_context(|| format!("{room} scene {index} does not compile"))?;
                gen_s += (t1 - t0).as_secs_f64();
                compile_s += t1.elapsed().as_secs_f64();
                count += 1;
                cells.push(world.region_cells().len() as f64);
                let present: Vec<Class> = world
                    .categories_present()
                    .iter()
                    .copied()
                    .filter(|c| cfg.layout.all_categories(room).any(|r| r == *c))
                    .collect();
                cats.push(present.len() as f64);
                targets_present += present.len();
                targets_without_starts += present
                    .iter()
                    .filter(|c| world.start_states(**c).is_empty())
                    .count();
                for &class in &present {
                    for &state in world.start_states(class) {
                        if let Some(len) = world.shortest_path_len(state as usize, class, false) {
                            paths.push(len as f64);
                        }
                    }
                }
            }
        }
        let share5 = paths.iter().filter(|&&l| l >= 5.0).count() as f64 / paths.len().max(1) as f64;
        let longest = paths.iter().copied().fold(0.0, f64::max) as usize;
        let mut histogram = vec![0usize; longest + 1];
        for &length in &paths {
            histogram[length as usize] += 1;
        }
        let (random_success_rate, random_spl) =
            sim::probe::random_policy_without_stop(room, world_seed, cfg, RANDOM_EPISODES, 1)
                .with_context(|| format!("random policy in {room}"))?;
        rooms.push(RoomStats {
            room,
            scenes: count,
            reachable_cells: Summary::of(&mut cells),
            shortest_path: Summary::of(&mut paths),
            share_path_at_least_5: share5,
            min_start_actions: cfg.min_start_actions.of(room),
            targets_without_starts,
            targets_present,
            start_distance_histogram: histogram,
            random_success_rate,
            random_spl,
            random_episodes: RANDOM_EPISODES,
            categories_per_scene: Summary::of(&mut cats),
            generate_ms_per_scene: 1e3 * gen_s / count as f64,
            compile_ms_per_scene: 1e3 * compile_s / count as f64,
        });
    }
    let graph = KnowledgeGraph::builtin_in(cfg.layout, world_seed);
    let stats = Stats {
        world_seed,
        world: cfg.version.name(),
        rooms,
        graph: GraphStats {
            nodes: graph.num_nodes(),
            edges: graph.num_edges(),
            density: graph.density(),
        },
    };
    debug_assert_eq!(stats.graph.nodes, NUM_CATEGORIES);
    if json {
        println!("{}", serde_json::to_string_pretty(&stats)?);
        return Ok(());
    }
    println!(
        "world {}, seed {world_seed}: 30 scenes per room type (1-20 train, 21-25 val, 26-30 test)\n",
        stats.world
    );
    println!(
        "{:<12} {:>22} {:>24} {:>8} {:>5} {:>18} {:>14} {:>10}",
        "room",
        "reachable cells",
        "shortest path (actions)",
        ">=5",
        "min",
        "categories/scene",
        "random SR/SPL",
        "ms/scene"
    );
    for r in &stats.rooms {
        println!(
            "{:<12} {:>22} {:>24} {:>7.0}% {:>5} {:>18} {:>14} {:>10.2}",
            r.room.slug(),
            format!(
                "{:.0} [{:.0}-{:.0}]",
                r.reachable_cells.median, r.reachable_cells.min, r.reachable_cells.max
            ),
            format!(
                "{:.0} [{:.0}-{:.0}]",
                r.shortest_path.median, r.shortest_path.min, r.shortest_path.max
            ),
            100.0 * r.share_path_at_least_5,
            r.min_start_actions,
            format!(
                "{:.0} [{:.0}-{:.0}]",
                r.categories_per_scene.median,
                r.categories_per_scene.min,
                r.categories_per_scene.max
            ),
            format!(
                "{:.1}% / {:.1}%",
                100.0 * r.random_success_rate,
                100.0 * r.random_spl
            ),
            r.generate_ms_per_scene + r.compile_ms_per_scene,
        );
    }
    println!(
        "\nknowledge graph: {} nodes, {} edges, density {:.1}% of node pairs",
        stats.graph.nodes,
        stats.graph.edges,
        100.0 * stats.graph.density
    );
    println!(
        "(median [min-max]; reachable = free floor the agent can walk; paths from episode start states, without stop;\n random: uniform actions without Stop, {RANDOM_EPISODES} training episodes per room, known objects)"
    );
    Ok(())
}

fn probe(version: WorldVersion, seeds: u64, json: bool) -> Result<()> {
    let world_seeds: Vec<u64> = (1..=seeds.max(1)).collect();
    let mut rooms = Vec::new();
    for room in RoomType::ALL {
        rooms.push(
            sim::probe::probe_room(room, &world_seeds, |seed| {
                WorldConfig::of_version(version, seed)
            })
            .with_context(|| format!("probing {room}"))?,
        );
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rooms)?);
        return Ok(());
    }
    println!(
        "world {}: names -> looks over world seeds 1-{}; one ray -> class fitted on scenes {}-{}, scored on {}-{} (seed 1)\n",
        version.name(),
        world_seeds.len(),
        sim::probe::FIT_SCENES.start(),
        sim::probe::FIT_SCENES.end(),
        sim::probe::SCORE_SCENES.start(),
        sim::probe::SCORE_SCENES.end(),
    );
    println!(
        "{:<12} {:>22} {:>10} {:>22} {:>26}",
        "room", "names->looks (chance)", "R^2", "ray->class <= 1 m", "ray->class beyond range"
    );
    for r in &rooms {
        println!(
            "{:<12} {:>22} {:>10} {:>22} {:>26}",
            r.room.slug(),
            format!(
                "{:.0}% ({:.0}%)",
                100.0 * r.name_to_look_accuracy,
                100.0 * r.name_to_look_chance
            ),
            format!("{:.2}", r.name_to_look_r2),
            format!(
                "{:.1}% of {}",
                100.0 * r.ray_accuracy_within_1m,
                r.rays_within_1m
            ),
            format!(
                "{:.1}% of {}",
                100.0 * r.ray_accuracy_beyond_range,
                r.rays_beyond_range
            ),
        );
    }
    println!(
        "\n(world v2 targets: names->looks <= 2x chance; ray->class >= 95% within 1 m, <= 35% beyond range)"
    );
    Ok(())
}

/// `sim edges`: per world, a table of recognition against success and one of wall
/// objects beyond range, per room type.
fn edges(configs: &[WorldConfig], world_seed: u64, json: bool) -> Result<()> {
    use sim::edges::{SmallKind, measure_room};
    let mut all = Vec::new();
    for cfg in configs {
        for room in RoomType::ALL {
            all.push(
                measure_room(room, cfg, world_seed, sim::edges::SCENES)
                    .with_context(|| format!("measuring {room} in world {}", cfg.version.name()))?,
            );
        }
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&all)?);
        return Ok(());
    }
    let metres = |m: Option<f32>| m.map_or("any".to_string(), |m| format!("{m:.2}"));
    for (cfg, rooms) in configs.iter().zip(all.chunks(RoomType::ALL.len())) {
        println!(
            "world {}, seed {world_seed}: scenes {}-{}, every pose of the reachable region; small recognition range {} m, success distance {:.2} m\n",
            cfg.version.name(),
            sim::edges::SCENES.start(),
            sim::edges::SCENES.end(),
            metres(cfg.small_recognition_m),
            cfg.visibility_m,
        );
        println!(
            "(a) small targets recognised against success\n{:<12} {:>16} {:>10} {:>8} {:>9} {:>10} {:>24} {:>8} {:>7} {:>24}",
            "room",
            "small (recog.)",
            "pairs",
            "ray m",
            "centre m",
            "success m",
            "not visible (d/fov/los)",
            "actions",
            "starts",
            "max success m by kind"
        );
        for r in rooms {
            let a = &r.recognition;
            let kinds: Vec<String> = r
                .recognition_by_kind
                .iter()
                .map(|(kind, k)| match kind {
                    SmallKind::Surface => format!("s {:.3}", k.max_success_m),
                    SmallKind::WallFace => format!("w {:.3}", k.max_success_m),
                    SmallKind::WallOverFurniture => format!("wf {:.3}", k.max_success_m),
                })
                .collect();
            println!(
                "{:<12} {:>16} {:>10} {:>8.3} {:>9.3} {:>10.3} {:>24} {:>8} {:>7} {:>24}",
                r.room.slug(),
                format!("{} ({})", a.objects, a.recognised_objects),
                a.recognised_pairs,
                a.max_ray_m,
                a.max_centre_m,
                a.max_success_m,
                format!(
                    "{:.1}% ({}/{}/{})",
                    100.0 * a.not_visible_share(),
                    a.not_visible_beyond_success,
                    a.not_visible_outside_fov,
                    a.not_visible_occluded
                ),
                a.max_actions_to_success,
                a.recognised_at_starts,
                kinds.join(" "),
            );
        }
        println!(
            "\n(b) rays meeting a wall object they do not recognise, against the same pose without it\n{:<12} {:>12} {:>38} {:>10} {:>50}",
            "room",
            "bare faces",
            "on a wall face: rays/slot/det (>noise)",
            "max diff",
            "over furniture: rays/slot/det (objects, novel) to m"
        );
        for r in rooms {
            let (w, f) = (&r.wall_face_beyond, &r.wall_over_furniture_beyond);
            println!(
                "{:<12} {:>12} {:>38} {:>10.3} {:>50}",
                r.room.slug(),
                r.bare_face_rays_beyond,
                format!(
                    "{} / {} / {} ({})",
                    w.rays, w.slot_differs, w.detector_differs, w.detector_differs_beyond_noise
                ),
                w.max_score_difference.max(f.max_score_difference),
                format!(
                    "{} / {} / {} ({}, {}) {:.2}",
                    f.rays,
                    f.slot_differs,
                    f.detector_differs,
                    f.objects_told_apart,
                    f.novel_told_apart,
                    f.max_slot_differs_m
                ),
            );
        }
        let checks: Vec<String> = rooms
            .iter()
            .filter(|r| !r.checks.all_zero())
            .map(|r| format!("{}: {:?}", r.room.slug(), r.checks))
            .collect();
        if checks.is_empty() {
            println!(
                "\nchecks: every ray matches the world's records, every slot and detector reading is explained ({} rays)\n",
                rooms.iter().map(|r| r.checks.rays).sum::<usize>()
            );
        } else {
            println!("\nCHECKS FAILED: {}\n", checks.join("; "));
        }
    }
    println!(
        "(small: target instances on a surface or a wall, (recognised from some pose); pairs: (pose, instance) recognised by a ray;\n ray m: largest hit distance of a recognising ray (what recognition measures); centre m: eye to the instance's cell centre;\n success m: eye to its anchor, as the success check measures (s surface, w wall face, wf wall over furniture);\n not visible: share of pairs whose category is not visible, by reason: beyond the success distance / outside the field of view / line of sight;\n actions: most actions from a recognising pose to seeing the category; starts: pairs at episode-start distance (the world's minimum);\n bare faces: rays on a bare wall face beyond the small range; slot/det: rays whose slot / noiseless detector readings differ without the object,\n (>noise): of those, a score differs by more than the env's ±0.02 noise can hide; max diff: largest such score difference;\n objects: wall objects told apart, novel: of them the room's novel targets; to m: farthest ray whose slot tells one apart)"
    );
    Ok(())
}
