//! Choosing the tool (and the reference) among those a file holds, the same way for
//! every format: each format's header implements [`Tools`] (what the file holds and how
//! a name given by the caller matches one of them), and [`choose`] applies
//! [`ReadOptions::tool`] and [`ReadOptions::reference`] and gives the errors.

use crate::record::ToolName;
use crate::{ReadError, ReadOptions, ToolRole};

/// One tool of a file, as its format found it.
pub(crate) struct Candidate {
    pub tool: ToolName,
    /// Without a named tool, the single candidate of the best (lowest) rank left after
    /// the reference is chosen.
    pub rank: u8,
}

impl Candidate {
    /// Candidates of equal rank, without details.
    pub(crate) fn equal<S: Into<String>>(names: impl IntoIterator<Item = S>) -> Vec<Candidate> {
        names
            .into_iter()
            .map(|n| Candidate {
                tool: ToolName::new(n, None),
                rank: 0,
            })
            .collect()
    }
}

/// How a name given by the caller fails to match a candidate.
pub(crate) enum NoMatch {
    /// No candidate has the name.
    Absent,
    /// The name is in the file, but not a complete pose (the words say what is missing).
    Incomplete(String),
}

/// The chosen tool and reference, as indices into the candidates.
pub(crate) struct Choice {
    pub tool: usize,
    pub reference: Option<usize>,
}

/// The tools that a format found in a file's header, and how a name given by the
/// caller matches one of them (by the format's own rules: case, aliases, port numbers).
pub(crate) trait Tools {
    /// The tools, in the order that [`Self::find`] counts them.
    fn candidates(&self) -> Vec<Candidate>;

    /// The index of the tool that `name` names.
    fn find(&self, name: &str) -> Result<usize, NoMatch>;

    /// The line that names the tools, for messages, where there is one.
    fn line(&self) -> Option<usize>;

    /// The tools as the caller names them.
    fn names(&self) -> Vec<ToolName> {
        self.candidates().into_iter().map(|c| c.tool).collect()
    }

    /// Chooses the tool and reference as `opts` asks (see [`choose`]).
    fn choose(&self, file: &str, opts: &ReadOptions) -> Result<Choice, ReadError> {
        choose(file, self.line(), &self.candidates(), opts, |n| {
            self.find(n)
        })
    }
}

/// Chooses the tool and the reference among `candidates`; `find` matches a name given
/// by the caller. With no tool named, the tool is the single candidate of the best rank
/// left once the reference is taken. Errors name `file` and `line`.
fn choose(
    file: &str,
    line: Option<usize>,
    candidates: &[Candidate],
    opts: &ReadOptions,
    find: impl Fn(&str) -> Result<usize, NoMatch>,
) -> Result<Choice, ReadError> {
    let file = || file.to_string();
    let lookup = |wanted: &str, role: ToolRole| {
        find(wanted).map_err(|m| match m {
            NoMatch::Absent => ReadError::ToolNotFound {
                file: file(),
                line,
                role,
                wanted: wanted.to_string(),
                present: candidates.iter().map(|c| c.tool.clone()).collect(),
            },
            NoMatch::Incomplete(problem) => ReadError::IncompleteTool {
                file: file(),
                line,
                role,
                wanted: wanted.to_string(),
                problem,
            },
        })
    };
    let reference = opts
        .reference
        .as_deref()
        .map(|r| lookup(r, ToolRole::Reference))
        .transpose()?;
    let tool = match opts.tool.as_deref() {
        Some(t) => lookup(t, ToolRole::Tool)?,
        None => {
            let rest: Vec<usize> = (0..candidates.len())
                .filter(|&i| Some(i) != reference)
                .collect();
            let best = rest.iter().map(|&i| candidates[i].rank).min();
            let top: Vec<usize> = rest
                .into_iter()
                .filter(|&i| Some(candidates[i].rank) == best)
                .collect();
            match (top.as_slice(), reference) {
                ([one], _) => *one,
                ([], Some(r)) => {
                    return Err(ReadError::OnlyReference {
                        file: file(),
                        line,
                        reference: candidates[r].tool.name.clone(),
                    })
                }
                _ => {
                    return Err(ReadError::SeveralTools {
                        file: file(),
                        line,
                        tools: top.iter().map(|&i| candidates[i].tool.clone()).collect(),
                    })
                }
            }
        }
    };
    if reference == Some(tool) {
        return Err(ReadError::SameToolAndReference {
            file: file(),
            line,
            tool: candidates[tool].tool.name.clone(),
        });
    }
    Ok(Choice { tool, reference })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ranked(names: &[(&str, u8)]) -> Vec<Candidate> {
        names
            .iter()
            .map(|&(n, rank)| Candidate {
                tool: ToolName::new(n, None),
                rank,
            })
            .collect()
    }

    fn run(
        c: &[Candidate],
        tool: Option<&str>,
        reference: Option<&str>,
    ) -> Result<(usize, Option<usize>), ReadError> {
        let opts = ReadOptions {
            tool: tool.map(str::to_string),
            reference: reference.map(str::to_string),
            ..ReadOptions::default()
        };
        choose("f", Some(1), c, &opts, |w| {
            c.iter()
                .position(|x| x.tool.name.eq_ignore_ascii_case(w))
                .ok_or(NoMatch::Absent)
        })
        .map(|ch| (ch.tool, ch.reference))
    }

    #[test]
    fn the_best_rank_decides_and_the_reference_is_left_out() {
        let c = ranked(&[("a", 1), ("b", 1), ("", 0)]);
        assert_eq!(run(&c, None, None).unwrap(), (2, None));
        let c = ranked(&[("a", 1), ("b", 1)]);
        match run(&c, None, None).unwrap_err() {
            ReadError::SeveralTools { tools, line, .. } => {
                assert_eq!(line, Some(1));
                assert_eq!(
                    tools,
                    vec![ToolName::new("a", None), ToolName::new("b", None)]
                );
            }
            e => panic!("{e:?}"),
        }
        assert_eq!(run(&c, None, Some("B")).unwrap(), (0, Some(1)));
        assert_eq!(run(&c, Some("b"), Some("a")).unwrap(), (1, Some(0)));
        let one = ranked(&[("a", 0)]);
        assert!(matches!(
            run(&one, None, Some("a")),
            Err(ReadError::OnlyReference { reference, .. }) if reference == "a"
        ));
        assert!(matches!(
            run(&c, Some("a"), Some("a")),
            Err(ReadError::SameToolAndReference { tool, .. }) if tool == "a"
        ));
        match run(&c, Some("z"), None).unwrap_err() {
            ReadError::ToolNotFound {
                role,
                wanted,
                present,
                ..
            } => {
                assert_eq!(
                    (role, wanted.as_str(), present.len()),
                    (ToolRole::Tool, "z", 2)
                );
            }
            e => panic!("{e:?}"),
        }
        assert!(matches!(
            run(&c, None, Some("z")),
            Err(ReadError::ToolNotFound {
                role: ToolRole::Reference,
                ..
            })
        ));
    }
}
