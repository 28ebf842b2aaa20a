//! The command-line vocabulary several commands share (`train`, `eval`, `model-info`,
//! `eval-oracle`, ...): value parsers and the world a pair of flags names. Commands
//! outside `train` read these from here, never from `train::flags`.

use learning::loss::ReturnMode;
use learning::model::ModelKind;
use sim::world::{WorldConfig, WorldVersion};

/// Parses `--model`: one of [`ModelKind::slug`], with each kind's description in
/// `--help` (the registry of `learning::model` is the one list of models).
pub fn model_parser() -> impl clap::builder::TypedValueParser<Value = ModelKind> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        ModelKind::ALL.map(|kind| PossibleValue::new(kind.slug()).help(kind.description())),
    )
    .try_map(|text| text.parse::<ModelKind>())
}

/// Parses `--returns`: one of [`ReturnMode::slug`], each mode's description in `--help`.
pub fn return_mode_parser() -> impl clap::builder::TypedValueParser<Value = ReturnMode> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(
        ReturnMode::ALL.map(|mode| PossibleValue::new(mode.slug()).help(mode.description())),
    )
    .try_map(|text| text.parse::<ReturnMode>())
}

/// The world of `--world VERSION` or, when given, of `--world-file FILE`.
pub fn world_config(
    version: WorldVersion,
    file: Option<&std::path::Path>,
    world_seed: u64,
) -> Result<WorldConfig, String> {
    match file {
        Some(path) => WorldConfig::load(path).map_err(|e| e.to_string()),
        None => Ok(WorldConfig::of_version(version, world_seed)),
    }
}
