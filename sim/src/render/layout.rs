//! Scene layout: where the map, the axis labels, the scale bar and the legend go, and
//! the legend's entries.

use super::*;

pub(super) type Canvas<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// Space around the map and the legend.
pub(super) const MAP_MARGIN_PX: u32 = 16;
/// Band above the map holding the title.
pub(super) const TITLE_HEIGHT_PX: u32 = 40;
pub(super) const TITLE_FONT_PX: f64 = 22.0;
/// Band left of and above the map holding the cell coordinates.
pub(super) const AXIS_BAND_PX: u32 = 22;
pub(super) const AXIS_FONT_PX: f64 = 12.0;
/// Left edge of the map.
pub(super) const MAP_LEFT_PX: u32 = MAP_MARGIN_PX + AXIS_BAND_PX;
/// Top edge of the map.
pub(super) const MAP_TOP_PX: u32 = TITLE_HEIGHT_PX + AXIS_BAND_PX;
/// Band below the map holding the scale bar and the grid note (two lines).
pub(super) const SCALE_BAR_BAND_PX: u32 = 58;
/// Text beside the 1 m scale bar.
pub(super) const SCALE_BAR_TEXT: &str = "1 m";
/// Line under the scale bar explaining the grid.
pub(super) const GRID_NOTE: &str = "0.25 m cells, darker lines every 1 m; north is up";
/// Gap between the map and the legend.
pub(super) const LEGEND_GAP_PX: u32 = 24;
pub(super) const LEGEND_ROW_PX: u32 = 21;
/// Extra space above each legend section header.
pub(super) const LEGEND_SECTION_GAP_PX: u32 = 8;
pub(super) const LEGEND_FONT_PX: f64 = 15.0;
/// Width of the swatch column in the legend.
pub(super) const LEGEND_SWATCH_PX: u32 = 26;
/// Cells per metre line of the grid: 1 m / 0.25 m.
pub(super) const CELLS_PER_METRE: u32 = (1.0 / CELL_SIZE_M) as u32;

pub(super) const BACKGROUND: RGBColor = RGBColor(255, 255, 255);
pub(super) const OUTSIDE_COLOUR: RGBColor = RGBColor(62, 62, 66);
pub(super) const FLOOR_COLOUR: RGBColor = RGBColor(244, 240, 230);
pub(super) const TEXT_COLOUR: RGBColor = RGBColor(25, 25, 25);
pub(super) const SECTION_TEXT_COLOUR: RGBColor = RGBColor(100, 100, 100);
pub(super) const WALL_TEXT_COLOUR: RGBColor = RGBColor(235, 235, 235);
pub(super) const TARGET_RING_COLOUR: RGBColor = RGBColor(220, 0, 40);
pub(super) const AGENT_COLOUR: RGBColor = RGBColor(20, 20, 90);
pub(super) const PATH_COLOUR: RGBAColor = RGBAColor(25, 85, 230, 0.85);
pub(super) const PATH_START_COLOUR: RGBColor = RGBColor(20, 150, 40);
pub(super) const PATH_END_COLOUR: RGBColor = RGBColor(10, 40, 130);
pub(super) const FOV_FILL: RGBAColor = RGBAColor(255, 185, 0, 0.30);
pub(super) const FOV_EDGE: RGBAColor = RGBAColor(205, 135, 0, 0.95);

/// Twenty colours chosen to be mutually distinct (Sasha Trubetskoy's list of
/// 20 simple distinct colours), assigned in legend order within each kind of
/// object so no two classes of one kind share a colour below 20 classes.
pub(super) const PALETTE: [RGBColor; 20] = [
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
pub(super) enum ObjectKind {
    Furniture,
    Wall,
    Small,
}

impl ObjectKind {
    pub(super) fn of(placement: &Placement) -> ObjectKind {
        match placement {
            Placement::Furniture { .. } => ObjectKind::Furniture,
            Placement::Wall { .. } => ObjectKind::Wall,
            Placement::Surface { .. } => ObjectKind::Small,
        }
    }

    pub(super) fn heading(self) -> &'static str {
        match self {
            ObjectKind::Furniture => "Furniture (cells)",
            ObjectKind::Wall => "On walls (bars)",
            ObjectKind::Small => "Small objects (dots)",
        }
    }
}

/// One legend row for a (kind, class) pair present in the scene.
pub(super) struct LegendEntry {
    pub(super) kind: ObjectKind,
    pub(super) class: Class,
    pub(super) colour: RGBColor,
    /// Short code (1-3 characters, unique in the picture) written on the map.
    pub(super) code: String,
    pub(super) instances: usize,
}

/// Legend rows explaining the overlays, present only when the overlay is drawn.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(super) enum Marker {
    Agent,
    FieldOfView { fov_deg: f32, range_m: f32 },
    PathStart,
    PathEnd { states: usize },
    Target { class: Class, instances: usize },
}

impl Marker {
    pub(super) fn text(self) -> String {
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
pub(super) struct SceneLayout {
    pub(super) cell_px: u32,
    /// Top-left corner of the map in image pixels.
    pub(super) map_origin: (i32, i32),
    /// Map size in pixels: `[width * cell_px, height * cell_px]`.
    pub(super) map_size: (u32, u32),
    pub(super) legend_origin: (i32, i32),
    pub(super) image_size: (u32, u32),
    /// Sorted by kind, then class name.
    pub(super) entries: Vec<LegendEntry>,
    pub(super) markers: Vec<Marker>,
}

impl SceneLayout {
    pub(super) fn new(picture: &ScenePicture) -> Result<SceneLayout, RenderError> {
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

    pub(super) fn entry(&self, kind: ObjectKind, class: Class) -> Option<&LegendEntry> {
        self.entries
            .iter()
            .find(|e| e.kind == kind && e.class == class)
    }

    /// Top-left image pixel of `cell`.
    pub(super) fn cell_corner(&self, cell: Cell) -> (i32, i32) {
        let c = self.cell_px as i32;
        (
            self.map_origin.0 + cell.x as i32 * c,
            self.map_origin.1 + cell.y as i32 * c,
        )
    }

    /// Centre of `cell` in image pixels (sub-pixel).
    pub(super) fn cell_centre(&self, cell: Cell) -> (f64, f64) {
        let (x, y) = self.cell_corner(cell);
        let half = self.cell_px as f64 / 2.0;
        (x as f64 + half, y as f64 + half)
    }

    pub(super) fn cell_f(&self) -> f64 {
        self.cell_px as f64
    }
}

pub(super) fn legend_entry_text(entry: &LegendEntry) -> String {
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
pub(super) fn short_codes(classes: &[Class]) -> Vec<String> {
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
