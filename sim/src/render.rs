//! Top-down PNG pictures: a scene with its furniture, wall and small objects, an
//! agent pose with its field of view, a trajectory and the target's instances
//! ([`render_scene_png`]); and the knowledge graph as a circle layout
//! ([`render_graph_png`]).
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

/// The bundled DejaVu Sans (Bitstream Vera derived; see `sim/assets/LICENSE-DejaVu.txt`).
pub static DEJAVU_SANS_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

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

// ---------------------------------------------------------------------------
// Scene layout
// ---------------------------------------------------------------------------

type Canvas<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Space around the map and the legend.
const MAP_MARGIN_PX: u32 = 16;
/// Band above the map holding the title.
const TITLE_HEIGHT_PX: u32 = 40;
const TITLE_FONT_PX: f64 = 22.0;
/// Band left of and above the map holding the cell coordinates.
const AXIS_BAND_PX: u32 = 22;
const AXIS_FONT_PX: f64 = 12.0;
/// Left edge of the map.
const MAP_LEFT_PX: u32 = MAP_MARGIN_PX + AXIS_BAND_PX;
/// Top edge of the map.
const MAP_TOP_PX: u32 = TITLE_HEIGHT_PX + AXIS_BAND_PX;
/// Band below the map holding the scale bar and the grid note (two lines).
const SCALE_BAR_BAND_PX: u32 = 58;
/// Text beside the 1 m scale bar.
const SCALE_BAR_TEXT: &str = "1 m";
/// Line under the scale bar explaining the grid.
const GRID_NOTE: &str = "0.25 m cells, darker lines every 1 m; north is up";
/// Gap between the map and the legend.
const LEGEND_GAP_PX: u32 = 24;
const LEGEND_ROW_PX: u32 = 21;
/// Extra space above each legend section header.
const LEGEND_SECTION_GAP_PX: u32 = 8;
const LEGEND_FONT_PX: f64 = 15.0;
/// Width of the swatch column in the legend.
const LEGEND_SWATCH_PX: u32 = 26;
/// Cells per metre line of the grid: 1 m / 0.25 m.
const CELLS_PER_METRE: u32 = (1.0 / CELL_SIZE_M) as u32;

const BACKGROUND: RGBColor = RGBColor(255, 255, 255);
const OUTSIDE_COLOUR: RGBColor = RGBColor(62, 62, 66);
const FLOOR_COLOUR: RGBColor = RGBColor(244, 240, 230);
const TEXT_COLOUR: RGBColor = RGBColor(25, 25, 25);
const SECTION_TEXT_COLOUR: RGBColor = RGBColor(100, 100, 100);
const WALL_TEXT_COLOUR: RGBColor = RGBColor(235, 235, 235);
const TARGET_RING_COLOUR: RGBColor = RGBColor(220, 0, 40);
const AGENT_COLOUR: RGBColor = RGBColor(20, 20, 90);
const PATH_COLOUR: RGBAColor = RGBAColor(25, 85, 230, 0.85);
const PATH_START_COLOUR: RGBColor = RGBColor(20, 150, 40);
const PATH_END_COLOUR: RGBColor = RGBColor(10, 40, 130);
const FOV_FILL: RGBAColor = RGBAColor(255, 185, 0, 0.30);
const FOV_EDGE: RGBAColor = RGBAColor(205, 135, 0, 0.95);

/// Twenty colours chosen to be mutually distinct (Sasha Trubetskoy's list of
/// 20 simple distinct colours), assigned in legend order within each kind of
/// object so no two classes of one kind share a colour below 20 classes.
const PALETTE: [RGBColor; 20] = [
    RGBColor(230, 25, 75),
    RGBColor(60, 180, 75),
    RGBColor(255, 225, 25),
    RGBColor(67, 99, 216),
    RGBColor(245, 130, 49),
    RGBColor(145, 30, 180),
    RGBColor(66, 212, 244),
    RGBColor(240, 50, 230),
    RGBColor(191, 239, 69),
    RGBColor(250, 190, 212),
    RGBColor(70, 153, 144),
    RGBColor(220, 190, 255),
    RGBColor(154, 99, 36),
    RGBColor(255, 250, 200),
    RGBColor(128, 0, 0),
    RGBColor(170, 255, 195),
    RGBColor(128, 128, 0),
    RGBColor(255, 216, 177),
    RGBColor(0, 0, 117),
    RGBColor(169, 169, 169),
];

/// How an object is drawn: the three kinds of [`Placement`].
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum ObjectKind {
    Furniture,
    Wall,
    Small,
}

impl ObjectKind {
    fn of(placement: &Placement) -> ObjectKind {
        match placement {
            Placement::Furniture { .. } => ObjectKind::Furniture,
            Placement::Wall { .. } => ObjectKind::Wall,
            Placement::Surface { .. } => ObjectKind::Small,
        }
    }

    fn heading(self) -> &'static str {
        match self {
            ObjectKind::Furniture => "Furniture (cells)",
            ObjectKind::Wall => "On walls (bars)",
            ObjectKind::Small => "Small objects (dots)",
        }
    }
}

/// One legend row for a (kind, class) pair present in the scene.
struct LegendEntry {
    kind: ObjectKind,
    class: Class,
    colour: RGBColor,
    /// Short code (1-3 characters, unique in the picture) written on the map.
    code: String,
    instances: usize,
}

/// Legend rows explaining the overlays, present only when the overlay is drawn.
#[derive(Copy, Clone, Debug, PartialEq)]
enum Marker {
    Agent,
    FieldOfView { fov_deg: f32, range_m: f32 },
    PathStart,
    PathEnd { states: usize },
    Target { class: Class, instances: usize },
}

impl Marker {
    fn text(self) -> String {
        match self {
            Marker::Agent => "agent (points along heading)".into(),
            Marker::FieldOfView { fov_deg, range_m } => {
                format!("field of view {fov_deg:.0}\u{b0}, {range_m:.2} m")
            }
            Marker::PathStart => "path start".into(),
            Marker::PathEnd { states } => format!("path end ({states} states)"),
            Marker::Target {
                class,
                instances: 0,
            } => format!("target {class}: not in scene"),
            Marker::Target { class, instances } => format!("target {class} ({instances} ringed)"),
        }
    }
}

/// Every position and size of a scene picture, computed once before drawing.
struct SceneLayout {
    cell_px: u32,
    /// Top-left corner of the map in image pixels.
    map_origin: (i32, i32),
    /// Map size in pixels: `[width * cell_px, height * cell_px]`.
    map_size: (u32, u32),
    legend_origin: (i32, i32),
    image_size: (u32, u32),
    /// Sorted by kind, then class name.
    entries: Vec<LegendEntry>,
    markers: Vec<Marker>,
}

impl SceneLayout {
    fn new(picture: &ScenePicture) -> Result<SceneLayout, RenderError> {
        picture.validate()?;
        ensure_fonts_registered()?;
        let scene = picture.scene;
        let cell_px = picture.cell_px;
        let map_size = (scene.width as u32 * cell_px, scene.height as u32 * cell_px);

        // Legend entries: one per (kind, class), colours per kind in name order.
        let mut counted: Vec<(ObjectKind, Class, usize)> = Vec::new();
        for object in &scene.objects {
            let kind = ObjectKind::of(&object.placement);
            match counted
                .iter_mut()
                .find(|(k, c, _)| *k == kind && *c == object.class)
            {
                Some(entry) => entry.2 += 1,
                None => counted.push((kind, object.class, 1)),
            }
        }
        counted.sort_by(|a, b| (a.0, a.1.name()).cmp(&(b.0, b.1.name())));
        let mut classes: Vec<Class> = counted.iter().map(|e| e.1).collect();
        classes.sort_by_key(|c| c.name());
        classes.dedup();
        let codes = short_codes(&classes);
        let code_of = |class: Class| {
            classes
                .iter()
                .position(|c| *c == class)
                .map(|i| codes[i].clone())
                .unwrap_or_default()
        };
        let mut entries: Vec<LegendEntry> = Vec::with_capacity(counted.len());
        for (kind, class, instances) in counted {
            let index_in_kind = entries.iter().filter(|e| e.kind == kind).count();
            entries.push(LegendEntry {
                kind,
                class,
                colour: PALETTE[index_in_kind % PALETTE.len()],
                code: code_of(class),
                instances,
            });
        }

        let mut markers = Vec::new();
        if let Some(class) = picture.target {
            let instances = scene.objects.iter().filter(|o| o.class == class).count();
            markers.push(Marker::Target { class, instances });
        }
        if picture.agent.is_some() {
            markers.push(Marker::Agent);
            if let Some((fov_deg, range_m)) = picture.fov {
                markers.push(Marker::FieldOfView { fov_deg, range_m });
            }
        }
        if !picture.path.is_empty() {
            markers.push(Marker::PathStart);
            markers.push(Marker::PathEnd {
                states: picture.path.len(),
            });
        }

        // Legend size: the widest row decides the width.
        let mut text_width = 0u32;
        for entry in &entries {
            text_width = text_width.max(text_width_px(&legend_entry_text(entry), LEGEND_FONT_PX)?);
        }
        for marker in &markers {
            text_width = text_width.max(text_width_px(&marker.text(), LEGEND_FONT_PX)?);
        }
        let mut sections: Vec<ObjectKind> = entries.iter().map(|e| e.kind).collect();
        sections.dedup();
        let section_count = sections.len() as u32 + u32::from(!markers.is_empty());
        let row_count = entries.len() as u32 + markers.len() as u32 + section_count;
        let legend_width = LEGEND_SWATCH_PX + text_width + 8;
        let legend_height = row_count * LEGEND_ROW_PX + section_count * LEGEND_SECTION_GAP_PX;

        let title_width = text_width_px(&picture.title, TITLE_FONT_PX)?;
        // The map column is as wide as the map or the scale band's text, whichever is wider.
        let scale_width =
            (CELLS_PER_METRE * cell_px + 10 + text_width_px(SCALE_BAR_TEXT, LEGEND_FONT_PX)?)
                .max(text_width_px(GRID_NOTE, LEGEND_FONT_PX)?);
        // The grid is framed by one cell of wall on every side: generated scenes
        // have no `#` border, and wall objects on the grid's edge hang in the frame.
        let framed = (map_size.0 + 2 * cell_px, map_size.1 + 2 * cell_px);
        let map_column = framed.0.max(scale_width);
        let content_width = AXIS_BAND_PX + map_column + LEGEND_GAP_PX + legend_width;
        let width = 2 * MAP_MARGIN_PX + content_width.max(title_width);
        let height = MAP_TOP_PX
            + (framed.1 + SCALE_BAR_BAND_PX).max(legend_height.saturating_sub(AXIS_BAND_PX))
            + MAP_MARGIN_PX;
        if width > MAX_IMAGE_SIDE_PX || height > MAX_IMAGE_SIDE_PX {
            return Err(RenderError::BadPicture {
                reason: format!(
                    "the picture would be {width} x {height} px, over {MAX_IMAGE_SIDE_PX}; lower cell_px"
                ),
            });
        }
        Ok(SceneLayout {
            cell_px,
            map_origin: (
                (MAP_LEFT_PX + cell_px) as i32,
                (MAP_TOP_PX + cell_px) as i32,
            ),
            map_size,
            legend_origin: (
                (MAP_LEFT_PX + map_column + LEGEND_GAP_PX) as i32,
                TITLE_HEIGHT_PX as i32,
            ),
            image_size: (width, height),
            entries,
            markers,
        })
    }

    fn entry(&self, kind: ObjectKind, class: Class) -> Option<&LegendEntry> {
        self.entries
            .iter()
            .find(|e| e.kind == kind && e.class == class)
    }

    /// Top-left image pixel of `cell`.
    fn cell_corner(&self, cell: Cell) -> (i32, i32) {
        let c = self.cell_px as i32;
        (
            self.map_origin.0 + cell.x as i32 * c,
            self.map_origin.1 + cell.y as i32 * c,
        )
    }

    /// Centre of `cell` in image pixels (sub-pixel).
    fn cell_centre(&self, cell: Cell) -> (f64, f64) {
        let (x, y) = self.cell_corner(cell);
        let half = self.cell_px as f64 / 2.0;
        (x as f64 + half, y as f64 + half)
    }

    fn cell_f(&self) -> f64 {
        self.cell_px as f64
    }
}

fn legend_entry_text(entry: &LegendEntry) -> String {
    let mut text = format!("{}  {}", entry.code, entry.class.name());
    if entry.instances > 1 {
        text.push_str(&format!(" \u{d7}{}", entry.instances));
    }
    text
}

/// Short codes for `classes` (unique among them): the capitals of a multi-word
/// name (`CoffeeMachine` -> `CM`), else its first two letters (`Mug` -> `Mu`),
/// else the first letter with a later one, else the name's first three letters
/// with a number.
fn short_codes(classes: &[Class]) -> Vec<String> {
    let mut taken: Vec<String> = Vec::with_capacity(classes.len());
    for class in classes {
        let name = class.name();
        let chars: Vec<char> = name.chars().collect();
        let mut candidates: Vec<String> = Vec::new();
        let capitals: String = chars.iter().filter(|c| c.is_uppercase()).collect();
        if capitals.chars().count() >= 2 {
            candidates.push(capitals.chars().take(3).collect());
        }
        if chars.len() >= 2 {
            candidates.push(chars[..2].iter().collect());
        }
        for later in chars.iter().skip(2) {
            candidates.push(format!("{}{}", chars[0], later.to_ascii_lowercase()));
        }
        if chars.len() >= 3 {
            candidates.push(chars[..3].iter().collect());
        }
        let code = candidates
            .into_iter()
            .find(|c| !taken.contains(c))
            .unwrap_or_else(|| {
                let stem: String = chars.iter().take(2).collect();
                (1..)
                    .map(|n| format!("{stem}{n}"))
                    .find(|c| !taken.contains(c))
                    .unwrap_or_default()
            });
        taken.push(code);
    }
    taken
}

// ---------------------------------------------------------------------------
// Scene drawing
// ---------------------------------------------------------------------------

fn draw_scene(canvas: &Canvas, picture: &ScenePicture, layout: &SceneLayout) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    canvas.fill(&BACKGROUND).map_err(e)?;
    TextMask::new(&picture.title, TITLE_FONT_PX)?.draw(
        canvas,
        (MAP_MARGIN_PX as f64, TITLE_HEIGHT_PX as f64 / 2.0),
        (1.0, 0.0),
        Align::Start,
        TEXT_COLOUR,
    )?;
    draw_floor_and_grid(canvas, picture.scene, layout).map_err(e)?;
    draw_axis_labels(canvas, picture.scene, layout)?;
    let owner = furniture_owner_grid(picture.scene);
    draw_furniture(canvas, picture.scene, layout, &owner).map_err(e)?;
    if let (Some((cell, heading)), Some((fov_deg, range_m))) = (picture.agent, picture.fov) {
        draw_fov(canvas, layout, cell, heading, fov_deg, range_m).map_err(e)?;
    }
    draw_wall_objects(canvas, picture.scene, layout)?;
    draw_small_objects(canvas, picture.scene, layout)?;
    draw_furniture_labels(canvas, picture.scene, layout)?;
    if !picture.path.is_empty() {
        draw_path(canvas, layout, &picture.path).map_err(e)?;
    }
    if let Some(target) = picture.target {
        draw_target_rings(canvas, picture.scene, layout, &owner, target).map_err(e)?;
    }
    if let Some((cell, heading)) = picture.agent {
        draw_agent(canvas, layout, cell, heading).map_err(e)?;
    }
    draw_scale_bar(canvas, layout)?;
    draw_legend(canvas, layout, picture.fov)?;
    Ok(())
}

type DrawResult<'a> =
    Result<(), DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>>;

fn draw_floor_and_grid<'a>(
    canvas: &Canvas<'a>,
    scene: &Scene,
    layout: &SceneLayout,
) -> DrawResult<'a> {
    let c = layout.cell_px as i32;
    let (mx, my) = layout.map_origin;
    let (mw, mh) = (layout.map_size.0 as i32, layout.map_size.1 as i32);
    canvas.draw(&Rectangle::new(
        [(mx - c, my - c), (mx + mw + c, my + mh + c)],
        OUTSIDE_COLOUR.filled(),
    ))?;
    for y in 0..scene.height {
        for x in 0..scene.width {
            let cell = Cell::new(x, y);
            let (x0, y0) = layout.cell_corner(cell);
            let colour = if scene.is_inside(cell) {
                FLOOR_COLOUR
            } else {
                OUTSIDE_COLOUR
            };
            canvas.draw(&Rectangle::new(
                [(x0, y0), (x0 + c, y0 + c)],
                colour.filled(),
            ))?;
        }
    }
    // Cell lines every 0.25 m, stronger every metre (counted from the grid origin).
    for i in 0..=scene.width as u32 {
        let x = mx + i as i32 * c;
        let alpha = if i % CELLS_PER_METRE == 0 { 0.30 } else { 0.10 };
        canvas.draw(&PathElement::new(
            vec![(x, my), (x, my + mh)],
            RGBAColor(0, 0, 0, alpha),
        ))?;
    }
    for j in 0..=scene.height as u32 {
        let y = my + j as i32 * c;
        let alpha = if j % CELLS_PER_METRE == 0 { 0.30 } else { 0.10 };
        canvas.draw(&PathElement::new(
            vec![(mx, y), (mx + mw, y)],
            RGBAColor(0, 0, 0, alpha),
        ))?;
    }
    Ok(())
}

/// Cell indices along the top (x) and left (y) of the map, so positions can be
/// read off for scene files; every cell when they fit, else every 2nd or 4th.
fn draw_axis_labels(canvas: &Canvas, scene: &Scene, layout: &SceneLayout) -> Result<(), String> {
    let step = match layout.cell_px {
        24.. => 1,
        12.. => 2,
        _ => 4,
    };
    let c = layout.cell_f();
    let (mx, my) = (
        layout.map_origin.0 as f64 - c,
        layout.map_origin.1 as f64 - c,
    );
    let band = AXIS_BAND_PX as f64;
    for x in (0..scene.width).step_by(step) {
        let (cx, _) = layout.cell_centre(Cell::new(x, 0));
        TextMask::new(&x.to_string(), AXIS_FONT_PX)?.draw(
            canvas,
            (cx, my - band / 2.0),
            (1.0, 0.0),
            Align::Centre,
            SECTION_TEXT_COLOUR,
        )?;
    }
    for y in (0..scene.height).step_by(step) {
        let (_, cy) = layout.cell_centre(Cell::new(0, y));
        TextMask::new(&y.to_string(), AXIS_FONT_PX)?.draw(
            canvas,
            (mx - 4.0, cy),
            (1.0, 0.0),
            Align::End,
            SECTION_TEXT_COLOUR,
        )?;
    }
    Ok(())
}

/// `[height][width]` flattened: index of the furniture object on each cell.
fn furniture_owner_grid(scene: &Scene) -> Vec<Option<usize>> {
    let mut owner = vec![None; scene.width as usize * scene.height as usize];
    for (index, object) in scene.objects.iter().enumerate() {
        if let Placement::Furniture { cells } = &object.placement {
            for cell in cells {
                if cell.x < scene.width && cell.y < scene.height {
                    owner[cell.y as usize * scene.width as usize + cell.x as usize] = Some(index);
                }
            }
        }
    }
    owner
}

fn owner_at(scene: &Scene, owner: &[Option<usize>], x: i32, y: i32) -> Option<usize> {
    if x < 0 || y < 0 || x >= scene.width as i32 || y >= scene.height as i32 {
        return None;
    }
    owner[y as usize * scene.width as usize + x as usize]
}

fn darker(colour: RGBColor, factor: f64) -> RGBColor {
    let f = |v: u8| (v as f64 * factor).round() as u8;
    RGBColor(f(colour.0), f(colour.1), f(colour.2))
}

fn lighter(colour: RGBColor, towards_white: f64) -> RGBColor {
    let f = |v: u8| (v as f64 + (255.0 - v as f64) * towards_white).round() as u8;
    RGBColor(f(colour.0), f(colour.1), f(colour.2))
}

/// Black or white, whichever has the higher WCAG contrast ratio on `background`.
fn text_colour_on(background: RGBColor) -> RGBColor {
    // WCAG 2 relative luminance: linearise sRGB, then weight the channels.
    let linear = |v: u8| {
        let v = v as f64 / 255.0;
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    };
    let luminance = 0.2126 * linear(background.0)
        + 0.7152 * linear(background.1)
        + 0.0722 * linear(background.2);
    let contrast_with_black = (luminance + 0.05) / 0.05;
    let contrast_with_white = 1.05 / (luminance + 0.05);
    if contrast_with_black >= contrast_with_white {
        TEXT_COLOUR
    } else {
        RGBColor(250, 250, 250)
    }
}

/// Furniture fill: the class colour softened so dots and text on it stay readable.
fn furniture_fill(entry_colour: RGBColor) -> RGBColor {
    lighter(entry_colour, 0.35)
}

fn draw_furniture<'a>(
    canvas: &Canvas<'a>,
    scene: &Scene,
    layout: &SceneLayout,
    owner: &[Option<usize>],
) -> DrawResult<'a> {
    let c = layout.cell_px as i32;
    for (index, object) in scene.objects.iter().enumerate() {
        let Placement::Furniture { cells } = &object.placement else {
            continue;
        };
        let Some(entry) = layout.entry(ObjectKind::Furniture, object.class) else {
            continue;
        };
        let fill = furniture_fill(entry.colour);
        let edge = darker(entry.colour, 0.55);
        for cell in cells
            .iter()
            .filter(|c| c.x < scene.width && c.y < scene.height)
        {
            let (x0, y0) = layout.cell_corner(*cell);
            canvas.draw(&Rectangle::new([(x0, y0), (x0 + c, y0 + c)], fill.filled()))?;
        }
        // Outline the piece: every cell face whose neighbour is not the same piece.
        for cell in cells
            .iter()
            .filter(|c| c.x < scene.width && c.y < scene.height)
        {
            let (x0, y0) = layout.cell_corner(*cell);
            for side in Side::ALL {
                let (dx, dy) = side.delta();
                if owner_at(scene, owner, cell.x as i32 + dx, cell.y as i32 + dy) == Some(index) {
                    continue;
                }
                let (a, b) = face_segment(x0, y0, c, side, 1);
                canvas.draw(&PathElement::new(vec![a, b], edge.stroke_width(2)))?;
            }
        }
    }
    Ok(())
}

/// Endpoints of the `side` face of the cell with corner `(x0, y0)` and size `c`,
/// pulled `inset` pixels inside the cell.
fn face_segment(x0: i32, y0: i32, c: i32, side: Side, inset: i32) -> ((i32, i32), (i32, i32)) {
    let (x1, y1) = (x0 + c - inset, y0 + c - inset);
    let (x0, y0) = (x0 + inset, y0 + inset);
    match side {
        Side::North => ((x0, y0), (x1, y0)),
        Side::South => ((x0, y1), (x1, y1)),
        Side::West => ((x0, y0), (x0, y1)),
        Side::East => ((x1, y0), (x1, y1)),
    }
}

/// Screen direction of a heading (0 = north = up, clockwise): `(sin t, -cos t)`.
fn heading_vector(heading: u8) -> (f64, f64) {
    let theta = (heading as f64 * 45.0).to_radians();
    (theta.sin(), -theta.cos())
}

fn draw_fov<'a>(
    canvas: &Canvas<'a>,
    layout: &SceneLayout,
    cell: Cell,
    heading: u8,
    fov_deg: f32,
    range_m: f32,
) -> DrawResult<'a> {
    let (cx, cy) = layout.cell_centre(cell);
    let radius = range_m as f64 / CELL_SIZE_M as f64 * layout.cell_f();
    let centre_angle = heading as f64 * 45.0;
    let half = fov_deg as f64 / 2.0;
    const ARC_STEPS: usize = 48;
    let mut wedge: Vec<(f64, f64)> = Vec::with_capacity(ARC_STEPS + 2);
    if fov_deg < 360.0 {
        wedge.push((cx, cy));
    }
    for step in 0..=ARC_STEPS {
        let angle =
            (centre_angle - half + fov_deg as f64 * step as f64 / ARC_STEPS as f64).to_radians();
        wedge.push((cx + radius * angle.sin(), cy - radius * angle.cos()));
    }
    let (mx, my) = layout.map_origin;
    let clipped = clip_polygon_to_rect(
        &wedge,
        (mx as f64, my as f64),
        (
            (mx + layout.map_size.0 as i32) as f64,
            (my + layout.map_size.1 as i32) as f64,
        ),
    );
    if clipped.len() < 3 {
        return Ok(());
    }
    let points: Vec<(i32, i32)> = clipped
        .iter()
        .map(|&(x, y)| (x.round() as i32, y.round() as i32))
        .collect();
    canvas.draw(&Polygon::new(points.clone(), FOV_FILL))?;
    let mut outline = points;
    outline.push(outline[0]);
    canvas.draw(&PathElement::new(outline, FOV_EDGE.stroke_width(2)))
}

/// Sutherland-Hodgman clipping of a polygon to the rectangle `[min, max]`.
fn clip_polygon_to_rect(
    polygon: &[(f64, f64)],
    min: (f64, f64),
    max: (f64, f64),
) -> Vec<(f64, f64)> {
    // Each edge: (is the point inside?, intersection of segment a-b with the edge).
    type Inside = fn((f64, f64), (f64, f64), (f64, f64)) -> bool;
    let edges: [(Inside, usize, bool); 4] = [
        (|p, lo, _| p.0 >= lo.0, 0, false),
        (|p, _, hi| p.0 <= hi.0, 0, true),
        (|p, lo, _| p.1 >= lo.1, 1, false),
        (|p, _, hi| p.1 <= hi.1, 1, true),
    ];
    let mut current: Vec<(f64, f64)> = polygon.to_vec();
    for (inside, axis, use_max) in edges {
        if current.is_empty() {
            break;
        }
        let bound = match (axis, use_max) {
            (0, false) => min.0,
            (0, true) => max.0,
            (_, false) => min.1,
            (_, true) => max.1,
        };
        let cross = |a: (f64, f64), b: (f64, f64)| {
            let (a_axis, b_axis) = if axis == 0 { (a.0, b.0) } else { (a.1, b.1) };
            let t = (bound - a_axis) / (b_axis - a_axis);
            (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
        };
        let mut next = Vec::with_capacity(current.len() + 4);
        for i in 0..current.len() {
            let a = current[i];
            let b = current[(i + 1) % current.len()];
            let (a_in, b_in) = (inside(a, min, max), inside(b, min, max));
            if a_in {
                next.push(a);
            }
            if a_in != b_in {
                next.push(cross(a, b));
            }
        }
        current = next;
    }
    current
}

/// Thickness of a wall object's bar: a quarter cell, at least 3 px.
fn wall_bar_thickness(cell_px: u32) -> i32 {
    (cell_px as i32 / 4).max(3)
}

/// Corners of a wall object's bar: it lies on the outside (wall) side of the face.
fn wall_bar_rect(layout: &SceneLayout, cell: Cell, side: Side) -> ((i32, i32), (i32, i32)) {
    let c = layout.cell_px as i32;
    let t = wall_bar_thickness(layout.cell_px);
    let inset = (c / 10).max(1);
    let (x0, y0) = layout.cell_corner(cell);
    match side {
        Side::North => ((x0 + inset, y0 - t), (x0 + c - inset, y0)),
        Side::South => ((x0 + inset, y0 + c), (x0 + c - inset, y0 + c + t)),
        Side::West => ((x0 - t, y0 + inset), (x0, y0 + c - inset)),
        Side::East => ((x0 + c, y0 + inset), (x0 + c + t, y0 + c - inset)),
    }
}

/// Font size for codes written on the map.
fn map_code_font_px(cell_px: u32) -> f64 {
    (cell_px as f64 * 0.36).clamp(7.0, 20.0)
}

/// Codes and labels on the map only make sense when a cell can hold two letters.
fn map_labels_fit(cell_px: u32) -> bool {
    cell_px >= 20
}

fn draw_wall_objects(canvas: &Canvas, scene: &Scene, layout: &SceneLayout) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    let c = layout.cell_f();
    let t = wall_bar_thickness(layout.cell_px) as f64;
    for object in &scene.objects {
        let Placement::Wall { cell, side } = object.placement else {
            continue;
        };
        if cell.x >= scene.width || cell.y >= scene.height {
            continue;
        }
        let Some(entry) = layout.entry(ObjectKind::Wall, object.class) else {
            continue;
        };
        let (a, b) = wall_bar_rect(layout, cell, side);
        canvas
            .draw(&Rectangle::new([a, b], entry.colour.filled()))
            .map_err(e)?;
        canvas
            .draw(&Rectangle::new([a, b], RGBColor(0, 0, 0).stroke_width(1)))
            .map_err(e)?;
        // The code goes in the wall cell across the face, beyond the bar.
        let (dx, dy) = side.delta();
        let across = cell.offset(dx, dy, scene.width, scene.height);
        if map_labels_fit(layout.cell_px) && across.is_none_or(|a| !scene.is_inside(a)) {
            let (cx, cy) = layout.cell_centre(cell);
            let distance = c / 2.0 + t + (c - t) / 2.0;
            TextMask::new(&entry.code, map_code_font_px(layout.cell_px))?.draw(
                canvas,
                (cx + dx as f64 * distance, cy + dy as f64 * distance),
                (1.0, 0.0),
                Align::Centre,
                WALL_TEXT_COLOUR,
            )?;
        }
    }
    Ok(())
}

fn small_object_radius(cell_px: u32) -> i32 {
    ((cell_px as f64 * 0.32).round() as i32).max(2)
}

fn draw_small_objects(canvas: &Canvas, scene: &Scene, layout: &SceneLayout) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    let radius = small_object_radius(layout.cell_px);
    for object in &scene.objects {
        let Placement::Surface { cell } = object.placement else {
            continue;
        };
        if cell.x >= scene.width || cell.y >= scene.height {
            continue;
        }
        let Some(entry) = layout.entry(ObjectKind::Small, object.class) else {
            continue;
        };
        let (cx, cy) = layout.cell_centre(cell);
        let centre = (cx.round() as i32, cy.round() as i32);
        canvas
            .draw(&Circle::new(centre, radius, entry.colour.filled()))
            .map_err(e)?;
        canvas
            .draw(&Circle::new(
                centre,
                radius,
                RGBColor(0, 0, 0).stroke_width(1),
            ))
            .map_err(e)?;
        if map_labels_fit(layout.cell_px) {
            let mask = TextMask::new(&entry.code, map_code_font_px(layout.cell_px) * 0.92)?;
            if mask.advance <= 2.0 * radius as f64 - 2.0 {
                mask.draw(
                    canvas,
                    (cx, cy),
                    (1.0, 0.0),
                    Align::Centre,
                    text_colour_on(entry.colour),
                )?;
            }
        }
    }
    Ok(())
}

/// Writes each piece's name (or code, when the name is too long) in its longest
/// horizontal run of cells that carry no small object.
fn draw_furniture_labels(
    canvas: &Canvas,
    scene: &Scene,
    layout: &SceneLayout,
) -> Result<(), String> {
    if !map_labels_fit(layout.cell_px) {
        return Ok(());
    }
    let c = layout.cell_f();
    let font_px = map_code_font_px(layout.cell_px);
    let occupied: Vec<Cell> = scene
        .objects
        .iter()
        .filter_map(|o| match o.placement {
            Placement::Surface { cell } => Some(cell),
            _ => None,
        })
        .collect();
    for object in &scene.objects {
        let Placement::Furniture { cells } = &object.placement else {
            continue;
        };
        let Some(entry) = layout.entry(ObjectKind::Furniture, object.class) else {
            continue;
        };
        let mut free: Vec<Cell> = cells
            .iter()
            .copied()
            .filter(|cell| {
                cell.x < scene.width && cell.y < scene.height && !occupied.contains(cell)
            })
            .collect();
        if free.is_empty() {
            continue;
        }
        free.sort_by_key(|cell| (cell.y, cell.x));
        let n = cells.len() as f64;
        let centroid = cells.iter().fold((0.0, 0.0), |acc, cell| {
            (acc.0 + cell.x as f64 / n, acc.1 + cell.y as f64 / n)
        });
        // Horizontal runs of free cells: (first cell, length).
        let mut runs: Vec<(Cell, u16)> = Vec::new();
        for cell in &free {
            match runs.last_mut() {
                Some((first, len)) if first.y == cell.y && first.x + *len == cell.x => *len += 1,
                _ => runs.push((*cell, 1)),
            }
        }
        let score = |&(first, len): &(Cell, u16)| {
            let mid_x = first.x as f64 + (len as f64 - 1.0) / 2.0;
            let distance = (mid_x - centroid.0).hypot(first.y as f64 - centroid.1);
            (std::cmp::Reverse(len), (distance * 1000.0) as i64)
        };
        let Some(&(first, len)) = runs.iter().min_by_key(|run| score(run)) else {
            continue;
        };
        let room = len as f64 * c - 4.0;
        let name = TextMask::new(object.class.name(), font_px)?;
        let mask = if name.advance <= room {
            name
        } else {
            let code = TextMask::new(&entry.code, font_px)?;
            if code.advance > room {
                continue;
            }
            code
        };
        let (x0, y0) = layout.cell_corner(first);
        let centre = (x0 as f64 + len as f64 * c / 2.0, y0 as f64 + c / 2.0);
        mask.draw(
            canvas,
            centre,
            (1.0, 0.0),
            Align::Centre,
            text_colour_on(furniture_fill(entry.colour)),
        )?;
    }
    Ok(())
}

fn draw_path<'a>(canvas: &Canvas<'a>, layout: &SceneLayout, path: &[(Cell, u8)]) -> DrawResult<'a> {
    let c = layout.cell_f();
    let round = |(x, y): (f64, f64)| (x.round() as i32, y.round() as i32);
    let mut line: Vec<(i32, i32)> = Vec::with_capacity(path.len());
    for &(cell, _) in path {
        let point = round(layout.cell_centre(cell));
        if line.last() != Some(&point) {
            line.push(point);
        }
    }
    let stroke = ((c / 10.0).round() as u32).max(2);
    // Each distinct segment on its own, joints rounded with a dot: plotters' wide
    // polyline mitres a doubling-back joint (MoveAhead then MoveBack) into a long
    // spike that looks like a step to a cell the agent never visited.
    let mut segments: Vec<((i32, i32), (i32, i32))> = Vec::with_capacity(line.len());
    for pair in line.windows(2) {
        let (a, b) = (pair[0].min(pair[1]), pair[0].max(pair[1]));
        if !segments.contains(&(a, b)) {
            segments.push((a, b));
        }
    }
    for &(a, b) in &segments {
        canvas.draw(&PathElement::new(
            vec![a, b],
            PATH_COLOUR.stroke_width(stroke),
        ))?;
    }
    let mut joints = line.clone();
    joints.sort_unstable();
    joints.dedup();
    for joint in joints {
        canvas.draw(&Circle::new(
            joint,
            stroke.div_ceil(2),
            PATH_COLOUR.filled(),
        ))?;
    }
    // A tick per state shows the heading (rotations in place fan out).
    for &(cell, heading) in path {
        let (cx, cy) = layout.cell_centre(cell);
        let (dx, dy) = heading_vector(heading);
        let tip = (cx + dx * 0.33 * c, cy + dy * 0.33 * c);
        canvas.draw(&PathElement::new(
            vec![round((cx, cy)), round(tip)],
            PATH_COLOUR.stroke_width((stroke / 2).max(1)),
        ))?;
    }
    if let (Some(&(start, _)), Some(&(end, _))) = (path.first(), path.last()) {
        let (sx, sy) = round(layout.cell_centre(start));
        let start_radius = ((0.2 * c).round() as i32).max(3);
        canvas.draw(&Circle::new((sx, sy), start_radius, WHITE.filled()))?;
        canvas.draw(&Circle::new(
            (sx, sy),
            start_radius,
            PATH_START_COLOUR.stroke_width(stroke),
        ))?;
        let (ex, ey) = round(layout.cell_centre(end));
        let half = ((0.14 * c).round() as i32).max(2);
        canvas.draw(&Rectangle::new(
            [(ex - half, ey - half), (ex + half, ey + half)],
            PATH_END_COLOUR.filled(),
        ))?;
    }
    Ok(())
}

fn draw_ring<'a>(
    canvas: &Canvas<'a>,
    centre: (f64, f64),
    radius: f64,
    width: u32,
) -> DrawResult<'a> {
    let centre = (centre.0.round() as i32, centre.1.round() as i32);
    let r = radius.round() as i32;
    canvas.draw(&Circle::new(centre, r + 1, WHITE.stroke_width(width + 2)))?;
    canvas.draw(&Circle::new(
        centre,
        r,
        TARGET_RING_COLOUR.stroke_width(width),
    ))
}

fn draw_target_rings<'a>(
    canvas: &Canvas<'a>,
    scene: &Scene,
    layout: &SceneLayout,
    owner: &[Option<usize>],
    target: Class,
) -> DrawResult<'a> {
    let c = layout.cell_f();
    let width = ((c / 10.0).round() as u32).max(2);
    for (index, object) in scene.objects.iter().enumerate() {
        if object.class != target {
            continue;
        }
        match &object.placement {
            Placement::Surface { cell } => {
                draw_ring(canvas, layout.cell_centre(*cell), 0.47 * c, width)?;
            }
            Placement::Wall { cell, side } => {
                let ((x0, y0), (x1, y1)) = wall_bar_rect(layout, *cell, *side);
                let centre = ((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0);
                draw_ring(canvas, centre, 0.5 * c, width)?;
            }
            Placement::Furniture { cells } => {
                // A thick outline just outside the piece's boundary.
                let ci = layout.cell_px as i32;
                let w = width as i32;
                for cell in cells
                    .iter()
                    .filter(|c| c.x < scene.width && c.y < scene.height)
                {
                    let (x0, y0) = layout.cell_corner(*cell);
                    for side in Side::ALL {
                        let (dx, dy) = side.delta();
                        if owner_at(scene, owner, cell.x as i32 + dx, cell.y as i32 + dy)
                            == Some(index)
                        {
                            continue;
                        }
                        let (a, b) = face_segment(x0 - w, y0 - w, ci + 2 * w, side, w / 2);
                        canvas.draw(&PathElement::new(
                            vec![a, b],
                            TARGET_RING_COLOUR.stroke_width(width),
                        ))?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// The agent marker: a disc on the cell centre with a pointed nose along the
/// heading, `c` pixels per cell. Reads unambiguously even at small cell sizes.
fn draw_agent_marker<'a>(
    canvas: &Canvas<'a>,
    centre: (f64, f64),
    heading: u8,
    c: f64,
) -> DrawResult<'a> {
    let (dx, dy) = heading_vector(heading);
    let (nx, ny) = (-dy, dx);
    let (cx, cy) = centre;
    let point = |along: f64, across: f64| {
        (
            (cx + dx * along * c + nx * across * c).round() as i32,
            (cy + dy * along * c + ny * across * c).round() as i32,
        )
    };
    let body = (cx.round() as i32, cy.round() as i32);
    let radius = ((0.25 * c).round() as i32).max(2);
    let nose = vec![point(0.62, 0.0), point(0.0, 0.25), point(0.0, -0.25)];
    let mut nose_outline = nose.clone();
    nose_outline.push(nose[0]);
    canvas.draw(&Circle::new(body, radius + 1, WHITE.filled()))?;
    canvas.draw(&PathElement::new(nose_outline, WHITE.stroke_width(3)))?;
    canvas.draw(&Polygon::new(nose, AGENT_COLOUR.filled()))?;
    canvas.draw(&Circle::new(body, radius, AGENT_COLOUR.filled()))
}

fn draw_agent<'a>(
    canvas: &Canvas<'a>,
    layout: &SceneLayout,
    cell: Cell,
    heading: u8,
) -> DrawResult<'a> {
    draw_agent_marker(canvas, layout.cell_centre(cell), heading, layout.cell_f())
}

fn draw_scale_bar(canvas: &Canvas, layout: &SceneLayout) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    let c = layout.cell_px as i32;
    let x0 = layout.map_origin.0 - c;
    let y0 = layout.map_origin.1 + layout.map_size.1 as i32 + c + 12;
    let bar_height = 8;
    for i in 0..CELLS_PER_METRE as i32 {
        let colour = if i % 2 == 0 { RGBColor(0, 0, 0) } else { WHITE };
        canvas
            .draw(&Rectangle::new(
                [(x0 + i * c, y0), (x0 + (i + 1) * c, y0 + bar_height)],
                colour.filled(),
            ))
            .map_err(e)?;
    }
    let metre = CELLS_PER_METRE as i32 * c;
    canvas
        .draw(&Rectangle::new(
            [(x0, y0), (x0 + metre, y0 + bar_height)],
            RGBColor(0, 0, 0).stroke_width(1),
        ))
        .map_err(e)?;
    TextMask::new(SCALE_BAR_TEXT, LEGEND_FONT_PX)?.draw(
        canvas,
        ((x0 + metre + 10) as f64, (y0 + bar_height / 2) as f64),
        (1.0, 0.0),
        Align::Start,
        TEXT_COLOUR,
    )?;
    TextMask::new(GRID_NOTE, LEGEND_FONT_PX)?.draw(
        canvas,
        (x0 as f64, (y0 + bar_height + 16) as f64),
        (1.0, 0.0),
        Align::Start,
        SECTION_TEXT_COLOUR,
    )
}

fn draw_legend(
    canvas: &Canvas,
    layout: &SceneLayout,
    fov: Option<(f32, f32)>,
) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    let (x0, mut y) = layout.legend_origin;
    let row = LEGEND_ROW_PX as i32;
    let text_x = (x0 + LEGEND_SWATCH_PX as i32) as f64;
    let swatch_centre = (x0 + LEGEND_SWATCH_PX as i32 / 2 - 3, 0);
    let heading = |text: &str, y: &mut i32| -> Result<(), String> {
        *y += LEGEND_SECTION_GAP_PX as i32;
        TextMask::new(text, LEGEND_FONT_PX)?.draw(
            canvas,
            (x0 as f64, (*y + row / 2) as f64),
            (1.0, 0.0),
            Align::Start,
            SECTION_TEXT_COLOUR,
        )?;
        *y += row;
        Ok(())
    };
    let mut current: Option<ObjectKind> = None;
    for entry in &layout.entries {
        if current != Some(entry.kind) {
            heading(entry.kind.heading(), &mut y)?;
            current = Some(entry.kind);
        }
        let (sx, sy) = (swatch_centre.0, y + row / 2);
        match entry.kind {
            ObjectKind::Furniture => {
                let fill = furniture_fill(entry.colour);
                canvas
                    .draw(&Rectangle::new(
                        [(sx - 7, sy - 7), (sx + 7, sy + 7)],
                        fill.filled(),
                    ))
                    .map_err(e)?;
                canvas
                    .draw(&Rectangle::new(
                        [(sx - 7, sy - 7), (sx + 7, sy + 7)],
                        darker(entry.colour, 0.55).stroke_width(1),
                    ))
                    .map_err(e)?;
            }
            ObjectKind::Wall => {
                canvas
                    .draw(&Rectangle::new(
                        [(sx - 9, sy - 3), (sx + 9, sy + 3)],
                        entry.colour.filled(),
                    ))
                    .map_err(e)?;
                canvas
                    .draw(&Rectangle::new(
                        [(sx - 9, sy - 3), (sx + 9, sy + 3)],
                        RGBColor(0, 0, 0).stroke_width(1),
                    ))
                    .map_err(e)?;
            }
            ObjectKind::Small => {
                canvas
                    .draw(&Circle::new((sx, sy), 7, entry.colour.filled()))
                    .map_err(e)?;
                canvas
                    .draw(&Circle::new((sx, sy), 7, RGBColor(0, 0, 0).stroke_width(1)))
                    .map_err(e)?;
            }
        }
        TextMask::new(&legend_entry_text(entry), LEGEND_FONT_PX)?.draw(
            canvas,
            (text_x, sy as f64),
            (1.0, 0.0),
            Align::Start,
            TEXT_COLOUR,
        )?;
        y += row;
    }
    if !layout.markers.is_empty() {
        heading("Overlays", &mut y)?;
    }
    for &marker in &layout.markers {
        let (sx, sy) = (swatch_centre.0, y + row / 2);
        let centre = (sx as f64, sy as f64);
        match marker {
            Marker::Agent => draw_agent_swatch(canvas, centre).map_err(e)?,
            Marker::FieldOfView { .. } => {
                let (fov_deg, _) = fov.unwrap_or((PAPER_FOV_DEG, PAPER_VISIBILITY_RANGE_M));
                let half = (fov_deg as f64 / 2.0).min(80.0);
                let mut wedge = vec![(sx, sy + 7)];
                for step in 0..=8 {
                    let a = (-half + 2.0 * half * step as f64 / 8.0).to_radians();
                    wedge.push((
                        (sx as f64 + 15.0 * a.sin()).round() as i32,
                        (sy as f64 + 7.0 - 15.0 * a.cos()).round() as i32,
                    ));
                }
                canvas
                    .draw(&Polygon::new(wedge.clone(), FOV_FILL))
                    .map_err(e)?;
                wedge.push(wedge[0]);
                canvas
                    .draw(&PathElement::new(wedge, FOV_EDGE.stroke_width(1)))
                    .map_err(e)?;
            }
            Marker::PathStart => {
                canvas
                    .draw(&Circle::new((sx, sy), 6, WHITE.filled()))
                    .map_err(e)?;
                canvas
                    .draw(&Circle::new((sx, sy), 6, PATH_START_COLOUR.stroke_width(3)))
                    .map_err(e)?;
            }
            Marker::PathEnd { .. } => {
                canvas
                    .draw(&PathElement::new(
                        vec![(sx - 11, sy), (sx + 11, sy)],
                        PATH_COLOUR.stroke_width(3),
                    ))
                    .map_err(e)?;
                canvas
                    .draw(&Rectangle::new(
                        [(sx - 4, sy - 4), (sx + 4, sy + 4)],
                        PATH_END_COLOUR.filled(),
                    ))
                    .map_err(e)?;
            }
            Marker::Target { .. } => draw_ring(canvas, centre, 8.0, 2).map_err(e)?,
        }
        TextMask::new(&marker.text(), LEGEND_FONT_PX)?.draw(
            canvas,
            (text_x, sy as f64),
            (1.0, 0.0),
            Align::Start,
            TEXT_COLOUR,
        )?;
        y += row;
    }
    Ok(())
}

fn draw_agent_swatch<'a>(canvas: &Canvas<'a>, centre: (f64, f64)) -> DrawResult<'a> {
    draw_agent_marker(canvas, (centre.0 - 4.0, centre.1), 2, 20.0)
}

// ---------------------------------------------------------------------------
// Graph drawing
// ---------------------------------------------------------------------------

/// Centre of the node circle in the graph picture (a little below the image
/// centre, leaving the top band for the title).
const GRAPH_CENTRE: (f64, f64) = (700.0, 735.0);
/// Radius of the node circle: leaves ~170 px outside it for the longest labels.
const GRAPH_RADIUS: f64 = 455.0;
const GRAPH_NODE_RADIUS: i32 = 9;
const GRAPH_LABEL_FONT_PX: f64 = 17.0;
/// How far an edge's midpoint is pulled towards the circle's centre (0 = straight
/// chords): bundles long edges through the middle and keeps short ones visible.
const GRAPH_EDGE_BEND: f64 = 0.35;
const KNOWN_EDGE_COLOUR: RGBAColor = RGBAColor(52, 101, 164, 0.30);
const NOVEL_EDGE_COLOUR: RGBAColor = RGBAColor(232, 113, 10, 0.65);
const KNOWN_LABEL_COLOUR: RGBColor = RGBColor(30, 45, 70);
const NOVEL_LABEL_COLOUR: RGBColor = RGBColor(180, 80, 0);

/// Position of node `i` of `n`, clockwise from the top.
fn graph_node_position(i: usize, n: usize) -> (f64, f64) {
    let angle = std::f64::consts::TAU * i as f64 / n as f64 - std::f64::consts::FRAC_PI_2;
    (
        GRAPH_CENTRE.0 + GRAPH_RADIUS * angle.cos(),
        GRAPH_CENTRE.1 + GRAPH_RADIUS * angle.sin(),
    )
}

fn draw_graph(
    canvas: &Canvas,
    node_names: &[&str],
    edges: &[(usize, usize)],
    highlighted: &[bool],
    title: &str,
) -> Result<(), String> {
    let e = |err: DrawingAreaErrorKind<_>| err.to_string();
    let n = node_names.len();
    canvas.fill(&BACKGROUND).map_err(e)?;
    TextMask::new(title, 26.0)?.draw(
        canvas,
        (700.0, 32.0),
        (1.0, 0.0),
        Align::Centre,
        TEXT_COLOUR,
    )?;
    let mut drawn_edges: Vec<(usize, usize)> = edges
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .filter(|(a, b)| a != b)
        .collect();
    drawn_edges.sort_unstable();
    drawn_edges.dedup();
    let pairs = n * (n.saturating_sub(1)) / 2;
    let density = if pairs == 0 {
        0.0
    } else {
        100.0 * drawn_edges.len() as f64 / pairs as f64
    };
    let novel = highlighted.iter().filter(|h| **h).count();
    let subtitle = format!(
        "{n} nodes ({novel} novel), {} edges, density {density:.1}% of pairs",
        drawn_edges.len()
    );
    TextMask::new(&subtitle, 18.0)?.draw(
        canvas,
        (700.0, 64.0),
        (1.0, 0.0),
        Align::Centre,
        SECTION_TEXT_COLOUR,
    )?;

    // Legend, top left.
    for (row, (colour, text)) in [
        (KNOWN_NODE_COLOUR, "known (training) category"),
        (NOVEL_NODE_COLOUR, "novel (test-only) category"),
    ]
    .into_iter()
    .enumerate()
    {
        let y = 110 + row as i32 * 28;
        canvas
            .draw(&Circle::new((36, y), GRAPH_NODE_RADIUS, colour.filled()))
            .map_err(e)?;
        TextMask::new(text, 17.0)?.draw(
            canvas,
            (54.0, y as f64),
            (1.0, 0.0),
            Align::Start,
            TEXT_COLOUR,
        )?;
    }

    // Edges: known-known first, those touching a novel node on top.
    let touches_novel = |&(a, b): &(usize, usize)| highlighted[a] || highlighted[b];
    for novel_pass in [false, true] {
        for edge in drawn_edges
            .iter()
            .filter(|edge| touches_novel(edge) == novel_pass)
        {
            let (p, q) = (
                graph_node_position(edge.0, n),
                graph_node_position(edge.1, n),
            );
            let style = if novel_pass {
                NOVEL_EDGE_COLOUR.stroke_width(2)
            } else {
                KNOWN_EDGE_COLOUR.stroke_width(2)
            };
            canvas
                .draw(&PathElement::new(bent_edge(p, q), style))
                .map_err(e)?;
        }
    }

    // Nodes and radial labels.
    for (i, name) in node_names.iter().enumerate() {
        let (x, y) = graph_node_position(i, n);
        let centre = (x.round() as i32, y.round() as i32);
        let (fill, label_colour) = if highlighted[i] {
            (NOVEL_NODE_COLOUR, NOVEL_LABEL_COLOUR)
        } else {
            (KNOWN_NODE_COLOUR, KNOWN_LABEL_COLOUR)
        };
        canvas
            .draw(&Circle::new(centre, GRAPH_NODE_RADIUS, fill.filled()))
            .map_err(e)?;
        canvas
            .draw(&Circle::new(
                centre,
                GRAPH_NODE_RADIUS,
                WHITE.stroke_width(2),
            ))
            .map_err(e)?;
        let outward = (
            (x - GRAPH_CENTRE.0) / GRAPH_RADIUS,
            (y - GRAPH_CENTRE.1) / GRAPH_RADIUS,
        );
        let gap = GRAPH_NODE_RADIUS as f64 + 8.0;
        let anchor = (x + outward.0 * gap, y + outward.1 * gap);
        let mask = TextMask::new(name, GRAPH_LABEL_FONT_PX)?;
        // Right half reads outwards from the node; left half is turned round so
        // it reads left to right and ends at the node.
        if outward.0 >= -1e-9 {
            mask.draw(canvas, anchor, outward, Align::Start, label_colour)?;
        } else {
            mask.draw(
                canvas,
                anchor,
                (-outward.0, -outward.1),
                Align::End,
                label_colour,
            )?;
        }
    }
    Ok(())
}

/// Points of a quadratic Bezier from `p` to `q` bent towards the circle centre.
fn bent_edge(p: (f64, f64), q: (f64, f64)) -> Vec<(i32, i32)> {
    const SEGMENTS: usize = 24;
    let mid = ((p.0 + q.0) / 2.0, (p.1 + q.1) / 2.0);
    let control = (
        mid.0 + (GRAPH_CENTRE.0 - mid.0) * GRAPH_EDGE_BEND,
        mid.1 + (GRAPH_CENTRE.1 - mid.1) * GRAPH_EDGE_BEND,
    );
    (0..=SEGMENTS)
        .map(|s| {
            let t = s as f64 / SEGMENTS as f64;
            let u = 1.0 - t;
            let x = u * u * p.0 + 2.0 * u * t * control.0 + t * t * q.0;
            let y = u * u * p.1 + 2.0 * u * t * control.1 + t * t * q.1;
            (x.round() as i32, y.round() as i32)
        })
        .collect()
}

// ---------------------------------------------------------------------------
// Text
// ---------------------------------------------------------------------------

/// Where a line of text sits relative to its anchor, along its reading direction.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
enum Align {
    Start,
    Centre,
    End,
}

/// A line of text rasterised once into a coverage mask (`[height][width]`,
/// 0..1), drawn anywhere at any angle by sampling the mask, so labels can be
/// centred exactly and the graph's labels can point away from the circle.
struct TextMask {
    width: usize,
    height: usize,
    /// `[height * width]` glyph coverage.
    coverage: Vec<f32>,
    /// Mask x where the text starts.
    start_x: f64,
    /// Mask y of the text's visual middle (half the x-height above the baseline).
    middle_y: f64,
    /// Length of the text in pixels along its reading direction.
    advance: f64,
}

impl TextMask {
    fn new(text: &str, size_px: f64) -> Result<TextMask, String> {
        let font = FontDesc::new(FontFamily::Name(FONT_FAMILY), size_px, FontStyle::Normal);
        let (advance, _) = font
            .box_size(text)
            .map_err(|err| format!("cannot lay out text {text:?}: {err}"))?;
        // plotters' ab_glyph path puts the baseline `size / 2` below the draw
        // position and scales glyphs so ascent - descent = size.
        let pad = 2.0;
        let top = (size_px * 0.45).ceil() + pad;
        let baseline = top + size_px / 2.0;
        let width = (advance as f64 + 2.0 * pad + size_px * 0.3).ceil() as usize;
        let height = (baseline + size_px * 0.35 + pad).ceil() as usize;
        let mut coverage = vec![0f32; width * height];
        let drawn = font
            .draw(text, (pad as i32, top as i32), |x, y, value| {
                if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                    let slot = &mut coverage[y as usize * width + x as usize];
                    *slot = slot.max(value.clamp(0.0, 1.0));
                }
                Ok::<(), std::convert::Infallible>(())
            })
            .map_err(|err| format!("cannot draw text {text:?}: {err}"))?;
        let Ok(()) = drawn;
        Ok(TextMask {
            width,
            height,
            coverage,
            start_x: pad,
            // DejaVu's x-height is 0.47 of ascent - descent; centre on its middle.
            middle_y: baseline - size_px * 0.235,
            advance: advance as f64,
        })
    }

    /// Bilinear sample of the coverage at mask position `(x, y)` (pixel centres at +0.5).
    fn sample(&self, x: f64, y: f64) -> f32 {
        let (fx, fy) = (x - 0.5, y - 0.5);
        let (x0, y0) = (fx.floor(), fy.floor());
        let (tx, ty) = ((fx - x0) as f32, (fy - y0) as f32);
        let at = |xi: f64, yi: f64| -> f32 {
            if xi < 0.0 || yi < 0.0 || xi >= self.width as f64 || yi >= self.height as f64 {
                0.0
            } else {
                self.coverage[yi as usize * self.width + xi as usize]
            }
        };
        let top = at(x0, y0) * (1.0 - tx) + at(x0 + 1.0, y0) * tx;
        let bottom = at(x0, y0 + 1.0) * (1.0 - tx) + at(x0 + 1.0, y0 + 1.0) * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// Draws the text with its reading direction `direction` (unit vector, screen
    /// coordinates), its middle line through `anchor`, aligned per `align`.
    fn draw(
        &self,
        canvas: &Canvas,
        anchor: (f64, f64),
        direction: (f64, f64),
        align: Align,
        colour: RGBColor,
    ) -> Result<(), String> {
        let (ax, ay) = direction;
        // "Down" for the glyphs: the reading direction turned 90 degrees clockwise on screen.
        let (dx, dy) = (-ay, ax);
        let shift = match align {
            Align::Start => 0.0,
            Align::Centre => self.advance / 2.0,
            Align::End => self.advance,
        };
        let mut origin = (anchor.0 - ax * shift, anchor.1 - ay * shift);
        let horizontal = ay.abs() < 1e-9 && ax > 0.0;
        if horizontal {
            // Snap so glyphs land on whole pixels and stay crisp.
            origin = (
                origin.0.round(),
                (origin.1 - self.middle_y).round() + self.middle_y,
            );
        }
        // Screen position of mask point (mx, my): origin + (mx - start_x) * a + (my - middle_y) * d.
        let corners = [
            (0.0, 0.0),
            (self.width as f64, 0.0),
            (0.0, self.height as f64),
            (self.width as f64, self.height as f64),
        ];
        let (mut min_x, mut min_y, mut max_x, mut max_y) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (mx, my) in corners {
            let (u, v) = (mx - self.start_x, my - self.middle_y);
            let (sx, sy) = (origin.0 + u * ax + v * dx, origin.1 + u * ay + v * dy);
            min_x = min_x.min(sx);
            min_y = min_y.min(sy);
            max_x = max_x.max(sx);
            max_y = max_y.max(sy);
        }
        let (image_w, image_h) = canvas.dim_in_pixel();
        let x_range =
            (min_x.floor().max(0.0) as i32)..=(max_x.ceil().min(image_w as f64 - 1.0) as i32);
        let y_range =
            (min_y.floor().max(0.0) as i32)..=(max_y.ceil().min(image_h as f64 - 1.0) as i32);
        for py in y_range {
            for px in x_range.clone() {
                let (qx, qy) = (px as f64 + 0.5 - origin.0, py as f64 + 0.5 - origin.1);
                let (u, v) = (qx * ax + qy * ay, qx * dx + qy * dy);
                let value = self.sample(u + self.start_x, v + self.middle_y);
                if value > 0.02 {
                    canvas
                        .draw_pixel(
                            (px, py),
                            &RGBAColor(colour.0, colour.1, colour.2, value as f64),
                        )
                        .map_err(|err| err.to_string())?;
                }
            }
        }
        Ok(())
    }
}

/// Pixel width of `text` at `size_px` in the bundled font.
fn text_width_px(text: &str, size_px: f64) -> Result<u32, RenderError> {
    FontDesc::new(FontFamily::Name(FONT_FAMILY), size_px, FontStyle::Normal)
        .box_size(text)
        .map(|(w, _)| w)
        .map_err(|err| RenderError::Font {
            message: format!("cannot measure {text:?}: {err}"),
        })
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
