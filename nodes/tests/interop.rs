//! Interoperability with an independent DDS implementation: Eclipse Cyclone DDS through its
//! Python binding (`pip install cyclonedds==11.0.1`; `.ci/run` installs it) subscribes to image,
//! stars and attitude under their ROS 2 names, decodes them, and commands an attitude that the
//! simulator obeys (tests/interop/cyclone_peer.py).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use sextant_core::attitude::Attitude;
use sextant_msgs::sensor_msgs::Image;
use sextant_msgs::sextant::StarObservations;
use sextant_nodes::graph::QosClass;
use sextant_testkit::*;
use std::path::Path;
use std::process::Command;

fn field<'a>(json: &'a str, key: &str) -> &'a str {
    let start =
        json.find(&format!("\"{key}\": ")).unwrap_or_else(|| panic!("{key} missing from {json}")) + key.len() + 4;
    let rest = &json[start..];
    let end = rest.find([',', '}']).unwrap_or(rest.len());
    rest[..end].trim().trim_matches('"')
}

#[test]
fn cyclone_dds_reads_sextant_topics_and_commands_the_simulator() {
    let _one_graph_at_a_time = serial();
    if !isolated("cyclone_dds_reads_sextant_topics_and_commands_the_simulator") {
        return;
    }
    let probe = Command::new("python3").args(["-c", "import cyclonedds.domain"]).output();
    assert!(
        probe.as_ref().is_ok_and(|o| o.status.success()),
        "the interop test needs Python's cyclonedds: pip install cyclonedds==11.0.1 ({probe:?})"
    );
    let domain = 21;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("interop_test", domain);
    let images = me.subscription::<Image>("/star_tracker/image", QosClass::Image.profile()).unwrap();
    let stars = me.subscription::<StarObservations>("/star_tracker/stars", QosClass::Results.profile()).unwrap();
    let ros_args = strings(&["--ros-args"]);
    let mut nodes = vec![
        NodeProcess::start("centroider", "centroider", &ros_args, domain, dir.path()),
        NodeProcess::start("attitude_estimator", "attitude_estimator", &ros_args, domain, dir.path()),
        NodeProcess::start(
            "sky_simulator",
            "sky_simulator",
            &strings(&["--ros-args", "-p", "rate_hz:=5", "-p", "wait_for_subscribers:=3"]),
            domain,
            dir.path(),
        ),
    ];
    // The simulator waits for its three image readers: the centroider, this test and the peer.
    // Somewhere other than the scenario's Orion: Cygnus, rolled.
    let command = Attitude::from_ra_dec_roll_deg(310.0, 45.0, 30.0).unwrap().to_xyzw();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/interop/cyclone_peer.py");
    let out = Command::new("python3")
        .arg(script)
        .args(["--domain", &domain.to_string(), "--timeout", "60", "--command"])
        .args(command.iter().map(|c| format!("{c:.17}")))
        .output()
        .unwrap();
    let json = String::from_utf8_lossy(&out.stdout).to_string();
    let (mut my_images, mut my_stars) = (Vec::new(), Vec::new());
    drain(&images, &mut my_images);
    drain(&stars, &mut my_stars);
    assert!(out.status.success(), "peer failed: {json}\n{}\n{}", String::from_utf8_lossy(&out.stderr), logs(&nodes));
    for n in &mut nodes {
        assert!(n.stop(), "{} did not exit cleanly\n{}", n.name, n.log_text());
    }
    // Image: decoded with the right layout, and the same pixels Sextant's own subscriber got.
    assert_eq!(field(&json, "width"), "1024");
    assert_eq!(field(&json, "encoding"), "mono16");
    assert_eq!(field(&json, "bytes"), "2097152");
    assert_eq!(field(&json, "frame_id"), "star_tracker");
    let stamp: i64 = field(&json, "stamp_ns").parse().unwrap();
    let sum: u64 = field(&json, "dn_sum").parse().unwrap();
    let mine =
        my_images.iter().find(|i| i.header.stamp.as_nanos() == stamp).expect("the peer's first image, seen here too");
    let my_sum: u64 = mine.data.chunks_exact(2).map(|c| u64::from(u16::from_le_bytes([c[0], c[1]]))).sum();
    assert_eq!(sum, my_sum, "Cyclone decoded different pixels");
    // Stars: the algorithm string, unit vectors, the same count as here.
    assert_eq!(field(&json, "algorithm"), "gauss_fit");
    assert_eq!(field(&json, "unit_vectors"), "true");
    assert_eq!(field(&json, "u_in_image"), "true");
    let json_stars = &json[json.find("\"stars\": {").expect("stars")..];
    let stars_stamp: i64 = field(json_stars, "stamp_ns").parse().unwrap();
    let count: usize = field(json_stars, "count").parse().unwrap();
    let mine = my_stars.iter().find(|s| s.header.stamp.as_nanos() == stars_stamp).expect("same star list here");
    assert_eq!(count, mine.stars.len());
    // The command: Sextant solved the commanded attitude, to well under 30".
    let obeyed = &json[json.find("\"obeyed\": {").expect("obeyed")..];
    let angle: f64 = field(obeyed, "angle_arcsec").parse().unwrap();
    assert!(angle < 10.0, "{json}");
    assert!(field(obeyed, "matched").parse::<u32>().unwrap() > 20);
    assert_eq!(field(obeyed, "frame_id"), "icrf");
    let sim_log = nodes[2].log_text();
    assert!(sim_log.contains("following /attitude/command"), "{sim_log}");
}
