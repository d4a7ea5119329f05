//! Theory models on the command line, from the analysis' one registry ([`ModelKind::ALL`],
//! [`ModelKind::FITTED`]): their names are the values, their descriptions the help.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use kappa_analysis::ModelKind;

fn parser(models: &'static [ModelKind]) -> impl TypedValueParser<Value = ModelKind> {
    PossibleValuesParser::new(models.iter().map(|m| PossibleValue::new(m.name()).help(m.description())))
        .map(|name| name.parse::<ModelKind>().expect("a name of the registry parses"))
}

/// Any model (`kappa theory --model`).
pub fn any_model() -> impl TypedValueParser<Value = ModelKind> {
    parser(&ModelKind::ALL)
}

/// A model tasks fit (`kappa fit --model`, `kappa analyze --model`).
pub fn fitted_model() -> impl TypedValueParser<Value = ModelKind> {
    parser(&ModelKind::FITTED)
}
