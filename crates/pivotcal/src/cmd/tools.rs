//! Files that hold several tools: which one to calibrate when none is named (the only
//! one that turns), and which ones `--tool all` calibrates (each that turns). A tool
//! that stands still (a reference, a phantom, a second stylus on the table) cannot be
//! pivot-calibrated, so turning is what tells the tool being calibrated.

use crate::error::{CliError, CliResult};
use crate::input::InputArgs;
use pivotcal_engine::{turning, FileSource, Turning};
use pivotcal_io::{ReadError, ToolName};
use std::path::Path;

/// Whether `--tool` asks for every tool that turns.
pub fn is_all(tool: Option<&str>) -> bool {
    tool.is_some_and(|t| t.eq_ignore_ascii_case("all"))
}

/// One tool of the file and how it moved.
struct Surveyed {
    name: ToolName,
    turning: Result<Turning, String>,
}

impl Surveyed {
    fn turns(&self) -> bool {
        self.turning.as_ref().is_ok_and(Turning::turns)
    }

    /// What the tool does, in words.
    fn what(&self) -> String {
        match &self.turning {
            Ok(t) if t.poses < 3 => format!("has {} usable pose(s)", t.poses),
            Ok(t) if t.turns() => format!(
                "turns (a median {:.1} deg from its mean orientation over {} poses)",
                t.median_deg, t.poses
            ),
            Ok(t) => format!(
                "stands still (a median {:.2} deg from its mean orientation over {} poses)",
                t.median_deg, t.poses
            ),
            Err(e) => format!("cannot be read ({e})"),
        }
    }
}

/// Reads each tool of `names` on its own, in the tracker's frame (a reference that
/// moves would make a tool fixed in the scene look as if it turned).
fn survey(input: &str, read: &InputArgs, names: Vec<ToolName>) -> Vec<Surveyed> {
    names
        .into_iter()
        .map(|name| {
            let mut opts = read.read_options();
            opts.tool = Some(name.name.clone());
            opts.reference = None;
            let turning = FileSource::open(input, &opts)
                .and_then(|s| turning(&s))
                .map_err(|e| CliError::from(e).message);
            Surveyed { name, turning }
        })
        .collect()
}

/// Every tool and what it does, for an error.
fn listing(tools: &[Surveyed]) -> String {
    tools
        .iter()
        .map(|t| format!("{}: {}", t.name, t.what()))
        .collect::<Vec<_>>()
        .join("; ")
}

/// The tool to calibrate in a file whose tools are `tools` (none named): the only one
/// that turns, said on stderr with why; otherwise an error listing each tool and what
/// it does.
pub fn choose_one(input: &str, read: &InputArgs, tools: Vec<ToolName>) -> CliResult<String> {
    if input == "-" {
        return Err(CliError::input(format!(
            "-: the input has several tools and none was chosen: {}; name one with --tool NAME (or give the file's path instead of stdin, to calibrate the one that turns)",
            tools.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ")
        )));
    }
    let surveyed = survey(input, read, tools);
    let turning: Vec<&Surveyed> = surveyed.iter().filter(|t| t.turns()).collect();
    if let [one] = turning.as_slice() {
        let others: Vec<String> = surveyed
            .iter()
            .filter(|t| !t.turns())
            .map(|t| format!("{} {}", t.name.name, t.what()))
            .collect();
        eprintln!(
            "pivotcal: tool {}: the only one that moves ({}); {}",
            one.name,
            one.what()
                .trim_start_matches("turns ")
                .trim_matches(['(', ')']),
            others.join(", ")
        );
        return Ok(one.name.name.clone());
    }
    let why = if turning.is_empty() {
        "none of them turns, so none can be pivot-calibrated (record the tool while it pivots in its divot)"
    } else {
        "several turn"
    };
    Err(CliError::input(format!(
        "{input}: the file has several tools and none was chosen, and {why}: {}; name one with --tool NAME{}",
        listing(&surveyed),
        if turning.is_empty() { "" } else { ", or --tool all to calibrate each that turns" }
    )))
}

/// The tools `--tool all` calibrates: each of the file's tools that turns, except the
/// reference. Empty when the format holds one tool (it is calibrated as it is).
pub fn all_tools(input: &str, read: &InputArgs) -> CliResult<Vec<String>> {
    if input == "-" {
        return Err(CliError::input(
            "--tool all reads the file once per tool: give the file's path, not stdin",
        ));
    }
    let mut opts = read.read_options();
    opts.tool = None;
    let mut names = pivotcal_io::list_tools(input, &opts).map_err(CliError::from)?;
    if let Some(reference) = &read.reference {
        names.retain(|n| !is_reference(input, read, &n.name, reference));
    }
    if names.len() <= 1 {
        return Ok(names.into_iter().map(|n| n.name).collect());
    }
    let surveyed = survey(input, read, names);
    let (turning, still): (Vec<&Surveyed>, Vec<&Surveyed>) =
        surveyed.iter().partition(|t| t.turns());
    if turning.is_empty() {
        return Err(CliError::input(format!(
            "{input}: --tool all: none of the tools turns, so none can be pivot-calibrated: {}",
            listing(&surveyed)
        )));
    }
    let list = |ts: &[&Surveyed]| {
        ts.iter()
            .map(|t| t.name.name.clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rest = if still.is_empty() {
        String::new()
    } else {
        format!("; not {} ({})", list(&still), {
            still
                .iter()
                .map(|t| t.what())
                .collect::<Vec<_>>()
                .join("; ")
        })
    };
    eprintln!(
        "pivotcal: --tool all: calibrating {}, each on its own (they turn){rest}",
        list(&turning)
    );
    Ok(turning.iter().map(|t| t.name.name.clone()).collect())
}

/// Whether the file's tool `name` is the one `--reference` names.
fn is_reference(input: &str, read: &InputArgs, name: &str, reference: &str) -> bool {
    let mut opts = read.read_options();
    opts.tool = Some(name.to_string());
    opts.reference = Some(reference.to_string());
    matches!(
        FileSource::open(input, &opts),
        Err(pivotcal_engine::Error::Read(
            ReadError::SameToolAndReference { .. }
        ))
    )
}

/// The file of one tool among several: `path` with the tool's name (letters, digits,
/// `-` and `_`; anything else as `_`) before the extension: `cal.json` for the tool
/// `Port 2` is `cal.Port_2.json`.
pub fn per_tool(path: &str, tool: &str) -> String {
    let safe: String = tool
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let p = Path::new(path);
    match (p.file_stem(), p.extension()) {
        (Some(stem), Some(ext)) => p
            .with_file_name(format!(
                "{}.{safe}.{}",
                stem.to_string_lossy(),
                ext.to_string_lossy()
            ))
            .to_string_lossy()
            .into_owned(),
        _ => format!("{path}.{safe}"),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn per_tool_names_put_the_tool_before_the_extension() {
        assert_eq!(super::per_tool("cal.json", "Port 2"), "cal.Port_2.json");
        assert_eq!(
            super::per_tool("out/StylusTip.xml", "Stylus"),
            "out/StylusTip.Stylus.xml"
        );
        assert_eq!(super::per_tool("cal", "a:b"), "cal.a_b");
    }
}
