//! Tests of the top-down pictures: the PNG files are decoded and their pixels
//! checked, so a picture that silently stops showing furniture, the agent, its
//! field of view or the target's rings fails here.
//!
//! Pictures are written under cargo's per-test temporary directory
//! (`CARGO_TARGET_TMPDIR`), where they can be looked at after a run.

use sim::catalog::names::*;
use sim::render::{
    GRAPH_IMAGE_PX, KNOWN_NODE_COLOUR, NOVEL_NODE_COLOUR, RenderError, ScenePicture,
    render_graph_png, render_scene_png,
};
use sim::scene::Object;
use sim::{Cell, Placement, RoomType, Scene, Side};
use std::path::{Path, PathBuf};

/// A hand-built 11 x 9 kitchen: a counter run with sink and stove along the
/// north wall, a fridge in the north-east corner, a table with two chairs, small
/// objects on the counters and table, and a window, blinds, door, light switch
/// and painting on the walls. The south-east corner is cut off (non-rectangular).
fn kitchen() -> Scene {
    let furniture = |class, cells: &[(u16, u16)]| Object {
        class,
        placement: Placement::Furniture {
            cells: cells.iter().map(|&(x, y)| Cell::new(x, y)).collect(),
        },
    };
    let small = |class, x, y| Object {
        class,
        placement: Placement::Surface {
            cell: Cell::new(x, y),
        },
    };
    let wall = |class, x, y, side| Object {
        class,
        placement: Placement::Wall {
            cell: Cell::new(x, y),
            side,
        },
    };
    Scene {
        room: RoomType::Kitchen,
        index: 0,
        seed: 7,
        width: 11,
        height: 9,
        footprint: [
            "###########",
            "#.........#",
            "#.........#",
            "#.........#",
            "#.........#",
            "#.........#",
            "#.........#",
            "#......####",
            "###########",
        ]
        .map(String::from)
        .to_vec(),
        objects: vec![
            furniture(TableTop, &[(1, 1), (2, 1), (3, 1), (4, 1)]),
            furniture(Sink, &[(5, 1)]),
            furniture(StoveBurner, &[(6, 1), (7, 1)]),
            furniture(Fridge, &[(9, 1), (9, 2)]),
            furniture(TableTop, &[(4, 4), (5, 4), (4, 5), (5, 5)]),
            furniture(Chair, &[(3, 4)]),
            furniture(Chair, &[(6, 5)]),
            small(CoffeeMachine, 1, 1),
            small(Mug, 2, 1),
            small(Toaster, 4, 1),
            small(Pan, 6, 1),
            small(StoveKnob, 7, 1),
            small(Apple, 4, 4),
            small(Tomato, 5, 4),
            small(Bowl, 5, 5),
            small(Mug, 4, 5),
            wall(Window, 5, 1, Side::North),
            wall(Blinds, 4, 1, Side::North),
            wall(Door, 1, 7, Side::West),
            wall(LightSwitch, 1, 6, Side::West),
            wall(Painting, 9, 4, Side::East),
        ],
    }
}

/// The agent's recent trajectory in [`kitchen`], ending at (3, 5) facing north-east.
fn trajectory() -> Vec<(Cell, u8)> {
    vec![
        (Cell::new(2, 7), 0),
        (Cell::new(2, 6), 0),
        (Cell::new(2, 6), 1),
        (Cell::new(3, 5), 1),
    ]
}

fn out_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A decoded RGB picture.
struct Rgb {
    width: u32,
    height: u32,
    /// `[height][width][3]`
    pixels: Vec<u8>,
}

impl Rgb {
    fn at(&self, (x, y): (u32, u32)) -> [u8; 3] {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// Most frequent colour inside `cell`, 3 px in from its edges (skips grid lines).
    fn cell_mode(&self, picture: &ScenePicture, cell: Cell) -> [u8; 3] {
        let (cx, cy) = picture.cell_centre_px(cell);
        let half = picture.cell_px / 2 - 3;
        let mut counts: Vec<([u8; 3], usize)> = Vec::new();
        for y in cy - half..cy + half {
            for x in cx - half..cx + half {
                let colour = self.at((x, y));
                match counts.iter_mut().find(|(c, _)| *c == colour) {
                    Some(entry) => entry.1 += 1,
                    None => counts.push((colour, 1)),
                }
            }
        }
        counts.into_iter().max_by_key(|e| e.1).unwrap().0
    }

    fn count(&self, colour: [u8; 3]) -> usize {
        self.pixels
            .chunks_exact(3)
            .filter(|p| p == &colour.as_slice())
            .count()
    }
}

fn decode(path: &Path) -> Rgb {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    pixels.truncate(info.buffer_size());
    Rgb {
        width: info.width,
        height: info.height,
        pixels,
    }
}

fn render(picture: &ScenePicture, name: &str) -> Rgb {
    let path = out_dir().join(name);
    render_scene_png(picture, &path).unwrap();
    decode(&path)
}

/// The 8-byte PNG signature and the IHDR chunk's width and height, read raw.
fn png_header(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn the_png_has_the_size_the_layout_promises() {
    let scene = kitchen();
    let picture = ScenePicture::new(&scene)
        .with_agent(Cell::new(3, 5), 1)
        .with_fov(90.0, 1.0)
        .with_path(trajectory())
        .with_target(Mug)
        .with_title("hand-built kitchen");
    let path = out_dir().join("kitchen.png");
    render_scene_png(&picture, &path).unwrap();
    let expected = picture.image_size().unwrap();
    assert_eq!(png_header(&path), expected);
    let decoded = decode(&path);
    assert_eq!((decoded.width, decoded.height), expected);
    // The map takes width * cell_px in a one-cell wall frame: 8 more px per cell
    // widen the picture by 8 * (width + 2) (the legend beside it does not depend
    // on the cell size).
    let size = |cell_px| picture.clone().with_cell_px(cell_px).image_size().unwrap();
    let (w32, h32) = size(32);
    let (w40, h40) = size(40);
    assert_eq!(w40 - w32, 8 * (scene.width as u32 + 2));
    assert!(h32 >= 32 * scene.height as u32 && h40 >= h32);
    // Once the map is taller than the legend, height grows with cells too.
    let (w64, h64) = size(64);
    let (w72, h72) = size(72);
    assert_eq!(w72 - w64, 8 * (scene.width as u32 + 2));
    assert_eq!(h72 - h64, 8 * (scene.height as u32 + 2));
}

#[test]
fn furniture_floor_and_walls_have_different_colours() {
    let scene = kitchen();
    let picture = ScenePicture::new(&scene);
    let image = render(&picture, "plain.png");
    let floor = image.cell_mode(&picture, Cell::new(7, 3));
    assert_eq!(
        image.cell_mode(&picture, Cell::new(2, 3)),
        floor,
        "floor is uniform"
    );
    let outside = image.cell_mode(&picture, Cell::new(0, 3));
    assert_ne!(outside, floor, "walls look like floor");
    assert_eq!(image.cell_mode(&picture, Cell::new(9, 8)), outside);
    let fridge = image.cell_mode(&picture, Cell::new(9, 2));
    let chair = image.cell_mode(&picture, Cell::new(6, 5));
    for (name, colour) in [("fridge", fridge), ("chair", chair)] {
        assert_ne!(colour, floor, "{name} looks like floor");
        assert_ne!(colour, outside, "{name} looks like a wall");
    }
    assert_ne!(fridge, chair, "two classes share a colour");
    // Both chairs are one class, so one colour.
    assert_eq!(image.cell_mode(&picture, Cell::new(3, 4)), chair);
    // A small object's dot covers its cell's centre in another colour than the table.
    let table_free_pixel = image.at({
        let (x, y) = picture.cell_centre_px(Cell::new(4, 4));
        (x - picture.cell_px / 2 + 3, y - picture.cell_px / 2 + 3)
    });
    assert_ne!(
        image.at(picture.cell_centre_px(Cell::new(4, 4))),
        table_free_pixel
    );
}

#[test]
fn the_agent_and_its_field_of_view_change_the_picture() {
    let scene = kitchen();
    let bare = ScenePicture::new(&scene);
    let agent = bare.clone().with_agent(Cell::new(3, 5), 1);
    let with_fov = agent.clone().with_fov(90.0, 1.0);
    let bare_image = render(&bare, "bare.png");
    let agent_image = render(&agent, "agent.png");
    let fov_image = render(&with_fov, "fov.png");
    let agent_centre = bare.cell_centre_px(Cell::new(3, 5));
    assert_ne!(bare_image.at(agent_centre), agent_image.at(agent_centre));
    // Facing north-east, the wedge covers the floor cell two steps ahead
    // diagonally (0.71 m away) ...
    let ahead = bare.cell_centre_px(Cell::new(5, 3));
    assert_eq!(bare_image.at(ahead), agent_image.at(ahead));
    assert_ne!(agent_image.at(ahead), fov_image.at(ahead));
    // ... but neither the floor behind the agent nor floor beyond its range.
    for cell in [
        Cell::new(1, 5),
        Cell::new(2, 6),
        Cell::new(7, 1),
        Cell::new(8, 3),
    ] {
        let pixel = bare.cell_centre_px(cell);
        assert_eq!(
            agent_image.at(pixel),
            fov_image.at(pixel),
            "{cell} in the wedge"
        );
    }
    // Turning the agent round moves the wedge away.
    let turned = render(
        &bare
            .clone()
            .with_agent(Cell::new(3, 5), 5)
            .with_fov(90.0, 1.0),
        "turned.png",
    );
    assert_eq!(turned.at(ahead), agent_image.at(ahead));
}

#[test]
fn the_target_instances_are_ringed_and_nothing_else() {
    let scene = kitchen();
    let plain = ScenePicture::new(&scene);
    let targeted = plain.clone().with_target(Mug);
    let plain_image = render(&plain, "untargeted.png");
    let target_image = render(&targeted, "targeted.png");
    let ring_point = |cell: Cell| {
        let (x, y) = plain.cell_centre_px(cell);
        (x + (0.47 * plain.cell_px as f64) as u32, y)
    };
    for mug in [Cell::new(2, 1), Cell::new(4, 5)] {
        assert_ne!(
            plain_image.at(ring_point(mug)),
            target_image.at(ring_point(mug)),
            "mug at {mug} not ringed"
        );
    }
    for other in [Cell::new(6, 1), Cell::new(5, 5)] {
        assert_eq!(
            plain_image.at(ring_point(other)),
            target_image.at(ring_point(other)),
            "{other} ringed but not a mug"
        );
    }
}

#[test]
fn a_path_is_drawn_through_its_cells() {
    let scene = kitchen();
    let plain = ScenePicture::new(&scene);
    let with_path = plain.clone().with_path(trajectory());
    let plain_image = render(&plain, "no-path.png");
    let path_image = render(&with_path, "path.png");
    for (cell, _) in trajectory() {
        let pixel = plain.cell_centre_px(cell);
        assert_ne!(
            plain_image.at(pixel),
            path_image.at(pixel),
            "{cell} not on the path"
        );
    }
    let off_path = plain.cell_centre_px(Cell::new(8, 6));
    assert_eq!(plain_image.at(off_path), path_image.at(off_path));
}

#[test]
fn a_missing_output_directory_is_an_error_naming_it() {
    let scene = kitchen();
    let out = out_dir().join("no-such-directory").join("scene.png");
    let error = render_scene_png(&ScenePicture::new(&scene), &out).unwrap_err();
    assert!(
        matches!(error, RenderError::MissingDirectory { .. }),
        "{error:?}"
    );
    assert!(
        error.to_string().contains(&out.display().to_string()),
        "{error}"
    );
    assert!(!out.exists());
    let error = render_graph_png(&["Mug"], &[], &[false], "g", &out).unwrap_err();
    assert!(error.to_string().contains("no-such-directory"), "{error}");
}

#[test]
fn unusable_settings_are_refused_with_the_reason() {
    let scene = kitchen();
    let out = out_dir().join("never-written.png");
    let check = |picture: ScenePicture, needle: &str| {
        let error = render_scene_png(&picture, &out).unwrap_err();
        assert!(matches!(error, RenderError::BadPicture { .. }), "{error:?}");
        assert!(
            error.to_string().contains(needle),
            "{error} lacks {needle:?}"
        );
        assert!(!out.exists());
    };
    let picture = || ScenePicture::new(&scene);
    check(picture().with_cell_px(2), "cell_px 2");
    check(picture().with_agent(Cell::new(3, 5), 8), "heading 8");
    check(picture().with_agent(Cell::new(11, 2), 0), "(11, 2)");
    check(
        picture().with_agent(Cell::new(3, 5), 0).with_fov(0.0, 1.0),
        "field of view",
    );
    check(
        picture().with_path(vec![(Cell::new(1, 99), 0)]),
        "path step 0",
    );
    check(picture().with_target(sim::Class(250)), "250");
}

#[test]
fn the_graph_picture_is_square_and_shows_novel_nodes() {
    let names = ["Mug", "Apple", "CoffeeMachine", "Fridge", "Sink", "Toaster"];
    let edges = [(0, 2), (1, 3), (0, 4), (5, 2), (2, 3)];
    let dir = out_dir();
    let plain = dir.join("graph-plain.png");
    let novel = dir.join("graph-novel.png");
    render_graph_png(&names, &edges, &[false; 6], "six nodes", &plain).unwrap();
    let highlighted = [true, true, false, false, false, true];
    render_graph_png(&names, &edges, &highlighted, "six nodes", &novel).unwrap();
    for path in [&plain, &novel] {
        assert_eq!(png_header(path), (GRAPH_IMAGE_PX, GRAPH_IMAGE_PX));
    }
    let rgb = |c: plotters::style::RGBColor| [c.0, c.1, c.2];
    let (plain, novel) = (decode(&plain), decode(&novel));
    // The legend shows one swatch of each colour; nodes add more.
    let novel_in_plain = plain.count(rgb(NOVEL_NODE_COLOUR));
    let novel_in_novel = novel.count(rgb(NOVEL_NODE_COLOUR));
    assert!(
        novel_in_novel > novel_in_plain + 3 * 100,
        "{novel_in_novel} vs {novel_in_plain}"
    );
    assert!(plain.count(rgb(KNOWN_NODE_COLOUR)) > novel.count(rgb(KNOWN_NODE_COLOUR)));
}

#[test]
fn inconsistent_graphs_are_refused() {
    let out = out_dir().join("bad-graph.png");
    let check = |names: &[&str], edges: &[(usize, usize)], flags: &[bool], needle: &str| {
        let error = render_graph_png(names, edges, flags, "bad", &out).unwrap_err();
        assert!(matches!(error, RenderError::BadGraph { .. }), "{error:?}");
        assert!(
            error.to_string().contains(needle),
            "{error} lacks {needle:?}"
        );
    };
    check(
        &["Mug", "Apple"],
        &[(0, 1), (1, 2)],
        &[false, true],
        "edge #1 (1, 2)",
    );
    check(
        &["Mug", "Apple"],
        &[],
        &[false],
        "1 highlight flags for 2 nodes",
    );
    check(&[], &[], &[], "no nodes");
    assert!(!out.exists());
}

#[test]
fn the_full_53_category_graph_renders() {
    use rand::{RngExt, SeedableRng};
    use sim::catalog::NUM_CATEGORIES;
    let categories: Vec<sim::Class> = sim::Class::categories().collect();
    let names: Vec<&str> = categories.iter().map(|c| c.name()).collect();
    // Novel in the paper's sense: a test object of some room and a training object of none.
    let novel: Vec<bool> = categories
        .iter()
        .map(|c| {
            RoomType::ALL
                .iter()
                .all(|r| !r.train_categories().contains(c))
                && RoomType::ALL
                    .iter()
                    .any(|r| r.test_categories().contains(c))
        })
        .collect();
    assert_eq!(novel.iter().filter(|n| **n).count(), 7);
    // About 10% of pairs, like the mined graph.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let edges: Vec<(usize, usize)> = (0..NUM_CATEGORIES)
        .flat_map(|a| (a + 1..NUM_CATEGORIES).map(move |b| (a, b)))
        .filter(|_| rng.random_bool(0.1))
        .collect();
    let path = out_dir().join("graph-53.png");
    render_graph_png(
        &names,
        &edges,
        &novel,
        "knowledge graph (random edges)",
        &path,
    )
    .unwrap();
    assert_eq!(png_header(&path), (GRAPH_IMAGE_PX, GRAPH_IMAGE_PX));
}

#[test]
fn objects_off_the_grid_are_skipped_not_a_panic() {
    // Unvalidated data (a hand-edited file): pictures are for debugging such scenes.
    let mut scene = kitchen();
    scene.objects.push(Object {
        class: Sofa,
        placement: Placement::Furniture {
            cells: vec![Cell::new(50, 50), Cell::new(10, 3)],
        },
    });
    scene.objects.push(Object {
        class: Book,
        placement: Placement::Surface {
            cell: Cell::new(99, 0),
        },
    });
    scene.objects.push(Object {
        class: Mirror,
        placement: Placement::Wall {
            cell: Cell::new(0, 200),
            side: Side::North,
        },
    });
    scene.footprint[2].truncate(4); // a short row reads as outside
    let picture = ScenePicture::new(&scene).with_target(Sofa);
    let image = render(&picture, "off-grid.png");
    assert_eq!((image.width, image.height), picture.image_size().unwrap());
}
