//! The `.tfm` that `calibrate --out` writes, read back by SimpleITK (ITK's own reader,
//! the one 3D Slicer uses) and compared number by number with what the conventions
//! say it holds: Slicer's transform from the parent (the tool) to the tip frame, in
//! LPS, i.e. `D * inverse(TipToTool) * D` with `D = diag(-1, -1, 1)`, where TipToTool
//! is the JSON's `tip_transform`.

mod common;

use common::{have_python, peer_missing_with, run, run_bounded, simulate};
use std::time::Duration;

#[test]
fn simpleitk_reads_the_tfm_calibrate_writes_number_by_number() {
    if !have_python("SimpleITK") && peer_missing_with("SimpleITK for python3", ".ci/run") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (csv, _) = simulate(
        dir.path(),
        "rec",
        &["--poses", "200", "--seed", "14", "--tip", "9,-14,170"],
    );
    for axes in ["identity", "shaft"] {
        let tfm = dir.path().join(format!("{axes}.tfm"));
        let o = run(&[
            "calibrate",
            csv.to_str().unwrap(),
            "--json",
            "--tip-axes",
            axes,
            "--out",
            tfm.to_str().unwrap(),
        ]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let m: Vec<Vec<f64>> = (0..4)
            .map(|i| {
                (0..4)
                    .map(|k| j["tip_transform"][i][k].as_f64().unwrap())
                    .collect()
            })
            .collect();
        // Expected: A = D R^T D, b = -D R^T t.
        let d = [-1.0, -1.0, 1.0];
        let mut want = Vec::new();
        for i in 0..3 {
            for k in 0..3 {
                want.push(d[i] * m[k][i] * d[k]);
            }
        }
        for i in 0..3 {
            want.push(-d[i] * (0..3).map(|k| m[k][i] * m[k][3]).sum::<f64>());
        }
        let script = "import sys, SimpleITK as sitk\n\
t = sitk.AffineTransform(sitk.ReadTransform(sys.argv[1]))\n\
print(*t.GetMatrix(), *t.GetTranslation(), *t.GetCenter())\n";
        let mut cmd = std::process::Command::new("python3");
        cmd.args(["-c", script]).arg(&tfm);
        let out = run_bounded(cmd, Duration::from_secs(120));
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got: Vec<f64> = String::from_utf8_lossy(&out.stdout)
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        assert_eq!(got.len(), 15);
        for (k, (g, w)) in got[..12].iter().zip(&want).enumerate() {
            assert!(
                (g - w).abs() < 1e-9 * (1.0 + w.abs()),
                "{axes}: number {k}: {g} vs {w}"
            );
        }
        assert_eq!(&got[12..], &[0.0, 0.0, 0.0], "{axes}: centre");
    }
}
