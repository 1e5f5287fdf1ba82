//! Input options shared by every subcommand that reads a recording.

use crate::error::{CliError, CliResult};
use pivotcal_io::{Format, ReadOptions};

/// How to read the input recording.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct InputArgs {
    /// Force the input format instead of detecting it: table, matrix-dir, plus, ndi,
    /// motive, ros, jsonl.
    #[arg(long, value_name = "FORMAT")]
    pub format: Option<String>,
    /// Name the columns of a file (acts as its header), e.g. x,y,z,qx,qy,qz,qw.
    #[arg(long, value_name = "NAMES", value_delimiter = ',')]
    pub columns: Option<Vec<String>>,
    /// Pick one tool in a file holding several (name, port handle or tool info).
    #[arg(long, value_name = "NAME")]
    pub tool: Option<String>,
    /// A second tool in the same file that carries the divot (a phantom's or patient's
    /// reference): work in its frame, frame by frame `inverse(Reference) * Tool`.
    #[arg(long, value_name = "NAME")]
    pub reference: Option<String>,
}

impl InputArgs {
    /// The reader options.
    pub fn read_options(&self) -> CliResult<ReadOptions> {
        let format = match &self.format {
            None => None,
            Some(s) => Some(
                s.parse::<Format>()
                    .map_err(|e| CliError::input(format!("--format {s}: {e}")))?,
            ),
        };
        Ok(ReadOptions {
            format,
            columns: self.columns.clone(),
            tool: self.tool.clone(),
            reference: self.reference.clone(),
        })
    }
}
