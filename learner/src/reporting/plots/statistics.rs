//! The statistics of a curve: each run's series, resampled on a common frame grid,
//! mean +- sample std over seeds.

use super::*;

/// A run's `(frames, percent)` series, strictly increasing in frames: NaN rows
/// skipped, and rows a restart superseded dropped (see the module doc).
pub fn run_series(run: &[MetricsPoint], metric: CurveMetric) -> Vec<(f64, f64)> {
    let mut series: Vec<(f64, f64)> = Vec::with_capacity(run.len());
    for point in run {
        let frames = point.frames as f64;
        // A row at or before an earlier row's frame count means the run went back
        // (restart from a checkpoint): the newer rows describe the run from here on.
        while series.last().is_some_and(|&(last, _)| last >= frames) {
            series.pop();
        }
        let value = metric.percent(point);
        if value.is_finite() {
            series.push((frames, value));
        }
    }
    series
}

/// Linear interpolation of `series` (strictly increasing x) at `x`; `None` outside
/// its x range or for an empty series.
pub fn interpolate_at(series: &[(f64, f64)], x: f64) -> Option<f64> {
    let (&(first_x, first_y), &(last_x, _)) = (series.first()?, series.last()?);
    if !(first_x..=last_x).contains(&x) {
        return None;
    }
    if x == first_x {
        return Some(first_y);
    }
    // First point at or beyond x; it has a predecessor because x > first_x.
    let upper = series.partition_point(|&(px, _)| px < x);
    let (x1, y1) = series[upper];
    let (x0, y0) = series[upper - 1];
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

/// The group's mean and standard deviation (percent) of `metric` over its runs, on
/// `grid_points` evenly spaced frame counts across the range all runs cover.
pub fn mean_curve(
    group: &CurveGroup,
    metric: CurveMetric,
    grid_points: usize,
) -> Result<MeanCurve, PlotError> {
    let method = method_label(group.method);
    if group.runs.is_empty() {
        return Err(PlotError::NoCurves {
            reason: format!("{} {method} has no runs", group.room),
        });
    }
    let mut all_series = Vec::with_capacity(group.runs.len());
    for (run, points) in group.runs.iter().enumerate() {
        let series = run_series(points, metric);
        if series.is_empty() {
            return Err(PlotError::EmptyRun {
                room: group.room,
                method,
                run,
                metric: metric.name(),
            });
        }
        all_series.push(series);
    }
    let start = all_series
        .iter()
        .map(|s| s[0].0)
        .fold(f64::NEG_INFINITY, f64::max);
    let end = all_series
        .iter()
        .map(|s| s[s.len() - 1].0)
        .fold(f64::INFINITY, f64::min);
    if end < start {
        return Err(PlotError::NoOverlap {
            room: group.room,
            method,
            start,
            end,
        });
    }
    let points = if end > start { grid_points.max(2) } else { 1 };
    let frames: Vec<f64> = (0..points)
        .map(|i| match points {
            1 => start,
            // The last point is `end` exactly, so no rounding pushes it past a run's end.
            _ if i == points - 1 => end,
            _ => start + (end - start) * i as f64 / (points - 1) as f64,
        })
        .collect();
    let runs = all_series.len();
    let mut mean = Vec::with_capacity(points);
    let mut std = Vec::with_capacity(points);
    let mut values = vec![0.0; runs];
    for &x in &frames {
        for (value, series) in values.iter_mut().zip(&all_series) {
            // Inside every run's range by construction of the grid.
            *value = interpolate_at(series, x).unwrap_or(f64::NAN);
        }
        let m = values.iter().sum::<f64>() / runs as f64;
        let variance = if runs > 1 {
            values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (runs - 1) as f64
        } else {
            0.0
        };
        mean.push(m);
        std.push(variance.sqrt());
    }
    Ok(MeanCurve {
        frames,
        mean,
        std,
        runs,
    })
}
