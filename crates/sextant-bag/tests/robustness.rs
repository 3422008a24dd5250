//! Bags written here read back exactly; truncated, bit-flipped and empty files never panic or
//! abort, and give back what is intact. Damaged inputs found by proptest would be kept in
//! `proptest-regressions/` (the corpus; replayed first on every run).

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use proptest::prelude::*;
use sextant_bag::{cdr, read_bag, BagMessage, BagWriter, Compression, Flow, Qos, WriterOptions};
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::sensor_msgs::Image;
use sextant_msgs::sextant::{SkyTruth, StarObservation, StarObservations, TrueStar};
use sextant_msgs::std_msgs::Header;
use sextant_msgs::RosMessage;
use std::path::Path;

const QOS: Qos = Qos { reliable: true, transient_local: false, depth: 10 };

fn header(k: u32) -> Header {
    Header { stamp: Time { sec: k as i32, nanosec: 5 }, frame_id: "star_tracker".into() }
}

fn image(k: u32) -> Image {
    let (w, h) = (48u32, 32u32);
    let data = (0..w * h * 2).map(|i| ((i * 31 + k * 7) % 251) as u8).collect();
    Image { header: header(k), height: h, width: w, encoding: "mono16".into(), is_bigendian: 0, step: w * 2, data }
}

fn truth(k: u32) -> SkyTruth {
    SkyTruth {
        header: header(k),
        frame_index: u64::from(k),
        stars: (0..5)
            .map(|i| TrueStar { catalog_id: i, u_px: f64::from(i) * 3.5, magnitude: 4.0, ..Default::default() })
            .collect(),
        ..Default::default()
    }
}

fn stars(k: u32) -> StarObservations {
    StarObservations {
        header: header(k),
        algorithm: "gauss_fit".into(),
        stars: (0..4).map(|i| StarObservation { u_px: f64::from(i), flags: i, ..Default::default() }).collect(),
        ..Default::default()
    }
}

/// A bag of `n` frames (image, truth, stars each) in small chunks; returns its bytes.
fn make_bag(path: &Path, n: u32, compression: Compression) -> Vec<u8> {
    let mut w = BagWriter::create(path, &WriterOptions { compression, chunk_size: 8 << 10 }).unwrap();
    for k in 0..n {
        let t = u64::from(k) * 100_000_000;
        w.write("/star_tracker/truth", QOS, t, &truth(k)).unwrap();
        w.write("/star_tracker/image", QOS, t + 1, &image(k)).unwrap();
        w.write("/star_tracker/stars", QOS, t + 2, &stars(k)).unwrap();
    }
    w.finish().unwrap();
    std::fs::read(path).unwrap()
}

fn read_all(path: &Path) -> sextant_bag::Result<(Vec<BagMessage>, sextant_bag::ReadReport)> {
    let mut out = Vec::new();
    let report = read_bag(path, |m| {
        out.push(m);
        Flow::Continue
    })?;
    Ok((out, report))
}

/// Decode by schema, as a reader of unknown bags would; `false` if it does not decode.
fn decodes(m: &BagMessage) -> bool {
    match m.schema_name.as_str() {
        "sensor_msgs/msg/Image" => cdr::decode::<Image>(&m.data).is_ok(),
        "sextant_msgs/msg/SkyTruth" => cdr::decode::<SkyTruth>(&m.data).is_ok(),
        "sextant_msgs/msg/StarObservations" => cdr::decode::<StarObservations>(&m.data).is_ok(),
        _ => false,
    }
}

#[test]
fn bags_read_back_exactly_in_every_compression() {
    for c in [Compression::None, Compression::Lz4, Compression::Zstd] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.mcap");
        make_bag(&path, 12, c);
        let (msgs, report) = read_all(&path).unwrap();
        assert!(report.problems.is_empty() && !report.truncated, "{c:?}: {report:?}");
        assert_eq!(msgs.len(), 36);
        assert_eq!(report.bytes_recovered, report.file_bytes);
        for (i, m) in msgs.iter().enumerate() {
            let k = (i / 3) as u32;
            match i % 3 {
                0 => assert_eq!(cdr::decode::<SkyTruth>(&m.data).unwrap(), truth(k)),
                1 => {
                    assert_eq!(m.schema_name, <Image as RosMessage>::ros_name());
                    assert_eq!(cdr::decode::<Image>(&m.data).unwrap(), image(k));
                }
                _ => assert_eq!(cdr::decode::<StarObservations>(&m.data).unwrap(), stars(k)),
            }
            assert_eq!(m.encoding, "cdr");
        }
    }
}

#[test]
fn truncated_bags_give_back_every_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let bytes = make_bag(&full, 20, Compression::Zstd);
    let (all, _) = read_all(&full).unwrap();
    let cut_path = dir.path().join("cut.mcap");
    let mut last = 0;
    let step = (bytes.len() / 400).max(1);
    for cut in (0..bytes.len()).step_by(step) {
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        match read_all(&cut_path) {
            Err(e) => assert!(cut < 8, "cut at {cut}: {e}"),
            Ok((msgs, report)) => {
                assert!(report.truncated || report.bytes_recovered == report.file_bytes, "cut {cut}: {report:?}");
                assert!(report.truncated, "cut {cut}: a cut file must say so");
                assert!(msgs.len() >= last, "cut {cut}: fewer messages ({}) than a shorter cut ({last})", msgs.len());
                assert_eq!(&all[..msgs.len()], &msgs[..], "cut {cut}: recovered messages are a prefix");
                last = msgs.len();
            }
        }
    }
    assert!(last >= 50, "a cut near the end recovers most of the bag ({last} of 60)");
    // The summary line says how much came back.
    std::fs::write(&cut_path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (_, report) = read_all(&cut_path).unwrap();
    assert!(report.summary().contains("truncated"), "{}", report.summary());
}

#[test]
fn empty_and_foreign_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.mcap");
    std::fs::write(&p, b"").unwrap();
    assert!(read_all(&p).unwrap_err().to_string().contains("empty"));
    std::fs::write(&p, b"#ROSBAG V2.0\n................").unwrap();
    assert!(read_all(&p).unwrap_err().to_string().contains("MCAP magic"));
    assert!(read_all(&dir.path().join("missing.mcap")).unwrap_err().to_string().contains("missing.mcap"));
}

#[test]
fn every_single_byte_flip_is_survived() {
    // Exhaustive over a small bag: every byte position, flipped, then read and decoded.
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let bytes = make_bag(&full, 3, Compression::Zstd);
    let (all, _) = read_all(&full).unwrap();
    let p = dir.path().join("flip.mcap");
    let (mut damaged_chunks, mut clean) = (0, 0);
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x5a;
        std::fs::write(&p, &b).unwrap();
        if let Ok((msgs, report)) = read_all(&p) {
            for m in &msgs {
                let _ = decodes(m); // must not panic, whatever it returns
            }
            damaged_chunks += report.chunks_skipped;
            if msgs == all {
                clean += 1;
            }
        }
    }
    assert!(damaged_chunks > 0, "flips inside chunks are caught by the CRC");
    assert!(clean > 0);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Random multi-byte damage (flips, zeroed runs, a cut) never panics or aborts.
    #[test]
    fn random_damage_never_panics(
        flips in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..12),
        zero_run in proptest::option::of((any::<prop::sample::Index>(), 1usize..64)),
        cut in proptest::option::of(any::<prop::sample::Index>()),
        compression in prop_oneof![Just(Compression::None), Just(Compression::Lz4), Just(Compression::Zstd)],
    ) {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full.mcap");
        let mut b = make_bag(&full, 4, compression);
        for (idx, x) in flips {
            let i = idx.index(b.len());
            b[i] ^= x | 1;
        }
        if let Some((idx, n)) = zero_run {
            let i = idx.index(b.len());
            let end = (i + n).min(b.len());
            b[i..end].iter_mut().for_each(|v| *v = 0);
        }
        if let Some(idx) = cut {
            let n = idx.index(b.len());
            b.truncate(n);
        }
        let p = dir.path().join("bad.mcap");
        std::fs::write(&p, &b).unwrap();
        if let Ok((msgs, _)) = read_all(&p) {
            for m in &msgs {
                let _ = decodes(m);
            }
        }
    }
}
