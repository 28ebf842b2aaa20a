//! Top-down PNG pictures: a scene with its furniture, wall and small objects, an
//! agent pose with its field of view, a trajectory and the target's instances
//! ([`render_scene_png`], or in memory with [`render_scene_rgb`]); and the knowledge
//! graph as a circle layout ([`render_graph_png`]).
//!
//! Pictures are for people: debugging the generator and the priors, looking at
//! what an agent did in an episode, and showing the graph. They are drawn with
//! plotters' bitmap backend; text uses DejaVu Sans, bundled in `sim/assets/`
//! (license in `sim/assets/LICENSE-DejaVu.txt`) because plotters' `ab_glyph`
//! font path has no system font lookup. Text is rasterised into a coverage mask
//! first ([`TextMask`]) so labels can be placed precisely and drawn at any angle
//! (the graph's labels point away from the circle).
//!
//! Scene coordinates follow [`crate::scene`]: x east = right, y south = down,
//! cell `(x, y)` spans `[x * 0.25, (x + 1) * 0.25]` metres; the map is drawn at
//! `cell_px` pixels per cell.

use crate::catalog::{Class, NUM_CLASSES};
use crate::scene::{CELL_SIZE_M, Cell, Placement, Scene, Side};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod graph;
mod layout;
mod scene;
mod text;

use graph::*;
use layout::*;
use scene::*;
use text::*;

/// The bundled DejaVu Sans (Bitstream Vera derived; see `sim/assets/LICENSE-DejaVu.txt`).
pub static DEJAVU_SANS_TTF: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Family name the bundled font is registered under for this module's text.
pub const FONT_FAMILY: &str = "DejaVu Sans";

/// Default pixels per 0.25 m cell: big enough for a two-letter code inside a
/// small object's dot and a short name on a piece of furniture.
pub const DEFAULT_CELL_PX: u32 = 32;
/// Smallest accepted `cell_px`: below it arrows, dots and bars merge into blobs.
pub const MIN_CELL_PX: u32 = 8;
/// Largest accepted `cell_px`: keeps a 40 x 40-cell living room under ~10k pixels a side.
pub const MAX_CELL_PX: u32 = 256;
/// Largest accepted image side, so a bad scene size cannot ask for gigabytes.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;
/// Number of agent headings (45 degrees each, 0 = north, clockwise) *(paper)*.
pub const NUM_HEADINGS: u8 = 8;
/// Field of view of the agent's camera in degrees *(paper)*.
pub const PAPER_FOV_DEG: f32 = 90.0;
/// Distance within which a target counts as visible, in metres *(paper)*.
pub const PAPER_VISIBILITY_RANGE_M: f32 = 1.0;

/// Side of a knowledge-graph picture in pixels: 53 radial labels at 17 px stay
/// apart on a circle of this size.
pub const GRAPH_IMAGE_PX: u32 = 1400;
/// Fill of a known (training) category's node in the graph picture.
pub const KNOWN_NODE_COLOUR: RGBColor = RGBColor(52, 101, 164);
/// Fill of a highlighted (novel, test-only) category's node in the graph picture.
pub const NOVEL_NODE_COLOUR: RGBColor = RGBColor(232, 113, 10);

/// Everything that can go wrong while drawing a picture.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The output file's directory does not exist; nothing was written.
    #[error("cannot write picture {path}: directory {dir} does not exist")]
    MissingDirectory { path: PathBuf, dir: PathBuf },
    /// Drawing, encoding or writing the PNG failed (permissions, disk full, ...).
    #[error("cannot draw or write picture {path}: {message}")]
    Draw { path: PathBuf, message: String },
    /// The bundled font could not be parsed or looked up.
    #[error("cannot load the bundled font {FONT_FAMILY}: {message}")]
    Font { message: String },
    /// The picture's settings are unusable (cell size, heading, agent or path
    /// off the grid, field of view, unknown class index).
    #[error("bad scene picture: {reason}")]
    BadPicture { reason: String },
    /// The graph's inputs disagree (edge to a missing node, wrong number of
    /// highlight flags, no nodes).
    #[error("bad graph picture {path}: {reason}")]
    BadGraph { path: PathBuf, reason: String },
}

/// What to draw in a top-down scene picture. Build with [`ScenePicture::new`]
/// and the `with_*` methods, or fill the fields directly.
#[derive(Clone, Debug)]
pub struct ScenePicture<'a> {
    pub scene: &'a Scene,
    /// Pixels per 0.25 m cell, [`MIN_CELL_PX`]..=[`MAX_CELL_PX`].
    pub cell_px: u32,
    /// Agent cell and heading (0..8, 0 = north (y - 1), clockwise, 45 degrees each),
    /// drawn as an arrow.
    pub agent: Option<(Cell, u8)>,
    /// Field of view (degrees, range in metres), drawn as a translucent wedge
    /// from the agent; ignored without an agent.
    pub fov: Option<(f32, f32)>,
    /// A trajectory of (cell, heading) states, drawn as a polyline with a heading
    /// tick per state, its start and end marked.
    pub path: Vec<(Cell, u8)>,
    /// Category whose instances are ringed.
    pub target: Option<Class>,
    /// Line of text above the map.
    pub title: String,
}

impl<'a> ScenePicture<'a> {
    /// The scene alone, at [`DEFAULT_CELL_PX`], titled with its room and index.
    pub fn new(scene: &'a Scene) -> ScenePicture<'a> {
        ScenePicture {
            scene,
            cell_px: DEFAULT_CELL_PX,
            agent: None,
            fov: None,
            path: Vec::new(),
            target: None,
            title: format!("{} {}", scene.room, scene.index),
        }
    }

    pub fn with_cell_px(mut self, cell_px: u32) -> Self {
        self.cell_px = cell_px;
        self
    }

    /// Agent at `cell` facing `heading` (0 = north, clockwise in 45-degree steps).
    pub fn with_agent(mut self, cell: Cell, heading: u8) -> Self {
        self.agent = Some((cell, heading));
        self
    }

    /// Field-of-view wedge: `fov_deg` wide, `range_m` deep.
    pub fn with_fov(mut self, fov_deg: f32, range_m: f32) -> Self {
        self.fov = Some((fov_deg, range_m));
        self
    }

    pub fn with_path(mut self, path: Vec<(Cell, u8)>) -> Self {
        self.path = path;
        self
    }

    pub fn with_target(mut self, target: Class) -> Self {
        self.target = Some(target);
        self
    }

    pub fn with_title(mut self, title: impl Into<String>) -> Self {
        self.title = title.into();
        self
    }

    /// Width and height in pixels of the PNG [`render_scene_png`] writes: the map
    /// (`width * cell_px` by `height * cell_px`) in a one-cell wall frame, plus
    /// margins, title, cell coordinates, scale bar and legend (whose size depends
    /// on the classes present).
    pub fn image_size(&self) -> Result<(u32, u32), RenderError> {
        Ok(SceneLayout::new(self)?.image_size)
    }

    /// Pixel coordinates (x right, y down) of the centre of `cell` in the PNG.
    pub fn cell_centre_px(&self, cell: Cell) -> (u32, u32) {
        let c = self.cell_px;
        (
            MAP_LEFT_PX + (cell.x as u32 + 1) * c + c / 2,
            MAP_TOP_PX + (cell.y as u32 + 1) * c + c / 2,
        )
    }

    /// Checks the settings against the scene; see [`RenderError::BadPicture`].
    fn validate(&self) -> Result<(), RenderError> {
        let bad = |reason: String| Err(RenderError::BadPicture { reason });
        let scene = self.scene;
        if !(MIN_CELL_PX..=MAX_CELL_PX).contains(&self.cell_px) {
            return bad(format!(
                "cell_px {} is outside {MIN_CELL_PX}..={MAX_CELL_PX}",
                self.cell_px
            ));
        }
        if scene.width == 0 || scene.height == 0 {
            return bad(format!(
                "scene is {} x {} cells; it needs at least one",
                scene.width, scene.height
            ));
        }
        let on_grid = |cell: Cell| cell.x < scene.width && cell.y < scene.height;
        if let Some((cell, heading)) = self.agent {
            if !on_grid(cell) {
                return bad(format!(
                    "agent cell {cell} is off the {} x {} grid",
                    scene.width, scene.height
                ));
            }
            if heading >= NUM_HEADINGS {
                return bad(format!(
                    "agent heading {heading} is not in 0..{NUM_HEADINGS}"
                ));
            }
        }
        if let Some((fov_deg, range_m)) = self.fov
            && !(fov_deg > 0.0 && fov_deg <= 360.0 && range_m > 0.0 && range_m <= 100.0)
        {
            return bad(format!(
                "field of view {fov_deg} deg / {range_m} m: need 0 < deg <= 360 and 0 < m <= 100"
            ));
        }
        for (step, &(cell, heading)) in self.path.iter().enumerate() {
            if !on_grid(cell) || heading >= NUM_HEADINGS {
                return bad(format!(
                    "path step {step} ({cell}, heading {heading}) is off the grid or has a heading outside 0..{NUM_HEADINGS}"
                ));
            }
        }
        for (index, object) in scene.objects.iter().enumerate() {
            if object.class.index() >= NUM_CLASSES {
                return bad(format!(
                    "object #{index} has class index {}, but there are {NUM_CLASSES} classes",
                    object.class.index()
                ));
            }
        }
        if let Some(target) = self.target
            && target.index() >= NUM_CLASSES
        {
            return bad(format!(
                "target class index {} is not below {NUM_CLASSES}",
                target.index()
            ));
        }
        Ok(())
    }
}

/// Draws `picture` and writes it to `out` as a PNG of [`ScenePicture::image_size`].
pub fn render_scene_png(picture: &ScenePicture, out: &Path) -> Result<(), RenderError> {
    let layout = SceneLayout::new(picture)?;
    check_output_directory(out)?;
    let backend = BitMapBackend::new(out, layout.image_size);
    let canvas = backend.into_drawing_area();
    let draw_error = |message: String| RenderError::Draw {
        path: out.to_path_buf(),
        message,
    };
    draw_scene(&canvas, picture, &layout).map_err(draw_error)?;
    canvas.present().map_err(|e| draw_error(e.to_string()))
}

/// Draws `picture` in memory instead of a file: `(rgb, width, height)`, `rgb` row-major
/// `[height][width][3]` bytes, the pixels [`render_scene_png`] would write (the Python
/// environment's `render()` returns them as an array).
pub fn render_scene_rgb(picture: &ScenePicture) -> Result<(Vec<u8>, u32, u32), RenderError> {
    let layout = SceneLayout::new(picture)?;
    let (width, height) = layout.image_size;
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let canvas = BitMapBackend::with_buffer(&mut rgb, layout.image_size).into_drawing_area();
        let draw_error = |message: String| RenderError::Draw {
            path: PathBuf::from("(memory)"),
            message,
        };
        draw_scene(&canvas, picture, &layout).map_err(draw_error)?;
        canvas.present().map_err(|e| draw_error(e.to_string()))?;
    }
    Ok((rgb, width, height))
}

/// Draws the knowledge graph: `node_names[i]` on a circle in the given order
/// (clockwise from the top), `edges` as lines between node indices,
/// `highlighted[i]` (novel categories) in [`NOVEL_NODE_COLOUR`], the others in
/// [`KNOWN_NODE_COLOUR`]. Writes a [`GRAPH_IMAGE_PX`]-square PNG to `out`.
pub fn render_graph_png(
    node_names: &[&str],
    edges: &[(usize, usize)],
    highlighted: &[bool],
    title: &str,
    out: &Path,
) -> Result<(), RenderError> {
    let bad = |reason: String| RenderError::BadGraph {
        path: out.to_path_buf(),
        reason,
    };
    if node_names.is_empty() {
        return Err(bad("the graph has no nodes".into()));
    }
    if highlighted.len() != node_names.len() {
        return Err(bad(format!(
            "{} highlight flags for {} nodes",
            highlighted.len(),
            node_names.len()
        )));
    }
    if let Some((index, &(a, b))) = edges
        .iter()
        .enumerate()
        .find(|(_, (a, b))| *a >= node_names.len() || *b >= node_names.len())
    {
        return Err(bad(format!(
            "edge #{index} ({a}, {b}) refers to a node beyond the {} nodes",
            node_names.len()
        )));
    }
    ensure_fonts_registered()?;
    check_output_directory(out)?;
    let backend = BitMapBackend::new(out, (GRAPH_IMAGE_PX, GRAPH_IMAGE_PX));
    let canvas = backend.into_drawing_area();
    let draw_error = |message: String| RenderError::Draw {
        path: out.to_path_buf(),
        message,
    };
    draw_graph(&canvas, node_names, edges, highlighted, title).map_err(draw_error)?;
    canvas.present().map_err(|e| draw_error(e.to_string()))
}

/// Registers the bundled DejaVu Sans under [`FONT_FAMILY`] and as plotters'
/// default `"sans-serif"`, once per process, so plotters charts elsewhere (e.g.
/// learning curves) can use default fonts too. Called by the render functions.
pub fn ensure_fonts_registered() -> Result<(), RenderError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        [FONT_FAMILY, "sans-serif"].iter().all(|family| {
            plotters::style::register_font(family, FontStyle::Normal, DEJAVU_SANS_TTF).is_ok()
        })
    });
    if ok {
        Ok(())
    } else {
        Err(RenderError::Font {
            message: "the bundled TTF did not parse".into(),
        })
    }
}

/// Fails with [`RenderError::MissingDirectory`] unless `out`'s directory exists.
fn check_output_directory(out: &Path) -> Result<(), RenderError> {
    match out.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => {
            Err(RenderError::MissingDirectory {
                path: out.to_path_buf(),
                dir: dir.to_path_buf(),
            })
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_codes_are_unique_over_every_class() {
        let classes: Vec<Class> = Class::all().collect();
        let codes = short_codes(&classes);
        assert_eq!(codes.len(), classes.len());
        for (i, code) in codes.iter().enumerate() {
            assert!((1..=4).contains(&code.chars().count()), "{code:?}");
            assert!(!codes[..i].contains(code), "{code} given twice");
        }
        let code_of = |name| codes[classes.iter().position(|c| c.name() == name).unwrap()].clone();
        assert_eq!(code_of("CoffeeMachine"), "CM");
        assert_eq!(code_of("Mug"), "Mu");
    }

    #[test]
    fn clipping_keeps_the_part_of_a_polygon_inside_the_rectangle() {
        // A 10 x 10 square centred on the rectangle's corner keeps one quadrant.
        let square = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)];
        let clipped = clip_polygon_to_rect(&square, (0.0, 0.0), (100.0, 100.0));
        let area = shoelace_area(&clipped);
        assert!((area - 25.0).abs() < 1e-9, "{area}");
        // Entirely outside: nothing left; entirely inside: unchanged.
        assert!(clip_polygon_to_rect(&square, (20.0, 20.0), (30.0, 30.0)).is_empty());
        let inside = clip_polygon_to_rect(&square, (-10.0, -10.0), (10.0, 10.0));
        assert!((shoelace_area(&inside) - 100.0).abs() < 1e-9);
    }

    fn shoelace_area(polygon: &[(f64, f64)]) -> f64 {
        let n = polygon.len();
        (0..n)
            .map(|i| {
                let (a, b) = (polygon[i], polygon[(i + 1) % n]);
                a.0 * b.1 - b.0 * a.1
            })
            .sum::<f64>()
            .abs()
            / 2.0
    }

    #[test]
    fn headings_point_north_then_clockwise() {
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 1e-9 && (a.1 - b.1).abs() < 1e-9;
        assert!(close(heading_vector(0), (0.0, -1.0)), "north is up");
        assert!(close(heading_vector(2), (1.0, 0.0)), "east is right");
        assert!(close(heading_vector(4), (0.0, 1.0)), "south is down");
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!(close(heading_vector(7), (-h, -h)), "north-west");
    }

    #[test]
    fn text_masks_are_centred_on_their_anchor_line() {
        ensure_fonts_registered().unwrap();
        let mask = TextMask::new("Hx", 20.0).unwrap();
        // Coverage rows of the glyphs: their middle is near `middle_y`.
        let rows: Vec<usize> = (0..mask.height)
            .filter(|y| (0..mask.width).any(|x| mask.coverage[y * mask.width + x] > 0.5))
            .collect();
        let (top, bottom) = (rows[0] as f64, *rows.last().unwrap() as f64 + 1.0);
        let middle = (top + bottom) / 2.0;
        assert!(
            (middle - mask.middle_y).abs() < 3.0,
            "ink {top}..{bottom}, middle line {}",
            mask.middle_y
        );
        assert!(
            mask.advance > 15.0 && mask.advance < 40.0,
            "{}",
            mask.advance
        );
        let empty = TextMask::new("", 20.0).unwrap();
        assert_eq!(empty.advance, 0.0);
        assert!(empty.coverage.iter().all(|v| *v == 0.0));
    }
}
