//! Reading runs for the curves: `metrics.csv` rows as points, the identity of a run
//! from its `config.json`, and grouping runs by room and method.

use super::*;

/// Reads `metrics.csv`. Columns are found by name in the header, so files with extra
/// or reordered columns read the same; a repeated header line (files concatenated)
/// is skipped; blank lines are skipped.
pub fn read_metrics_csv(path: &Path) -> Result<Vec<MetricsPoint>, PlotError> {
    let rows = read_rows(
        path,
        &[
            "wall_s",
            "frames",
            "episodes",
            "success_rate",
            "spl",
            "episode_length",
        ],
    )?;
    let mut points = Vec::with_capacity(rows.len());
    for (line, row) in rows {
        // A rate is in [0, 1], or NaN (no episode in the window yet).
        for (column, value) in [("success_rate", row.success_rate), ("spl", row.spl)] {
            if !(value.is_nan() || (0.0..=1.0).contains(&value)) {
                return Err(PlotError::OutOfRange {
                    path: path.to_path_buf(),
                    line,
                    column,
                    value,
                });
            }
        }
        points.push(MetricsPoint {
            wall_s: row.wall_s,
            frames: row.frames,
            episodes: row.episodes,
            success_rate: row.success_rate,
            spl: row.spl,
            episode_length: row.episode_length,
        });
    }
    Ok(points)
}

/// What identifies a run in its `config.json`.
pub(super) struct RunIdentity {
    pub(super) room: RoomType,
    pub(super) method: ModelKind,
    pub(super) seed: u64,
    /// Settings that must agree within a group: `with_stop` and `graph`, when present.
    pub(super) settings: [(&'static str, Option<String>); 2],
}

/// The part of `config.json` the curves need, typed (the rest of the run config is
/// not read, so curves of older runs still draw).
#[derive(serde::Deserialize)]
pub(super) struct RunIdentityFile {
    pub(super) room: RoomType,
    pub(super) model: ModelKind,
    pub(super) seed: u64,
    pub(super) with_stop: Option<bool>,
    pub(super) graph: Option<sim::graph::GraphVariant>,
}

pub(super) fn read_run_identity(path: &Path) -> Result<RunIdentity, PlotError> {
    let bad = |reason: String| PlotError::BadConfig {
        path: path.to_path_buf(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut json = serde_json::Deserializer::from_str(&text);
    let file: RunIdentityFile = serde_path_to_error::deserialize(&mut json).map_err(|error| {
        let key = error.path().to_string();
        let inner = error.into_inner();
        if inner.is_syntax() || inner.is_eof() {
            bad(format!("not valid JSON: {inner}"))
        } else if key == "." {
            bad(format!("not a run config: {inner}"))
        } else {
            bad(format!("`{key}`: {inner}"))
        }
    })?;
    Ok(RunIdentity {
        room: file.room,
        method: file.model,
        seed: file.seed,
        settings: [
            ("with_stop", file.with_stop.map(|v| v.to_string())),
            ("graph", file.graph.map(|v| v.to_string())),
        ],
    })
}

/// Reads every run directory (`config.json` + `metrics.csv`) and groups the runs by
/// room and method. Groups come in [`RoomType::ALL`] order, A3C before GCN; runs
/// within a group by seed. Refuses a seed listed twice and runs of one group that
/// differ in the stop setting or the graph variant.
pub fn curves_from_run_dirs(dirs: &[PathBuf]) -> Result<Vec<CurveGroup>, PlotError> {
    struct Run {
        dir: PathBuf,
        identity: RunIdentity,
        points: Vec<MetricsPoint>,
    }
    if dirs.is_empty() {
        return Err(PlotError::NoCurves {
            reason: "no run directories given".into(),
        });
    }
    let mut runs: Vec<Run> = Vec::with_capacity(dirs.len());
    for dir in dirs {
        let run_dir = runtime::run_dir::RunDir::new(dir);
        let identity = read_run_identity(&run_dir.config_path())?;
        let points = read_metrics_csv(&run_dir.metrics_path())?;
        for other in &runs {
            let (a, b) = (&other.identity, &identity);
            if a.room != b.room || a.method != b.method {
                continue;
            }
            let named = |second: &PathBuf| (other.dir.clone(), second.clone());
            if a.seed == b.seed {
                let (first, second) = named(dir);
                return Err(PlotError::DuplicateSeed {
                    first,
                    second,
                    room: b.room,
                    method: method_label(b.method),
                    seed: b.seed,
                });
            }
            if let Some(((setting, _), _)) = a
                .settings
                .iter()
                .zip(&b.settings)
                .find(|((_, x), (_, y))| x != y)
            {
                let (first, second) = named(dir);
                return Err(PlotError::MixedSettings {
                    first,
                    second,
                    room: b.room,
                    method: method_label(b.method),
                    setting,
                });
            }
        }
        runs.push(Run {
            dir: dir.clone(),
            identity,
            points,
        });
    }
    let order = |run: &Run| {
        let room = RoomType::ALL
            .iter()
            .position(|r| *r == run.identity.room)
            .unwrap_or(RoomType::ALL.len());
        (room, run.identity.method.slug(), run.identity.seed)
    };
    runs.sort_by_key(|run| order(run));
    let mut groups: Vec<CurveGroup> = Vec::new();
    for run in runs {
        match groups.last_mut() {
            Some(group)
                if group.room == run.identity.room && group.method == run.identity.method =>
            {
                group.runs.push(run.points);
            }
            _ => groups.push(CurveGroup {
                room: run.identity.room,
                method: run.identity.method,
                runs: vec![run.points],
            }),
        }
    }
    Ok(groups)
}
