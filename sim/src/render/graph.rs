//! Graph drawing: the knowledge graph as a circle layout with bent edges and labels
//! pointing away from the circle.

use super::*;

/// Centre of the node circle in the graph picture (a little below the image
/// centre, leaving the top band for the title).
pub(super) const GRAPH_CENTRE: (f64, f64) = (700.0, 735.0);
/// Radius of the node circle: leaves ~170 px outside it for the longest labels.
pub(super) const GRAPH_RADIUS: f64 = 455.0;
pub(super) const GRAPH_NODE_RADIUS: i32 = 9;
pub(super) const GRAPH_LABEL_FONT_PX: f64 = 17.0;
/// How far an edge's midpoint is pulled towards the circle's centre (0 = straight
/// chords): bundles long edges through the middle and keeps short ones visible.
pub(super) const GRAPH_EDGE_BEND: f64 = 0.35;
pub(super) const KNOWN_EDGE_COLOUR: RGBAColor = RGBAColor(52, 101, 164, 0.30);
pub(super) const NOVEL_EDGE_COLOUR: RGBAColor = RGBAColor(232, 113, 10, 0.65);
pub(super) const KNOWN_LABEL_COLOUR: RGBColor = RGBColor(30, 45, 70);
pub(super) const NOVEL_LABEL_COLOUR: RGBColor = RGBColor(180, 80, 0);

/// Position of node `i` of `n`, clockwise from the top.
pub(super) fn graph_node_position(i: usize, n: usize) -> (f64, f64) {
    let angle = std::f64::consts::TAU * i as f64 / n as f64 - std::f64::consts::FRAC_PI_2;
    (
        GRAPH_CENTRE.0 + GRAPH_RADIUS * angle.cos(),
        GRAPH_CENTRE.1 + GRAPH_RADIUS * angle.sin(),
    )
}

pub(super) fn draw_graph(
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
pub(super) fn bent_edge(p: (f64, f64), q: (f64, f64)) -> Vec<(i32, i32)> {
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
