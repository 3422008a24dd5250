//! Stellar aberration against an independent implementation: ERFA's `ab` (pyerfa, the C library
//! behind astropy; `pip install astropy` brings it), on 200 seeded directions and observer
//! velocities up to 40 km/s (the Earth's orbital speed plus a spacecraft's, with margin). ERFA's
//! gravitational term is switched off by a Sun distance of 1e12 AU: Sextant's formula is the pure
//! special-relativistic one.
//!
//! Tolerance: both are double precision and the displacement is < 30″ = 1.5e-4 rad, so rounding
//! is ~1e-16 rad; 1e-6″ (5e-12 rad) leaves room and still catches any first-order or
//! second-order mistake (the second-order term is ~1e-3″ at these speeds).

use nalgebra::Vector3;
use rand::Rng;
use sextant_core::aberration::{apparent_from_catalog, catalog_from_apparent, SPEED_OF_LIGHT_M_S};
use sextant_core::units::ARCSEC_PER_RAD;
use std::io::Write;
use std::process::{Command, Stdio};

const ERFA: &str = r#"
import json, sys
import numpy as np
import erfa
cases = json.load(sys.stdin)
out = []
for u, v in cases:
    beta = np.array(v) / 299792458.0
    out.append(list(erfa.ab(np.array(u), beta, 1e12, np.sqrt(1.0 - beta @ beta))))
print(json.dumps(out))
"#;

fn unit(rng: &mut impl Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let n = v.norm();
        if n > 0.1 && n < 1.0 {
            return v / n;
        }
    }
}

#[test]
fn aberration_matches_erfa_ab() {
    let mut rng = sextant_core::rng::stream(15, &[0]);
    let cases: Vec<(Vector3<f64>, Vector3<f64>)> =
        (0..200).map(|_| (unit(&mut rng), unit(&mut rng) * rng.random_range(0.0..40_000.0))).collect();
    let json: Vec<[[f64; 3]; 2]> = cases.iter().map(|(u, v)| [[u.x, u.y, u.z], [v.x, v.y, v.z]]).collect();
    let input = serde_json::to_string(&json).expect("json");
    let mut child = Command::new("python3")
        .args(["-c", ERFA])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3");
    child.stdin.take().expect("stdin").write_all(input.as_bytes()).expect("write");
    let out = child.wait_with_output().expect("python3");
    assert!(out.status.success(), "pyerfa (pip install astropy): {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let reference: Vec<[f64; 3]> = serde_json::from_str(text.trim()).expect("erfa's JSON");
    assert_eq!(reference.len(), cases.len(), "{text}");
    let mut worst = 0.0f64;
    let mut largest_shift = 0.0f64;
    for ((u, v), r) in cases.iter().zip(&reference) {
        let ours = apparent_from_catalog(*u, *v).expect("valid");
        let erfa = Vector3::new(r[0], r[1], r[2]).normalize();
        let diff = ours.cross(&erfa).norm() * ARCSEC_PER_RAD;
        worst = worst.max(diff);
        largest_shift = largest_shift.max(u.cross(&ours).norm() * ARCSEC_PER_RAD);
        // And the correction takes ERFA's apparent place back to the catalog direction.
        let back = catalog_from_apparent(erfa, *v).expect("valid");
        assert!(back.cross(u).norm() * ARCSEC_PER_RAD < 1e-6, "{u:?} {v:?}");
    }
    eprintln!("aberration vs erfa.ab: worst {worst:.2e}\" over 200 cases, shifts up to {largest_shift:.1}\"");
    assert!(worst < 1e-6, "worst difference {worst}\" from erfa.ab");
    // The cases span the effect: 40 km/s moves a star up to asin(β) = 27.5".
    let max_possible = (40_000.0 / SPEED_OF_LIGHT_M_S).asin() * ARCSEC_PER_RAD;
    assert!(largest_shift > 20.0 && largest_shift <= max_possible + 1e-9, "{largest_shift}");
}
