//! Scene drawing: floor, grid, furniture, wall and small objects, labels, the agent,
//! its field of view, the path and the target rings, the scale bar and the legend.

use super::*;

pub(super) fn draw_scene(
    canvas: &Canvas,
    picture: &ScenePicture,
    layout: &SceneLayout,
) -> Result<(), String> {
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

pub(super) type DrawResult<'a> =
    Result<(), DrawingAreaErrorKind<<BitMapBackend<'a> as DrawingBackend>::ErrorType>>;

pub(super) fn draw_floor_and_grid<'a>(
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
pub(super) fn draw_axis_labels(
    canvas: &Canvas,
    scene: &Scene,
    layout: &SceneLayout,
) -> Result<(), String> {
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
pub(super) fn furniture_owner_grid(scene: &Scene) -> Vec<Option<usize>> {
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

pub(super) fn owner_at(scene: &Scene, owner: &[Option<usize>], x: i32, y: i32) -> Option<usize> {
    if x < 0 || y < 0 || x >= scene.width as i32 || y >= scene.height as i32 {
        return None;
    }
    owner[y as usize * scene.width as usize + x as usize]
}

pub(super) fn darker(colour: RGBColor, factor: f64) -> RGBColor {
    let f = |v: u8| (v as f64 * factor).round() as u8;
    RGBColor(f(colour.0), f(colour.1), f(colour.2))
}

pub(super) fn lighter(colour: RGBColor, towards_white: f64) -> RGBColor {
    let f = |v: u8| (v as f64 + (255.0 - v as f64) * towards_white).round() as u8;
    RGBColor(f(colour.0), f(colour.1), f(colour.2))
}

/// Black or white, whichever has the higher WCAG contrast ratio on `background`.
pub(super) fn text_colour_on(background: RGBColor) -> RGBColor {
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
pub(super) fn furniture_fill(entry_colour: RGBColor) -> RGBColor {
    lighter(entry_colour, 0.35)
}

pub(super) fn draw_furniture<'a>(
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
pub(super) fn face_segment(
    x0: i32,
    y0: i32,
    c: i32,
    side: Side,
    inset: i32,
) -> ((i32, i32), (i32, i32)) {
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
pub(super) fn heading_vector(heading: u8) -> (f64, f64) {
    let theta = (heading as f64 * 45.0).to_radians();
    (theta.sin(), -theta.cos())
}

pub(super) fn draw_fov<'a>(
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
pub(super) fn clip_polygon_to_rect(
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
pub(super) fn wall_bar_thickness(cell_px: u32) -> i32 {
    (cell_px as i32 / 4).max(3)
}

/// Corners of a wall object's bar: it lies on the outside (wall) side of the face.
pub(super) fn wall_bar_rect(
    layout: &SceneLayout,
    cell: Cell,
    side: Side,
) -> ((i32, i32), (i32, i32)) {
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
pub(super) fn map_code_font_px(cell_px: u32) -> f64 {
    (cell_px as f64 * 0.36).clamp(7.0, 20.0)
}

/// Codes and labels on the map only make sense when a cell can hold two letters.
pub(super) fn map_labels_fit(cell_px: u32) -> bool {
    cell_px >= 20
}

pub(super) fn draw_wall_objects(
    canvas: &Canvas,
    scene: &Scene,
    layout: &SceneLayout,
) -> Result<(), String> {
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

pub(super) fn small_object_radius(cell_px: u32) -> i32 {
    ((cell_px as f64 * 0.32).round() as i32).max(2)
}

pub(super) fn draw_small_objects(
    canvas: &Canvas,
    scene: &Scene,
    layout: &SceneLayout,
) -> Result<(), String> {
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
pub(super) fn draw_furniture_labels(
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

pub(super) fn draw_path<'a>(
    canvas: &Canvas<'a>,
    layout: &SceneLayout,
    path: &[(Cell, u8)],
) -> DrawResult<'a> {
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

pub(super) fn draw_ring<'a>(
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

pub(super) fn draw_target_rings<'a>(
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
pub(super) fn draw_agent_marker<'a>(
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

pub(super) fn draw_agent<'a>(
    canvas: &Canvas<'a>,
    layout: &SceneLayout,
    cell: Cell,
    heading: u8,
) -> DrawResult<'a> {
    draw_agent_marker(canvas, layout.cell_centre(cell), heading, layout.cell_f())
}

pub(super) fn draw_scale_bar(canvas: &Canvas, layout: &SceneLayout) -> Result<(), String> {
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

pub(super) fn draw_legend(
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

pub(super) fn draw_agent_swatch<'a>(canvas: &Canvas<'a>, centre: (f64, f64)) -> DrawResult<'a> {
    draw_agent_marker(canvas, (centre.0 - 4.0, centre.1), 2, 20.0)
}
