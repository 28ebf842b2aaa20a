//! Drawing the learning-curves figure: one panel per room and metric, the mean line
//! and its band, the legend and captions.

use super::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Width and height of the PNG [`learning_curves_png`] writes for `rooms` room types
/// and `methods` methods: the title, the legend (one entry per method, as many
/// columns as panels), then a block of panels per metric (success rate above SPL),
/// each block `min(rooms, 2)` panels wide and `ceil(rooms / 2)` high.
pub fn learning_curves_size(rooms: usize, methods: usize) -> (u32, u32) {
    let rooms = rooms.max(1);
    let columns = rooms.min(PANEL_COLUMNS) as u32;
    let rows = rooms.div_ceil(PANEL_COLUMNS) as u32;
    (
        columns * PANEL_WIDTH_PX,
        TITLE_BAND_PX
            + legend_band_height(methods, columns as usize)
            + 2 * (SECTION_BAND_PX + rows * PANEL_HEIGHT_PX),
    )
}

/// Height of the legend band: `methods` entries in `columns` columns.
fn legend_band_height(methods: usize, columns: usize) -> u32 {
    let rows = methods.max(1).div_ceil(columns.max(1)) as u32;
    rows * LEGEND_ROW_PX + 2 * LEGEND_PADDING_PX
}

/// Draws success rate and SPL learning curves of `groups` into the PNG `out`, of
/// [`learning_curves_size`] for the number of distinct rooms.
pub fn learning_curves_png(groups: &[CurveGroup], out: &Path) -> Result<(), PlotError> {
    if groups.is_empty() {
        return Err(PlotError::NoCurves {
            reason: "no curve groups".into(),
        });
    }
    for (i, a) in groups.iter().enumerate() {
        if groups[..i]
            .iter()
            .any(|b| a.room == b.room && a.method == b.method)
        {
            return Err(PlotError::DuplicateGroup {
                room: a.room,
                method: method_label(a.method),
            });
        }
    }
    let rooms: Vec<RoomType> = RoomType::ALL
        .into_iter()
        .filter(|room| groups.iter().any(|g| g.room == *room))
        .collect();
    // Curves first, so a bad group fails before any file is touched.
    let mut panels: Vec<Panel> = Vec::with_capacity(2 * rooms.len());
    for metric in [CurveMetric::SuccessRate, CurveMetric::Spl] {
        for &room in &rooms {
            let mut lines = Vec::new();
            let mut methods: Vec<&CurveGroup> = groups.iter().filter(|g| g.room == room).collect();
            methods.sort_by_key(|g| g.method.slug());
            for group in methods {
                lines.push((group.method, mean_curve(group, metric, CURVE_GRID_POINTS)?));
            }
            panels.push(Panel {
                room,
                metric,
                lines,
            });
        }
    }
    ensure_fonts_registered()?;
    if let Some(dir) = out.parent()
        && !dir.as_os_str().is_empty()
        && !dir.is_dir()
    {
        return Err(PlotError::Render(RenderError::MissingDirectory {
            path: out.to_path_buf(),
            dir: dir.to_path_buf(),
        }));
    }
    let draw_error = |message: String| PlotError::Draw {
        path: out.to_path_buf(),
        message,
    };
    let legend = legend_entries(&panels);
    let size = learning_curves_size(rooms.len(), legend.len());
    let root = BitMapBackend::new(out, size).into_drawing_area();
    draw_figure(&root, &panels, &legend, rooms.len()).map_err(draw_error)?;
    root.present().map_err(|e| draw_error(e.to_string()))
}

/// One panel: one room, one metric, a line per method.
pub(super) struct Panel {
    pub(super) room: RoomType,
    pub(super) metric: CurveMetric,
    pub(super) lines: Vec<(ModelKind, MeanCurve)>,
}

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// One entry of the figure's legend: a method, its colour and its seeds.
pub(super) struct LegendEntry {
    pub(super) method: ModelKind,
    pub(super) label: String,
}

/// The legend of every panel at once (each method has one colour throughout), in
/// [`ModelKind::ALL`]'s order, each method with its seeds: `A3C, 3 seeds`, or where
/// rooms differ the usual count and the exceptions, `A3C, 3 seeds (bathroom 6)`.
pub(super) fn legend_entries(panels: &[Panel]) -> Vec<LegendEntry> {
    let first_metric = panels.first().map(|p| p.metric);
    ModelKind::ALL
        .into_iter()
        .filter_map(|method| {
            // Both metrics average the same runs: one metric's panels say it all.
            let seeds: Vec<(RoomType, usize)> = panels
                .iter()
                .filter(|p| Some(p.metric) == first_metric)
                .filter_map(|p| {
                    p.lines
                        .iter()
                        .find(|(m, _)| *m == method)
                        .map(|(_, curve)| (p.room, curve.runs))
                })
                .collect();
            (!seeds.is_empty()).then(|| LegendEntry {
                method,
                label: format!("{}, {}", method_label(method), seeds_text(&seeds)),
            })
        })
        .collect()
}

/// `3 seeds`, or the most frequent count with the rooms that differ:
/// `3 seeds (bathroom 6)`.
fn seeds_text(seeds: &[(RoomType, usize)]) -> String {
    let plural = |n: usize| if n == 1 { "seed" } else { "seeds" };
    let mut counts: Vec<usize> = seeds.iter().map(|(_, n)| *n).collect();
    counts.sort_unstable();
    counts.dedup();
    let usual = counts
        .iter()
        .copied()
        .max_by_key(|n| (seeds.iter().filter(|(_, m)| m == n).count(), usize::MAX - n))
        .unwrap_or(0);
    let exceptions: Vec<String> = seeds
        .iter()
        .filter(|(_, n)| *n != usual)
        .map(|(room, n)| format!("{} {n}", room_title(*room).to_lowercase()))
        .collect();
    if exceptions.is_empty() {
        format!("{usual} {}", plural(usual))
    } else {
        format!("{usual} {} ({})", plural(usual), exceptions.join(", "))
    }
}

/// Draws the legend into its band: a line swatch and the label per entry, down the
/// first of `columns` columns, then the next.
fn draw_legend(band: &Area, entries: &[LegendEntry], columns: usize) -> Result<(), String> {
    let text = |e: DrawingAreaErrorKind<_>| e.to_string();
    let columns = columns.max(1);
    let rows = entries.len().div_ceil(columns).max(1);
    let column_width = band.dim_in_pixel().0 as i32 / columns as i32;
    for (index, entry) in entries.iter().enumerate() {
        let (row, column) = ((index % rows) as i32, (index / rows) as i32);
        let x = 16 + column * column_width;
        let y = LEGEND_PADDING_PX as i32 + row * LEGEND_ROW_PX as i32;
        let middle = y + LEGEND_ROW_PX as i32 / 2;
        let style = method_colour(entry.method).stroke_width(LINE_WIDTH_PX);
        band.draw(&PathElement::new(
            vec![(x, middle), (x + 28, middle)],
            style,
        ))
        .map_err(text)?;
        band.draw(&Text::new(
            entry.label.as_str(),
            (x + 38, middle),
            ("sans-serif", LEGEND_FONT_PX)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(text)?;
    }
    Ok(())
}

pub(super) fn draw_figure(
    root: &Area,
    panels: &[Panel],
    legend: &[LegendEntry],
    rooms: usize,
) -> Result<(), String> {
    let text = |e: DrawingAreaErrorKind<_>| e.to_string();
    root.fill(&WHITE).map_err(text)?;
    let seeds: Vec<usize> = panels
        .iter()
        .flat_map(|p| p.lines.iter().map(|(_, c)| c.runs))
        .collect();
    let (fewest, most) = (
        seeds.iter().copied().min().unwrap_or(0),
        seeds.iter().copied().max().unwrap_or(0),
    );
    let seeds_text = if fewest == most {
        format!("{most}")
    } else {
        format!("{fewest}-{most}")
    };
    // Short lines, so the title fits the one-room figure (one panel wide). The curves
    // are what training saw (its starts, sampled actions), not the evaluation.
    let subtitles = [
        format!("rolling over the last {EPISODE_WINDOW} training episodes, not the evaluation"),
        if most <= 1 {
            "one seed per curve, so no band".to_string()
        } else {
            format!("mean over {seeds_text} seeds, shaded band = \u{b1}1 std")
        },
    ];
    let (title_band, body) = root.split_vertically(TITLE_BAND_PX);
    title_band
        .draw(&Text::new(
            "Learning curves over training episodes",
            (16, 12),
            ("sans-serif", TITLE_FONT_PX).into_font().color(&BLACK),
        ))
        .map_err(text)?;
    for (line, subtitle) in subtitles.iter().enumerate() {
        title_band
            .draw(&Text::new(
                subtitle.as_str(),
                (
                    16,
                    12 + TITLE_FONT_PX as i32 + 8 + line as i32 * (SUBTITLE_FONT_PX as i32 + 6),
                ),
                ("sans-serif", SUBTITLE_FONT_PX)
                    .into_font()
                    .color(&RGBColor(60, 60, 60)),
            ))
            .map_err(text)?;
    }
    let rows = rooms.div_ceil(PANEL_COLUMNS) as u32;
    let columns = rooms.min(PANEL_COLUMNS);
    // The legend sits outside every plot area, so it hides no curve.
    let (legend_band, body) = body.split_vertically(legend_band_height(legend.len(), columns));
    draw_legend(&legend_band, legend, columns)?;
    let block_height = SECTION_BAND_PX + rows * PANEL_HEIGHT_PX;
    let (top, bottom) = body.split_vertically(block_height);
    for (block, panels) in [top, bottom].iter().zip(panels.chunks(rooms)) {
        let (section, grid) = block.split_vertically(SECTION_BAND_PX);
        let metric = panels
            .first()
            .map_or(CurveMetric::SuccessRate, |p| p.metric);
        let heading = match metric {
            CurveMetric::SuccessRate => "Success rate (%)",
            CurveMetric::Spl => "SPL: success weighted by path length (%)",
        };
        section
            .draw(&Text::new(
                heading,
                (16, 8),
                ("sans-serif", SECTION_FONT_PX)
                    .into_font()
                    .color(&RGBColor(60, 60, 60)),
            ))
            .map_err(text)?;
        let cells = grid.split_evenly((rows as usize, columns));
        for (cell, panel) in cells.iter().zip(panels) {
            draw_panel(cell, panel)?;
        }
    }
    Ok(())
}

pub(super) fn draw_panel(area: &Area, panel: &Panel) -> Result<(), String> {
    let text = |e: DrawingAreaErrorKind<_>| e.to_string();
    let x_end = panel
        .lines
        .iter()
        .filter_map(|(_, c)| c.frames.last().copied())
        .fold(1.0f64, f64::max);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{}: {}", room_title(panel.room), panel.metric.name()),
            ("sans-serif", CAPTION_FONT_PX),
        )
        .margin(12)
        .margin_right(24)
        .x_label_area_size(46)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_end, 0.0..100.0)
        .map_err(text)?;
    chart
        .configure_mesh()
        .x_desc("training frames")
        .y_desc(panel.metric.axis_label())
        .x_labels(7)
        .y_labels(11)
        .x_label_formatter(&|x| format_frames(*x))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .axis_desc_style(("sans-serif", AXIS_LABEL_FONT_PX))
        .label_style(("sans-serif", TICK_FONT_PX))
        .max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()
        .map_err(text)?;
    for (method, curve) in &panel.lines {
        let colour = method_colour(*method);
        if curve.runs > 1 {
            let upper = curve
                .frames
                .iter()
                .zip(curve.mean.iter().zip(&curve.std))
                .map(|(&x, (&m, &s))| (x, (m + s).min(100.0)));
            let lower = curve
                .frames
                .iter()
                .zip(curve.mean.iter().zip(&curve.std))
                .rev()
                .map(|(&x, (&m, &s))| (x, (m - s).max(0.0)));
            let outline: Vec<(f64, f64)> = upper.chain(lower).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    colour.mix(BAND_OPACITY).filled(),
                )))
                .map_err(text)?;
        }
    }
    for (method, curve) in &panel.lines {
        let style = method_colour(*method).stroke_width(LINE_WIDTH_PX);
        chart
            .draw_series(LineSeries::new(
                curve.frames.iter().copied().zip(curve.mean.iter().copied()),
                style,
            ))
            .map_err(text)?;
    }
    Ok(())
}

/// Frame counts as axis labels: `0`, `500k`, `1.5M`, `25M`.
pub fn format_frames(frames: f64) -> String {
    let (scaled, suffix) = if frames.abs() >= 1e6 {
        (frames / 1e6, "M")
    } else if frames.abs() >= 1e3 {
        (frames / 1e3, "k")
    } else {
        (frames, "")
    };
    let mut text = format!("{scaled:.2}");
    while text.ends_with('0') {
        text.pop();
    }
    if text.ends_with('.') {
        text.pop();
    }
    format!("{text}{suffix}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_legend_gives_each_method_its_usual_seeds_and_the_rooms_that_differ() {
        use RoomType::*;
        assert_eq!(seeds_text(&[(Kitchen, 3), (Bathroom, 3)]), "3 seeds");
        assert_eq!(seeds_text(&[(Kitchen, 1)]), "1 seed");
        assert_eq!(
            seeds_text(&[(Kitchen, 3), (LivingRoom, 3), (Bathroom, 6)]),
            "3 seeds (bathroom 6)"
        );
        // A tie takes the smaller count as the usual one.
        assert_eq!(
            seeds_text(&[(Kitchen, 6), (Bathroom, 3)]),
            "3 seeds (kitchen 6)"
        );
    }
}
