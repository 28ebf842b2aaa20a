//! Text: labels rasterised into a coverage mask with the bundled font, so they can be
//! placed precisely and drawn at any angle.

use super::*;

/// Where a line of text sits relative to its anchor, along its reading direction.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(super) enum Align {
    Start,
    Centre,
    End,
}

/// A line of text rasterised once into a coverage mask (`[height][width]`,
/// 0..1), drawn anywhere at any angle by sampling the mask, so labels can be
/// centred exactly and the graph's labels can point away from the circle.
pub(super) struct TextMask {
    pub(super) width: usize,
    pub(super) height: usize,
    /// `[height * width]` glyph coverage.
    pub(super) coverage: Vec<f32>,
    /// Mask x where the text starts.
    pub(super) start_x: f64,
    /// Mask y of the text's visual middle (half the x-height above the baseline).
    pub(super) middle_y: f64,
    /// Length of the text in pixels along its reading direction.
    pub(super) advance: f64,
}

impl TextMask {
    pub(super) fn new(text: &str, size_px: f64) -> Result<TextMask, String> {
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
    pub(super) fn sample(&self, x: f64, y: f64) -> f32 {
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
    pub(super) fn draw(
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
pub(super) fn text_width_px(text: &str, size_px: f64) -> Result<u32, RenderError> {
    FontDesc::new(FontFamily::Name(FONT_FAMILY), size_px, FontStyle::Normal)
        .box_size(text)
        .map(|(w, _)| w)
        .map_err(|err| RenderError::Font {
            message: format!("cannot measure {text:?}: {err}"),
        })
}
