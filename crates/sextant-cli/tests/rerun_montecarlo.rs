//! `sextant montecarlo --rerun`: the recording verifies with the Rerun SDK of the same version and
//! its curves are the results.csv numbers (needs `pip install rerun-sdk==0.36.3`; `.ci/run` does).

#![allow(clippy::unwrap_used)]

use std::process::Command;

#[test]
fn the_monte_carlo_recording_holds_the_results() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("mc.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_sextant"))
        .args(["montecarlo", "--runs", "300", "--mags", "1,3,5", "--no-plots", "--out"])
        .arg(dir.path())
        .arg("--rerun")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let check = Command::new("python3").arg(root.join("tests/interop/check_rrd.py")).arg(&rrd).output().unwrap();
    assert!(
        check.status.success(),
        "check_rrd.py (pip install rerun-sdk==0.36.3): {}",
        String::from_utf8_lossy(&check.stderr)
    );
    let json = String::from_utf8_lossy(&check.stdout).to_string();
    assert!(json.contains("\"verify_rc\": 0") && !json.contains("\"blueprints\": 0"), "{json}");
    for e in [
        "/montecarlo/centroid_rms_px/gauss_fit",
        "/montecarlo/centroid_rms_px/crlb",
        "/montecarlo/magnitude_error_std/cog",
        "/montecarlo/window",
        "/montecarlo/window/truth",
    ] {
        assert!(json.contains(&format!("\"{e}\": {{\"chunks\": 1, \"rows\": 3")), "{e}: {json}");
    }
    // The Monte Carlo's own numbers, from results.csv, equal the logged curve.
    let csv = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "centroid_err_rms_px").unwrap();
    let expected: Vec<f64> = csv
        .lines()
        .filter(|l| l.starts_with("gauss_fit,"))
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect();
    // check_rrd.py reports the values of errors/ series only; read this curve with the SDK here.
    let py = format!(
        "import rerun.experimental as r\nfor c in r.RrdReader('{}').stream():\n    if str(c.entity_path)=='/montecarlo/centroid_rms_px/gauss_fit':\n        b=c.to_record_batch()\n        print([v[0] for v in b.column([n for n in b.schema.names if n.endswith('scalars')][0]).to_pylist()])",
        rrd.display()
    );
    let got = Command::new("python3").args(["-c", &py]).output().unwrap();
    let text = String::from_utf8_lossy(&got.stdout).to_string();
    let values: Vec<f64> = text.trim().trim_matches(['[', ']']).split(',').map(|v| v.trim().parse().unwrap()).collect();
    assert_eq!(values.len(), expected.len(), "{text}");
    for (a, b) in values.iter().zip(&expected) {
        assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-12) + 1e-12, "{a} vs {b}");
    }
}
