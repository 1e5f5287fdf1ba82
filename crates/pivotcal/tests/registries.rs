//! The lists kept outside the code agree with the code's registries: the estimators and
//! outlier handlings ([`Method::ALL`], [`Robust::ALL`]), the recording formats
//! ([`Format::ALL`]), the live protocols ([`pivotcal_live::protocols`]) and the fuzz
//! targets of the readers and decoders. Adding an entry to a registry makes this test
//! say which schema enum, doc line or fuzz file is still missing, and where.

use pivotcal_engine::{Method, Robust};
use pivotcal_io::Format;
use pivotcal_live::SourceSpec;
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn read(path: &str) -> String {
    let p = repo().join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The lines of `doc` from the heading `heading` to the next heading of its level or
/// above.
fn section(doc: &str, heading: &str) -> String {
    let level = heading.bytes().take_while(|&b| b == b'#').count();
    let mut lines = doc.lines().skip_while(|l| l.trim_end() != heading);
    assert!(lines.next().is_some(), "no heading {heading:?}");
    lines
        .take_while(|l| {
            let hashes = l.bytes().take_while(|&b| b == b'#').count();
            !(hashes > 0 && hashes <= level && l.as_bytes().get(hashes) == Some(&b' '))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The first cells of a Markdown table's body rows in `text`, without backticks.
fn first_cells(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.split('|')
                .nth(1)
                .unwrap_or("")
                .trim()
                .trim_matches('`')
                .to_string()
        })
        .collect()
}

/// Failures collected, so that one run lists everything missing.
#[derive(Default)]
struct Missing(Vec<String>);

impl Missing {
    fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            self.0.push(what());
        }
    }

    fn assert_none(self) {
        assert!(
            self.0.is_empty(),
            "out of step with the registries:\n- {}",
            self.0.join("\n- ")
        );
    }
}

fn schema_enum(key: &str) -> Vec<String> {
    let schema: Value = serde_json::from_str(&read("docs/calibration.schema.json")).unwrap();
    schema["properties"][key]["enum"]
        .as_array()
        .unwrap_or_else(|| panic!("docs/calibration.schema.json: properties.{key}.enum"))
        .iter()
        .map(|v| v.as_str().unwrap().to_string())
        .collect()
}

/// The schema's `method` enum is every method a result can name (the choosable ones,
/// then `multi-pivot`), `robust` every outlier handling, in the registries' order.
#[test]
fn schema_enums_are_the_registries() {
    let mut methods: Vec<&str> = Method::ALL.iter().map(Method::name).collect();
    methods.push(Method::MultiPivot.name());
    let robust: Vec<&str> = Robust::ALL.iter().map(Robust::name).collect();
    let mut m = Missing::default();
    for (key, names) in [("method", methods), ("robust", robust)] {
        let listed = schema_enum(key);
        m.check(listed == names, || {
            format!("docs/calibration.schema.json: properties.{key}.enum is {listed:?}; make it {names:?}")
        });
    }
    m.assert_none();
}

/// docs/conventions.md's rows of `method` and `robust` name every choice, and
/// docs/methods.md's section on the methods says each one.
#[test]
fn docs_name_every_method_and_outlier_handling() {
    let conventions = read("docs/conventions.md");
    let row = |key: &str| {
        conventions
            .lines()
            .find(|l| l.starts_with(&format!("| `{key}` |")))
            .unwrap_or_else(|| panic!("docs/conventions.md: no row | `{key}` |"))
            .to_string()
    };
    let guide_methods = section(&read("docs/methods.md"), "## Methods");
    let mut m = Missing::default();
    let methods = Method::ALL.iter().map(Method::name);
    let robust = Robust::ALL.iter().map(Robust::name);
    for (key, names) in [
        ("method", methods.collect::<Vec<_>>()),
        ("robust", robust.collect()),
    ] {
        let row = row(key);
        for name in names {
            m.check(row.contains(&format!("`{name}`")), || {
                format!(
                    "docs/conventions.md: the row of `{key}` does not name `{name}`; add it there"
                )
            });
            m.check(
                guide_methods.contains(&format!("`{name}`"))
                    || guide_methods.contains(&format!("`--{key} {name}`")),
                || format!("docs/methods.md, ## Methods: `--{key} {name}` is not described; add a sentence on it"),
            );
        }
    }
    m.assert_none();
}

/// docs/formats.md's table of input formats has one row per format, in the registry's
/// order (the order of `--help`).
#[test]
fn formats_table_is_the_registry() {
    let table = first_cells(&section(&read("docs/formats.md"), "## Input formats"));
    let names: Vec<String> = Format::ALL.iter().map(|f| f.name().to_string()).collect();
    let mut m = Missing::default();
    for f in &names {
        m.check(table.contains(f), || {
            format!("docs/formats.md, ## Input formats: no row for `{f}`; add | `{f}` | what it reads | units |")
        });
    }
    for t in &table {
        m.check(names.contains(t), || {
            format!("docs/formats.md, ## Input formats: `{t}` is no format of pivotcal_io::Format::ALL; remove its row")
        });
    }
    if m.0.is_empty() && table != names {
        m.0.push(format!(
            "docs/formats.md, ## Input formats: rows {table:?}; order them as Format::ALL: {names:?}"
        ));
    }
    m.assert_none();
}

/// Every live protocol's schemes have their row in docs/formats.md's table of live
/// sources and are shown in docs/commands.md's live examples, and the examples the
/// protocol gives for messages parse as sources of that protocol.
#[test]
fn guides_name_every_live_scheme() {
    let sources = first_cells(&section(&read("docs/formats.md"), "## Live sources"));
    let live = section(&read("docs/commands.md"), "## Live");
    let mut m = Missing::default();
    for p in pivotcal_live::protocols() {
        for scheme in p.schemes() {
            let url = format!("{scheme}://");
            m.check(sources.contains(&url), || {
                format!("docs/formats.md, ## Live sources: no row for `{url}` ({}); add | `{url}` | its syntax | what |", p.name())
            });
            m.check(live.contains(&url), || {
                format!("docs/commands.md, ## Live: the {} scheme `{url}` is not shown; add it to the live examples", p.name())
            });
        }
        for e in p.examples() {
            match e.parse::<SourceSpec>() {
                Ok(s) => m.check(s.protocol() == p.name(), || {
                    format!("{e:?} parses as {}, not {}", s.protocol(), p.name())
                }),
                Err(err) => m.check(false, || format!("the {} example {e:?}: {err}", p.name())),
            }
        }
        m.check(
            p.syntax().starts_with(&format!("{}://", p.schemes()[0])),
            || {
                format!(
                    "the {} syntax {:?} does not start with its scheme",
                    p.name(),
                    p.syntax()
                )
            },
        );
    }
    m.assert_none();
}

/// The fuzz targets of the readers (`pivotcal_io::fuzzing::TARGETS`) and of the live
/// decoders (`pivotcal_live::fuzzing::TARGETS`).
fn fuzz_targets() -> Vec<&'static str> {
    pivotcal_io::fuzzing::TARGETS
        .iter()
        .chain(pivotcal_live::fuzzing::TARGETS)
        .map(|(n, _)| *n)
        .collect()
}

/// Every format and every protocol has a fuzz target; every target has its file in
/// `fuzz/fuzz_targets/`, its `[[bin]]` in `fuzz/Cargo.toml`, its corpus, its row in
/// docs/fuzzing.md and its place in `fuzz/run.sh`; and every file in
/// `fuzz/fuzz_targets/` is a target of the libraries.
#[test]
fn every_fuzz_target_is_wired_and_documented() {
    let targets = fuzz_targets();
    let cargo = read("fuzz/Cargo.toml");
    let run = read("fuzz/run.sh");
    let fuzzing = section(&read("docs/fuzzing.md"), "## The targets");
    let documented: BTreeSet<String> = first_cells(&fuzzing)
        .iter()
        .flat_map(|c| c.split(',').map(|t| t.trim().trim_matches('`').to_string()))
        .collect();
    let mut m = Missing::default();
    let covers = |prefix: &str| {
        targets
            .iter()
            .any(|t| *t == prefix || t.starts_with(&format!("{prefix}_")))
    };
    for f in Format::ALL {
        let prefix = f.name().replace('-', "_");
        m.check(covers(&prefix), || {
            format!("format `{f}` has no fuzz target: add (\"{prefix}\", ...) to pivotcal_io::fuzzing::TARGETS and its files under fuzz/")
        });
    }
    for p in pivotcal_live::protocols() {
        let prefix = p.schemes()[0].replace('+', "_");
        m.check(covers(&prefix), || {
            format!("protocol {} has no fuzz target: add (\"{prefix}_...\", ...) to pivotcal_live::fuzzing::TARGETS and its files under fuzz/", p.name())
        });
    }
    for t in &targets {
        let file = format!("fuzz/fuzz_targets/{t}.rs");
        let body = std::fs::read_to_string(repo().join(&file)).unwrap_or_default();
        m.check(body.contains(&format!("target(\"{t}\")")), || {
            format!("{file}: missing, or does not call fuzzing::target(\"{t}\"); copy fuzz/fuzz_targets/table.rs")
        });
        m.check(
            cargo.contains(&format!("name = \"{t}\"\npath = \"fuzz_targets/{t}.rs\"")),
            || format!("fuzz/Cargo.toml: no [[bin]] name = \"{t}\" path = \"fuzz_targets/{t}.rs\""),
        );
        m.check(repo().join("fuzz/corpus").join(t).is_dir(), || {
            format!("fuzz/corpus/{t}/: missing; seed it (fuzz/examples/seeds.rs)")
        });
        m.check(documented.contains(*t), || {
            format!("docs/fuzzing.md, ## The targets: no row for `{t}`")
        });
        m.check(
            run.contains(&format!(" {t}:")) || run.contains(&format!("({t}:")),
            || format!("fuzz/run.sh: `{t}:SECONDS` is not in the default list"),
        );
    }
    let dir = repo().join("fuzz/fuzz_targets");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        let stem = name.trim_end_matches(".rs");
        m.check(targets.contains(&stem), || {
            format!("fuzz/fuzz_targets/{name} is no target of pivotcal_io::fuzzing or pivotcal_live::fuzzing")
        });
    }
    m.assert_none();
}

/// The Python package lists what the engine and the readers list (it takes them from
/// them): its documented names are the registries' own.
#[test]
fn python_docstrings_point_at_the_registries() {
    let py = read("crates/pivotcal-py/python/pivotcal/__init__.py");
    let mut m = Missing::default();
    for key in ["METHODS", "ROBUST", "FORMATS"] {
        m.check(py.contains(&format!("``{key}``")), || {
            format!(
                "crates/pivotcal-py/python/pivotcal/__init__.py: no docstring refers to ``{key}``"
            )
        });
    }
    for name in Method::ALL.iter().map(Method::name).skip(1) {
        m.check(!py.contains(&format!("``\"{name}\"``")), || {
            format!("crates/pivotcal-py/python/pivotcal/__init__.py lists the method ``\"{name}\"`` by hand; refer to ``METHODS``")
        });
    }
    m.assert_none();
}

fn help(sub: &str) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pivotcal"))
        .args([sub, "--help"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{sub} --help");
    String::from_utf8(out.stdout).unwrap()
}

/// The help of every subcommand that takes a live source shows how each registered
/// protocol's sources are written, and `calibrate --help` lists every estimator and
/// outlier handling with its line.
#[test]
fn help_lists_every_registered_choice() {
    let mut m = Missing::default();
    for sub in ["calibrate", "digitize", "record"] {
        let text = help(sub).split_whitespace().collect::<Vec<_>>().join(" ");
        for p in pivotcal_live::protocols() {
            m.check(text.contains(p.syntax()), || {
                format!("{sub} --help does not show {:?}", p.syntax())
            });
        }
    }
    let text = help("calibrate");
    for (name, summary) in Method::ALL
        .iter()
        .map(|c| (c.name(), c.summary()))
        .chain(Robust::ALL.iter().map(|c| (c.name(), c.summary())))
    {
        m.check(
            text.lines()
                .any(|l| l.trim_start().starts_with(&format!("- {name}:")) && l.contains(summary)),
            || format!("calibrate --help has no line `- {name}: {summary}`"),
        );
    }
    m.assert_none();
}
