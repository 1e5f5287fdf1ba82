//! Tilt and spin reported apart, through the binary: simulated recordings of a known cone
//! and spin against the closed forms of a uniform cone and a uniform spin.

mod common;

use common::{ok, ok_json, run, s, simulate};

// --------------------------------------------------------------------- tilt, spin

/// `acos(mean cos)` of a tilt uniform over the solid angle of a cone of half-angle
/// `cone`: the mean cosine is `(1 + cos cone) / 2`.
fn tilt_of_filled_cone(cone_deg: f64) -> f64 {
    ((1.0 + cone_deg.to_radians().cos()) / 2.0)
        .acos()
        .to_degrees()
}

/// `acos(sin s / s)` for a spin uniform within `+-s` (90 for a spin all the way round).
fn spin_of_uniform(s_deg: f64) -> f64 {
    if s_deg >= 180.0 {
        return 90.0;
    }
    let s = s_deg.to_radians();
    (s.sin() / s).acos().to_degrees()
}

#[test]
fn tilt_and_spin_are_reported_apart() {
    let dir = tempfile::tempdir().unwrap();
    for (cone, spin, tol_spin) in [(30.0, 20.0, 1.0), (2.0, 180.0, 6.0), (30.0, 180.0, 6.0)] {
        let (csv, _) = simulate(
            dir.path(),
            "rec",
            &[
                "--poses",
                "600",
                "--cone",
                &cone.to_string(),
                "--spin",
                &spin.to_string(),
                "--seed",
                "7",
            ],
        );
        let j = ok_json(&run(&["calibrate", s(&csv), "--json"]));
        let tilt = j["tilt_deg"].as_f64().unwrap();
        let widest = j["tilt_max_deg"].as_f64().unwrap();
        let sp = j["spin_deg"].as_f64().unwrap();
        let want = tilt_of_filled_cone(cone);
        assert!(
            (tilt - want).abs() < 0.05 * cone + 0.1,
            "cone {cone}: tilt {tilt} vs {want}"
        );
        assert!(
            widest > 0.9 * cone && widest < 1.1 * cone + 0.2,
            "cone {cone}: widest {widest}"
        );
        assert!(
            (sp - spin_of_uniform(spin)).abs() < tol_spin,
            "spin {spin}: {sp} vs {}",
            spin_of_uniform(spin)
        );
        // The old figure is there and mixes both.
        assert!(j["orientation_spread_deg"].as_f64().unwrap() > tilt);
        let warned = j["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w.as_str().unwrap().starts_with("little tilt"));
        assert_eq!(warned, cone < 10.0, "cone {cone}: {:?}", j["warnings"]);
        let text = ok(&run(&["calibrate", s(&csv)]));
        let line = text.lines().find(|l| l.starts_with("tilt ")).unwrap();
        assert!(
            line.contains(&format!("{tilt:.1} deg"))
                && line.contains(&format!("widest {widest:.1} deg")),
            "{line}"
        );
        let line = text.lines().find(|l| l.starts_with("spin ")).unwrap();
        assert!(line.contains(&format!("{sp:.1} deg")), "{line}");
        assert!(!text.contains("orientation spread"), "{text}");
    }
    // What the guide to the uncertainty asks for is what a 20-40 degree cone prints.
    let guide = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/methods.md"
    ))
    .unwrap();
    assert!(
        guide.contains("widest tilt of 20–40"),
        "docs/methods.md guidance"
    );
    assert!(
        guide.contains(&format!("evenly reads {:.0}", tilt_of_filled_cone(30.0))),
        "docs/methods.md gives the tilt of a filled 30 degree cone"
    );
}
