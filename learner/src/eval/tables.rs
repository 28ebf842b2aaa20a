//! Evaluation reports and the paper's results tables.
//!
//! An [`EvalReport`] is what one evaluation of one policy (one method, one training
//! seed, one room type, with or without Stop) measured, saved as JSON. [`aggregate`]
//! groups many reports by (method, room, stop setting, evaluation setting) and gives
//! mean ± sample standard deviation over seeds of SPL and success rate in percent;
//! [`markdown_table`] and [`plain_table`] lay a [`Table`] out like the paper's Tables 1
//! and 2: rows are setting x method (Random, A3C, GCN, then any other method by
//! name), columns Kitchen, Living room, Bedroom, Bathroom and Avg., cells
//! "SPL / SR".
//!
//! The Avg. column is the mean of the four room cells; its ± is the standard
//! deviation of that mean when the rooms are independent runs, sqrt(Σ σ_r²) / 4 (a
//! room's model is trained separately, so seeds are not paired across rooms). It is
//! shown only when all four rooms have data.

use super::EvalError;
use super::episodes::{EvalSetting, StartRule};
use super::runner::SettingResult;
use learning::model::ModelKind;
use serde::{Deserialize, Serialize};
use sim::RoomType;
use std::fmt::Write as _;
use std::path::Path;

/// The random baseline's method name, the first row of every table.
pub const RANDOM_METHOD: &str = "Random";

/// The method names of the tables, in row order: [`RANDOM_METHOD`], then every
/// network's [`ModelKind::label`] in registry order (the paper's A3C and GCN with the
/// controls between them). Reports name their method with one of these (matched
/// case-insensitively); any other name (an ablation such as `GCN drop-edges:0.2`)
/// gets rows after them.
pub fn table_methods() -> impl Iterator<Item = &'static str> {
    std::iter::once(RANDOM_METHOD).chain(ModelKind::ALL.into_iter().map(ModelKind::label))
}

/// Whether `name` is one of [`table_methods`] (in its canonical spelling).
pub fn is_table_method(name: &str) -> bool {
    table_methods().any(|method| method == name)
}

/// Seeds per method in the paper (and this project's protocol); cells with another
/// count are marked `(n=k)`.
pub const PAPER_SEEDS: usize = 3;

/// Column labels, in the paper's column order (the order of `RoomType::ALL`).
const ROOM_LABELS: [&str; 4] = ["Kitchen", "Living room", "Bedroom", "Bathroom"];

/// What one evaluation of one trained policy (or the random baseline) measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub room: RoomType,
    /// `Random`, `A3C`, `GCN`, or an ablation's name.
    pub method: String,
    /// Training seed of the evaluated model; `None` for the random baseline.
    pub seed: Option<u64>,
    /// Whether the action set had Stop (Table 1) or not (Table 2).
    pub with_stop: bool,
    /// Environment frames the model was trained on; `None` for the random baseline.
    pub frames_trained: Option<u64>,
    /// Seed of the episode lists (the same for every compared method).
    pub eval_seed: u64,
    /// Seed of the stochastic action sampling.
    pub action_seed: u64,
    /// World seed of the evaluated run (the built-in scenes are generated from it).
    pub world_seed: u64,
    /// The manifest of the scene directory evaluated in, when not the built-in scenes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scene_files: Option<std::path::PathBuf>,
    pub settings: Vec<SettingResult>,
    /// The command and build that made the report. Reports written before it was
    /// recorded have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<runtime::run_config::Provenance>,
}

impl EvalReport {
    /// The result of `setting`, if it was evaluated.
    pub fn setting(&self, setting: EvalSetting) -> Option<&SettingResult> {
        self.settings.iter().find(|s| s.setting == setting)
    }

    /// Writes the report as compact JSON (via a temporary file and a rename, so a
    /// reader never sees half a report); `eval.md` beside it is the readable form.
    pub fn save(&self, path: &Path) -> Result<(), EvalError> {
        let io = |source| EvalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string(self).map_err(|source| EvalError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let mut temporary = path.as_os_str().to_owned();
        temporary.push(".tmp");
        std::fs::write(&temporary, text + "\n").map_err(io)?;
        std::fs::rename(&temporary, path).map_err(io)
    }

    /// Reads a report written by [`EvalReport::save`].
    pub fn load(path: &Path) -> Result<EvalReport, EvalError> {
        let text = std::fs::read_to_string(path).map_err(|source| EvalError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|source| EvalError::Json {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The canonical spelling of a method name: one of [`table_methods`] when it
/// matches one case-insensitively, otherwise the name itself.
pub fn canonical_method(name: &str) -> String {
    table_methods()
        .find(|m| m.eq_ignore_ascii_case(name.trim()))
        .map_or_else(|| name.trim().to_string(), |m| m.to_string())
}

/// Mean and sample standard deviation of n samples.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    pub mean: f64,
    /// Sample standard deviation (divisor n - 1); 0 when n = 1.
    pub std: f64,
    pub n: usize,
}

impl MeanStd {
    /// `None` for no samples.
    pub fn of(samples: &[f64]) -> Option<MeanStd> {
        let n = samples.len();
        if n == 0 {
            return None;
        }
        let mean = samples.iter().sum::<f64>() / n as f64;
        let std = if n < 2 {
            0.0
        } else {
            let squares: f64 = samples.iter().map(|x| (x - mean) * (x - mean)).sum();
            (squares / (n - 1) as f64).sqrt()
        };
        Some(MeanStd { mean, std, n })
    }
}

/// One cell of a results table: SPL and success rate in percent, over seeds.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableCell {
    pub spl: MeanStd,
    pub success_rate: MeanStd,
}

/// One aggregated group of reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableEntry {
    /// Canonical method name (see [`canonical_method`]).
    pub method: String,
    pub room: RoomType,
    pub with_stop: bool,
    pub setting: EvalSetting,
    pub cell: TableCell,
}

/// The Avg. column's content for one row.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum AverageCell {
    /// No room has data.
    NotRun,
    /// Some rooms have data, not all four (this many).
    Incomplete { rooms: usize },
    /// Mean of the four room means; ± is sqrt(Σ σ²) / 4; n is the smallest room n.
    Complete(TableCell),
}

/// Aggregated results: one entry per (method, room, stop setting, eval setting).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Table {
    pub entries: Vec<TableEntry>,
}

impl Table {
    /// The cell of (method, room, stop setting, eval setting), if any report had it.
    pub fn cell(
        &self,
        method: &str,
        room: RoomType,
        with_stop: bool,
        setting: EvalSetting,
    ) -> Option<&TableCell> {
        let method = canonical_method(method);
        self.entries
            .iter()
            .find(|e| {
                e.method == method
                    && e.room == room
                    && e.with_stop == with_stop
                    && e.setting == setting
            })
            .map(|e| &e.cell)
    }

    /// The Avg. column of a row.
    pub fn average(&self, method: &str, with_stop: bool, setting: EvalSetting) -> AverageCell {
        let cells: Vec<&TableCell> = RoomType::ALL
            .iter()
            .filter_map(|room| self.cell(method, *room, with_stop, setting))
            .collect();
        match cells.len() {
            0 => AverageCell::NotRun,
            rooms if rooms < RoomType::ALL.len() => AverageCell::Incomplete { rooms },
            rooms => {
                let combine = |part: fn(&TableCell) -> MeanStd| {
                    let parts: Vec<MeanStd> = cells.iter().map(|c| part(c)).collect();
                    MeanStd {
                        mean: parts.iter().map(|p| p.mean).sum::<f64>() / rooms as f64,
                        std: parts.iter().map(|p| p.std * p.std).sum::<f64>().sqrt() / rooms as f64,
                        n: parts.iter().map(|p| p.n).min().unwrap_or(0),
                    }
                };
                AverageCell::Complete(TableCell {
                    spl: combine(|c| c.spl),
                    success_rate: combine(|c| c.success_rate),
                })
            }
        }
    }

    /// The rows of the table for one stop setting and start rule: the paper's four
    /// settings (and validation when present) x the paper's methods (and any other
    /// method present, by name), in the paper's order.
    pub fn rows(&self, with_stop: bool, starts: StartRule) -> Vec<(EvalSetting, String)> {
        let mut settings: Vec<EvalSetting> = EvalSetting::PAPER
            .iter()
            .map(|s| EvalSetting { starts, ..*s })
            .collect();
        let mut methods: Vec<String> = table_methods().map(str::to_string).collect();
        let mut extra_methods: Vec<String> = Vec::new();
        for entry in self
            .entries
            .iter()
            .filter(|e| e.with_stop == with_stop && e.setting.starts == starts)
        {
            if !settings.contains(&entry.setting) {
                settings.push(entry.setting);
            }
            if !methods.contains(&entry.method) && !extra_methods.contains(&entry.method) {
                extra_methods.push(entry.method.clone());
            }
        }
        settings.sort_by_key(|s| s.row_rank());
        extra_methods.sort();
        methods.extend(extra_methods);
        settings
            .iter()
            .flat_map(|s| methods.iter().map(move |m| (*s, m.clone())))
            .collect()
    }
}

/// Groups `reports` by (method, room, stop setting, eval setting) and gives, per
/// group, mean ± sample std over the reports (seeds) of SPL and SR in percent.
pub fn aggregate(reports: &[EvalReport]) -> Table {
    type Key = (String, RoomType, bool, EvalSetting);
    let mut groups: Vec<(Key, Vec<f64>, Vec<f64>)> = Vec::new();
    for report in reports {
        let method = canonical_method(&report.method);
        for result in &report.settings {
            let key = (
                method.clone(),
                report.room,
                report.with_stop,
                result.setting,
            );
            let index = match groups.iter().position(|(k, _, _)| *k == key) {
                Some(index) => index,
                None => {
                    groups.push((key, Vec::new(), Vec::new()));
                    groups.len() - 1
                }
            };
            groups[index].1.push(100.0 * result.spl);
            groups[index].2.push(100.0 * result.success_rate);
        }
    }
    let entries = groups
        .into_iter()
        .filter_map(|((method, room, with_stop, setting), spl, sr)| {
            Some(TableEntry {
                method,
                room,
                with_stop,
                setting,
                cell: TableCell {
                    spl: MeanStd::of(&spl)?,
                    success_rate: MeanStd::of(&sr)?,
                },
            })
        })
        .collect();
    Table { entries }
}

/// "38.5 ± 1.2 / 51.0 ± 2.0", with " (n=k)" when k is not [`PAPER_SEEDS`].
pub fn format_cell(cell: &TableCell) -> String {
    let mut text = format!(
        "{:.1} ± {:.1} / {:.1} ± {:.1}",
        cell.spl.mean, cell.spl.std, cell.success_rate.mean, cell.success_rate.std
    );
    let n = cell.spl.n.min(cell.success_rate.n);
    if n != PAPER_SEEDS {
        let _ = write!(text, " (n={n})");
    }
    text
}

/// Text of a room cell: the numbers, or "not run".
fn room_cell_text(
    table: &Table,
    method: &str,
    room: RoomType,
    with_stop: bool,
    setting: EvalSetting,
) -> String {
    table
        .cell(method, room, with_stop, setting)
        .map_or_else(|| "not run".to_string(), format_cell)
}

fn average_cell_text(table: &Table, method: &str, with_stop: bool, setting: EvalSetting) -> String {
    match table.average(method, with_stop, setting) {
        AverageCell::NotRun => "not run".to_string(),
        AverageCell::Incomplete { rooms } => format!("incomplete ({rooms}/4 rooms)"),
        AverageCell::Complete(cell) => format_cell(&cell),
    }
}

/// Which part of a table to lay out.
#[derive(Copy, Clone, Debug)]
struct Layout<'a> {
    /// The settings' start rule: the main table, or the any-start one.
    starts: StartRule,
    /// Room columns, in this order; the Avg. column only when all four are shown.
    rooms: &'a [RoomType],
    /// Keep only rows of methods that have data (one run's table); otherwise every
    /// paper method gets its rows, "not run" where it has none.
    only_present: bool,
}

const PAPER_LAYOUT: Layout<'static> = Layout {
    starts: StartRule::Training,
    rooms: &RoomType::ALL,
    only_present: false,
};

/// The table's text grid: header row, then one row per (setting, method), the
/// setting label only on a group's first row.
fn grid(table: &Table, with_stop: bool, layout: Layout<'_>) -> Vec<Vec<String>> {
    let all_rooms = layout.rooms.len() == RoomType::ALL.len();
    let mut header: Vec<String> = vec!["Setting".into(), "Method".into()];
    header.extend(
        layout
            .rooms
            .iter()
            .map(|r| ROOM_LABELS[*r as usize].to_string()),
    );
    if all_rooms {
        header.push("Avg.".into());
    }
    let mut rows = vec![header];
    let mut previous: Option<EvalSetting> = None;
    for (setting, method) in table.rows(with_stop, layout.starts) {
        if layout.only_present
            && !table
                .entries
                .iter()
                .any(|e| e.method == method && e.with_stop == with_stop && e.setting == setting)
        {
            continue;
        }
        let mut row = vec![
            if previous == Some(setting) {
                String::new()
            } else {
                setting.label()
            },
            method.clone(),
        ];
        previous = Some(setting);
        for &room in layout.rooms {
            row.push(room_cell_text(table, &method, room, with_stop, setting));
        }
        if all_rooms {
            row.push(average_cell_text(table, &method, with_stop, setting));
        }
        rows.push(row);
    }
    rows
}

fn caption(with_stop: bool, starts: StartRule) -> String {
    let (number, what) = if with_stop {
        (1, "with the stop action")
    } else {
        (2, "without the stop action")
    };
    let (suffix, from) = match starts {
        StartRule::Training => (
            "",
            "starts as in training (L >= 5, bathrooms L >= 6 in world v2)",
        ),
        StartRule::AnyStart => ("b", "any start that does not see the target (L >= 1)"),
    };
    format!(
        "Table {number}{suffix}: results {what}, {from}. SPL / success rate (%), mean ± \
         sample std over seeds; (n=k) marks cells with other than {PAPER_SEEDS} seeds \
         (n=1 has std 0)."
    )
}

/// The start rules `table` has entries for with this stop setting: the training
/// starts always (the main table, "not run" where empty), any start when present.
fn start_rules(table: &Table, with_stop: bool) -> Vec<StartRule> {
    let mut rules = vec![StartRule::Training];
    if table
        .entries
        .iter()
        .any(|e| e.with_stop == with_stop && e.setting.starts == StartRule::AnyStart)
    {
        rules.push(StartRule::AnyStart);
    }
    rules
}

/// The paper's table layout in Markdown: the main table, then the any-start one
/// when the table has such entries.
pub fn markdown_table(table: &Table, with_stop: bool) -> String {
    paper_tables(table, with_stop, markdown_grid)
}

/// Every start rule's table of the paper's layout, drawn by `draw`.
fn paper_tables(
    table: &Table,
    with_stop: bool,
    draw: fn(&Table, bool, Layout<'_>) -> String,
) -> String {
    start_rules(table, with_stop)
        .into_iter()
        .map(|starts| {
            let layout = Layout {
                starts,
                ..PAPER_LAYOUT
            };
            draw(table, with_stop, layout)
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// One evaluation report in the paper's layout (its room's column, its method's
/// rows), as (plain text, Markdown): what `learner eval` prints and writes. With
/// `baseline` (the random policy on the same episodes), its rows stand beside.
pub fn report_tables(report: &EvalReport, baseline: Option<&EvalReport>) -> (String, String) {
    let reports: Vec<EvalReport> = baseline.into_iter().chain([report]).cloned().collect();
    let table = aggregate(&reports);
    let (mut plain, mut markdown) = (Vec::new(), Vec::new());
    for starts in start_rules(&table, report.with_stop) {
        let layout = Layout {
            starts,
            rooms: std::slice::from_ref(&report.room),
            only_present: true,
        };
        plain.push(plain_grid(&table, report.with_stop, layout));
        markdown.push(markdown_grid(&table, report.with_stop, layout));
    }
    (plain.join("\n"), markdown.join("\n"))
}

fn markdown_grid(table: &Table, with_stop: bool, layout: Layout<'_>) -> String {
    let rows = grid(table, with_stop, layout);
    let mut out = format!("{}\n\n", caption(with_stop, layout.starts));
    for (index, row) in rows.iter().enumerate() {
        let _ = writeln!(out, "| {} |", row.join(" | "));
        if index == 0 {
            let _ = writeln!(out, "|{}", "---|".repeat(row.len()));
        }
    }
    out
}

/// The same tables as aligned plain text, for the terminal.
pub fn plain_table(table: &Table, with_stop: bool) -> String {
    paper_tables(table, with_stop, plain_grid)
}

fn plain_grid(table: &Table, with_stop: bool, layout: Layout<'_>) -> String {
    let rows = grid(table, with_stop, layout);
    let columns = rows.first().map_or(0, Vec::len);
    let widths: Vec<usize> = (0..columns)
        .map(|c| rows.iter().map(|r| r[c].chars().count()).max().unwrap_or(0))
        .collect();
    let mut out = format!("{}\n", caption(with_stop, layout.starts));
    for (index, row) in rows.iter().enumerate() {
        let line: Vec<String> = row
            .iter()
            .zip(&widths)
            .map(|(text, width)| {
                let pad = width - text.chars().count();
                format!("{text}{}", " ".repeat(pad))
            })
            .collect();
        let _ = writeln!(out, "{}", line.join("  ").trim_end());
        if index == 0 {
            let total = widths.iter().sum::<usize>() + 2 * columns.saturating_sub(1);
            let _ = writeln!(out, "{}", "-".repeat(total));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_std_uses_n_minus_one() {
        let stats = MeanStd::of(&[2.0, 4.0, 9.0]).unwrap();
        assert!((stats.mean - 5.0).abs() < 1e-12);
        // Σ (x - 5)² = 9 + 1 + 16 = 26; 26 / 2 = 13.
        assert!((stats.std - 13f64.sqrt()).abs() < 1e-12);
        assert_eq!(stats.n, 3);
        let single = MeanStd::of(&[7.5]).unwrap();
        assert_eq!((single.mean, single.std, single.n), (7.5, 0.0, 1));
        assert!(MeanStd::of(&[]).is_none());
    }

    #[test]
    fn method_names_are_canonicalised() {
        assert_eq!(canonical_method("gcn"), "GCN");
        assert_eq!(canonical_method(" random "), "Random");
        assert_eq!(canonical_method("a3C"), "A3C");
        assert_eq!(canonical_method("GCN full"), "GCN full");
    }

    #[test]
    fn one_report_is_laid_out_in_its_room_column_and_method_rows() {
        use crate::eval::SettingResult;
        use sim::catalog::names;
        use sim::metrics::EpisodeRecord;
        let settings = EvalSetting::PAPER
            .iter()
            .enumerate()
            .map(|(index, &setting)| {
                // Setting k: k + 1 of 4 episodes succeed in twice the shortest path.
                let records = (0..4)
                    .map(|i| EpisodeRecord {
                        success: i <= index,
                        actions: 8,
                        shortest: 4,
                        target: names::Towel,
                        scene_index: 26,
                    })
                    .collect();
                SettingResult::from_records(setting, records)
            })
            .collect();
        let report = EvalReport {
            room: RoomType::Bathroom,
            method: "GCN".into(),
            seed: Some(2),
            with_stop: true,
            frames_trained: Some(100),
            eval_seed: 1,
            action_seed: 1,
            world_seed: 1,
            scene_files: None,
            settings,
            provenance: None,
        };
        let (plain, markdown) = report_tables(&report, None);
        assert!(plain.starts_with("Table 1"), "{plain}");
        assert!(
            markdown.contains("| Setting | Method | Bathroom |\n"),
            "{markdown}"
        );
        assert!(
            !markdown.contains("Kitchen") && !markdown.contains("Random"),
            "{markdown}"
        );
        let rows: Vec<&str> = markdown.lines().filter(|l| l.contains("| GCN |")).collect();
        assert_eq!(
            rows,
            vec![
                "| Seen scenes, known objects | GCN | 12.5 ± 0.0 / 25.0 ± 0.0 (n=1) |",
                "| Seen scenes, novel objects | GCN | 25.0 ± 0.0 / 50.0 ± 0.0 (n=1) |",
                "| Unseen scenes, known objects | GCN | 37.5 ± 0.0 / 75.0 ± 0.0 (n=1) |",
                "| Unseen scenes, novel objects | GCN | 50.0 ± 0.0 / 100.0 ± 0.0 (n=1) |",
            ]
        );
    }

    #[test]
    fn cells_mark_seed_counts_other_than_three() {
        let stats = |mean, std, n| MeanStd { mean, std, n };
        let three = TableCell {
            spl: stats(38.46, 1.23, 3),
            success_rate: stats(51.0, 2.0, 3),
        };
        assert_eq!(format_cell(&three), "38.5 ± 1.2 / 51.0 ± 2.0");
        let one = TableCell {
            spl: stats(2.4, 0.0, 1),
            success_rate: stats(3.5, 0.0, 1),
        };
        assert_eq!(format_cell(&one), "2.4 ± 0.0 / 3.5 ± 0.0 (n=1)");
    }
}
