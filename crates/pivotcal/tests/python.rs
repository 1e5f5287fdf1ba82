//! The Python package's test suite, run from `cargo test`: builds the wheel of
//! `crates/pivotcal-py` with maturin, installs it into a temporary virtual environment
//! (which sees the system's numpy, pytest and scikit-surgerycalibration), and runs
//! pytest on `crates/pivotcal-py/tests` with `PIVOTCAL_BIN` set to this package's
//! binary, so that the package's output is compared with the command's.
//!
//! Without Python, maturin, numpy or pytest the test prints a notice and passes
//! locally; under `CI=true` it fails (`.ci/setup-python.sh` installs them).

mod common;

use common::run_bounded;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

/// True when the test should return: a notice on the terminal locally, a failure on CI.
fn missing(what: &str) -> bool {
    common::peer_missing_with(what, ".ci/setup-python.sh")
}

fn python() -> String {
    std::env::var("PYTHON").unwrap_or_else(|_| "python3".to_string())
}

fn succeeds(cmd: &mut Command) -> bool {
    let mut c = Command::new(cmd.get_program());
    c.args(cmd.get_args());
    common::succeeds_within(c, Duration::from_secs(120))
}

/// The maturin command: the executable, or the module of the Python that has it.
fn maturin() -> Option<Command> {
    if succeeds(Command::new("maturin").arg("--version")) {
        return Some(Command::new("maturin"));
    }
    if succeeds(Command::new(python()).args(["-m", "maturin", "--version"])) {
        let mut c = Command::new(python());
        c.args(["-m", "maturin"]);
        return Some(c);
    }
    None
}

fn show(what: &str, out: &Output) -> String {
    format!(
        "{what}: exit {:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn venv_python(venv: &Path) -> PathBuf {
    venv.join("bin").join("python")
}

#[test]
fn python_package_pytest_suite() {
    let py = python();
    if !succeeds(Command::new(&py).arg("--version")) && missing(&format!("no {py}")) {
        return;
    }
    if !succeeds(Command::new(&py).args(["-c", "import numpy, pytest, venv"]))
        && missing("numpy or pytest is not installed")
    {
        return;
    }
    let Some(mut maturin) = maturin() else {
        missing("maturin is not installed");
        return;
    };
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../pivotcal-py");
    let tmp = tempfile::tempdir().unwrap();
    let venv = tmp.path().join("venv");
    let wheels = tmp.path().join("wheels");

    let mut mk = Command::new(&py);
    mk.args(["-m", "venv", "--system-site-packages"]).arg(&venv);
    let out = run_bounded(mk, Duration::from_secs(300));
    assert!(out.status.success(), "{}", show("python3 -m venv", &out));

    // The build shares the workspace's target directory (CARGO_TARGET_DIR or target/).
    maturin
        .arg("build")
        .arg("--manifest-path")
        .arg(crate_dir.join("Cargo.toml"))
        .arg("--interpreter")
        .arg(venv_python(&venv))
        .arg("--out")
        .arg(&wheels);
    let out = run_bounded(maturin, Duration::from_secs(1500));
    assert!(out.status.success(), "{}", show("maturin build", &out));
    let wheel = std::fs::read_dir(&wheels)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "whl"))
        .expect("maturin wrote a wheel");

    let mut pip = Command::new(venv_python(&venv));
    pip.args([
        "-m",
        "pip",
        "install",
        "--quiet",
        "--disable-pip-version-check",
        "--no-deps",
        "--no-index",
        "--force-reinstall",
    ])
    .arg(&wheel);
    let out = run_bounded(pip, Duration::from_secs(300));
    assert!(out.status.success(), "{}", show("pip install", &out));

    // Run from the temporary directory so that the installed package is the one imported.
    let mut pytest = Command::new(venv_python(&venv));
    pytest
        .args(["-m", "pytest", "-p", "no:cacheprovider", "-q", "-rs"])
        .arg(crate_dir.join("tests"))
        .current_dir(tmp.path())
        .env("PIVOTCAL_BIN", env!("CARGO_BIN_EXE_pivotcal"));
    let out = run_bounded(pytest, Duration::from_secs(1200));
    // pytest exits 5 when it collected no test: a failure here too.
    assert!(out.status.success(), "{}", show("pytest", &out));
    let text = String::from_utf8_lossy(&out.stdout);
    eprintln!("{text}");
    assert!(text.contains(" passed"), "{}", show("pytest", &out));
}
