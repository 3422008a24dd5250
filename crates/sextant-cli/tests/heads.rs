//! `sextant heads` (docs/identification.md, "Several heads"): three heads over one LEO orbit, each
//! alone and fused, against the criteria; bad arguments are refused with their reason.

use std::collections::HashMap;
use std::process::{Command, Output};

fn sextant(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sextant")).args(args).output().expect("sextant runs")
}

/// `heads_summary.csv` as configuration → column → value.
fn summary(csv: &str) -> HashMap<String, HashMap<String, f64>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let row = header[1..].iter().zip(&cells[1..]).map(|(h, c)| (h.to_string(), c.parse().expect("number")));
            (cells[0].to_string(), row.collect())
        })
        .collect()
}

#[test]
fn three_heads_over_one_orbit_meet_the_availability_and_consistency_criteria() {
    let out = tempfile::tempdir().expect("tempdir");
    let o = sextant(&["heads", "--out", out.path().to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    eprintln!("{stdout}");
    let s = summary(&std::fs::read_to_string(out.path().join("heads_summary.csv")).expect("summary"));
    assert_eq!(s.len(), 5, "A, B, C, A+B, A+B+C: {s:?}");
    for (name, row) in &s {
        assert_eq!(row["wrong"], 0.0, "{name}: a wrong attitude");
        assert_eq!(row["from_a_blind_head"], 0.0, "{name}: an attitude from a head inside its cone");
    }
    let spread = |row: &HashMap<String, f64>| {
        let sig = [row["sigma_x_arcsec"], row["sigma_y_arcsec"], row["sigma_z_arcsec"]];
        sig.iter().copied().fold(0.0, f64::max) / sig.iter().copied().fold(f64::MAX, f64::min)
    };
    // One head: its roll (split over body x and z by the 45° tilt) far above its cross-boresight.
    assert!(spread(&s["A"]) > 4.0, "one head's spread {}", spread(&s["A"]));
    // Two heads 90° apart, where both contribute (at least 300 ticks): every body axis within 2x
    // of the best, and an honest NEES (mean 3; standard error sqrt(6/n) = 0.14 at 300).
    let two = &s["A+B"];
    assert!(two["every_head_used"] >= 300.0, "{two:?}");
    assert!(spread(two) < 2.0, "two heads' spread {}", spread(two));
    assert!((2.5..=3.5).contains(&two["mean_nees"]), "{two:?}");
    // Three heads: an attitude on at least 95 % of the orbit.
    let three = &s["A+B+C"];
    assert!(three["attitude"] >= 0.95 * three["ticks"], "{three:?}");
    for f in ["heads.md", "heads_orbit.csv", "heads_orbit.png"] {
        assert!(out.path().join(f).metadata().expect(f).len() > 100, "{f}");
    }
}

#[test]
fn bad_head_arguments_are_refused_with_the_reason() {
    for (args, why) in [
        (&["heads", "--ticks", "0"][..], "--ticks 0"),
        (&["heads", "--azimuth-deg", "0,x"][..], "--azimuth-deg"),
        (&["heads", "--elevation-deg", "120"][..], "--elevation-deg 120"),
    ] {
        let o = sextant(args);
        assert!(!o.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(why), "{args:?}: {e}");
    }
}
