//! The Earth's low-precision ephemeris (`sextant_core::world::ephemeris`) against ERFA's `epv00` (pyerfa,
//! installed with astropy; the Earth's heliocentric and barycentric position and velocity in ICRF
//! axes, good to a few km and mm/s), on 120 dates spread over 2000–2049: the Sun's direction,
//! the velocity, and what the velocity's error does to the annual aberration of a star.
//!
//! Bounds (issue 15): the Sun within 0.01°; apparent places within 0.1″. The model's own error
//! budget (module documentation) is tens of arcseconds and tens of m/s.

use nalgebra::Vector3;
use sextant_core::units::ARCSEC_PER_RAD;
use sextant_core::world::aberration::apparent_from_catalog;
use sextant_core::world::ephemeris::{earth_heliocentric, AU_M};
use std::process::Command;

const ERFA: &str = r#"
import json, sys
import erfa
out = []
for jd in json.loads(sys.argv[1]):
    pvh, pvb = erfa.epv00(jd, 0.0)
    out.append([list(pvh["p"]), list(pvb["v"])])
print(json.dumps(out))
"#;

#[test]
fn the_earth_ephemeris_matches_erfa_epv00() {
    // Every ~152 days from 2000 to 2049: all seasons, many lunar phases.
    let dates: Vec<f64> = (0..120).map(|k| 2_451_545.0 + 152.3 * f64::from(k)).collect();
    let out = Command::new("python3")
        .args(["-c", ERFA, &serde_json::to_string(&dates).expect("json")])
        .output()
        .expect("python3");
    assert!(out.status.success(), "pyerfa (pip install astropy): {}", String::from_utf8_lossy(&out.stderr));
    let reference: Vec<[[f64; 3]; 2]> = serde_json::from_slice(&out.stdout).expect("erfa's JSON");
    assert_eq!(reference.len(), dates.len());
    let au_per_day = AU_M / 86_400.0;
    // Stars at the apex, across the motion, and in between.
    let stars = [Vector3::x(), Vector3::y(), Vector3::z(), Vector3::new(1.0, 1.0, 1.0).normalize()];
    let (mut sun_worst_deg, mut v_worst_m_s, mut place_worst_arcsec) = (0.0f64, 0.0f64, 0.0f64);
    for (jd, [p_au, v_au_day]) in dates.iter().zip(&reference) {
        let ours = earth_heliocentric(*jd).expect("in range");
        let erfa_sun = -Vector3::from(*p_au).normalize();
        sun_worst_deg = sun_worst_deg.max(ours.sun_direction().angle(&erfa_sun).to_degrees());
        let erfa_v = Vector3::from(*v_au_day) * au_per_day;
        v_worst_m_s = v_worst_m_s.max((ours.velocity_m_s - erfa_v).norm());
        for u in &stars {
            let a = apparent_from_catalog(*u, ours.velocity_m_s).expect("valid");
            let b = apparent_from_catalog(*u, erfa_v).expect("valid");
            place_worst_arcsec = place_worst_arcsec.max(a.angle(&b) * ARCSEC_PER_RAD);
        }
    }
    eprintln!(
        "ephemeris vs erfa.epv00 over 120 dates 2000-2049: Sun {:.2}\" worst, velocity {v_worst_m_s:.1} m/s worst, \
         annual aberration {place_worst_arcsec:.3}\" worst",
        sun_worst_deg * 3600.0
    );
    assert!(sun_worst_deg < 0.01, "Sun direction off by {sun_worst_deg}°");
    assert!(place_worst_arcsec < 0.1, "apparent places off by {place_worst_arcsec}\"");
    assert!(v_worst_m_s < 145.0, "velocity off by {v_worst_m_s} m/s");
}
