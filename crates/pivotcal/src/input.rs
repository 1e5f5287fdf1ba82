//! Input options shared by every subcommand that reads a recording.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use pivotcal_io::{Format, ReadOptions};

/// How to read the input recording.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct InputArgs {
    /// Force the input format instead of detecting it.
    #[arg(long, value_name = "FORMAT", ignore_case = true, value_parser = format_parser())]
    pub format: Option<Format>,
    /// Name the columns of a file (acts as its header), e.g. x,y,z,qx,qy,qz,qw.
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Pick one tool in a file holding several (name, port handle or tool info).
    /// `calibrate --tool all` calibrates each tool that turns, one result each; without
    /// --tool, calibrate takes the only tool that turns (and names it on stderr).
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
    /// A second tool in the same file that carries the divot (a phantom's or patient's
    /// reference): work in its frame, frame by frame `inverse(Reference) * Tool`.
    #[arg(long, value_name = "NAME")]
    pub reference: Option<String>,
    /// The MATLAB variable holding the poses, in a MAT-file with several.
    #[arg(long, value_name = "NAME")]
    pub variable: Option<String>,
    /// The poses are stored the other way round (TrackerToTool, a common export
    /// mistake): invert every pose as it is read (live poses too).
    #[arg(long)]
    pub invert: bool,
}

/// `--format` values: the names of the reader's formats (aliases accepted, not listed),
/// each with its description for `--help`.
fn format_parser() -> impl TypedValueParser<Value = Format> {
    let values = Format::ALL.iter().map(|f| {
        PossibleValue::new(f.name())
            .help(f.description())
            .aliases(f.aliases().iter().copied())
    });
    PossibleValuesParser::new(values).try_map(|name| name.parse::<Format>())
}

impl InputArgs {
    /// The reader options.
    pub fn read_options(&self) -> ReadOptions {
        ReadOptions {
            format: self.format,
            columns: self.columns.clone(),
            tool: self.tool.clone(),
            reference: self.reference.clone(),
            variable: self.variable.clone(),
            invert: self.invert,
        }
    }
}
