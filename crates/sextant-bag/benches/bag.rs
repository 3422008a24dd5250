//! Writing and reading 1024x1024 mono16 frames (2 MiB, a rendered Orion field) in each compression.
//! `cargo bench -p sextant-bag --bench bag`; numbers in docs/benchmarks.md.

#![allow(clippy::unwrap_used, missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use sextant_bag::{read_bag, BagWriter, Compression, Flow, Qos, WriterOptions};
use sextant_core::attitude::Attitude;
use sextant_core::catalog::default_synthetic_catalog;
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;
use sextant_msgs::sensor_msgs::Image;

fn frame() -> Image {
    let model = FrameModel::default();
    let cat = default_synthetic_catalog().unwrap();
    let att = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0).unwrap();
    let stars: Vec<_> =
        stars_in_view(&cat, &model, &att, [0.0; 3], 7.5, 6.0).unwrap().iter().map(|t| t.pixel_star()).collect();
    let f = model.render(&stars, &FixedPattern::new(&model), 1, 0).unwrap();
    Image {
        height: 1024,
        width: 1024,
        encoding: "mono16".into(),
        step: 2048,
        data: f.dn.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ..Default::default()
    }
}

fn bench(c: &mut Criterion) {
    let img = frame();
    let dir = tempfile::tempdir().unwrap();
    let qos = Qos { reliable: true, transient_local: false, depth: 4 };
    let mut g = c.benchmark_group("bag");
    g.throughput(Throughput::Bytes(img.data.len() as u64 * 8));
    g.sample_size(20);
    for (name, comp) in [("none", Compression::None), ("lz4", Compression::Lz4), ("zstd", Compression::Zstd)] {
        let path = dir.path().join(format!("{name}.mcap"));
        g.bench_function(format!("write 8 frames, {name}"), |b| {
            b.iter(|| {
                let mut w =
                    BagWriter::create(&path, &WriterOptions { compression: comp, ..Default::default() }).unwrap();
                for k in 0..8u64 {
                    w.write("/star_tracker/image", qos, k, &img).unwrap();
                }
                w.finish().unwrap();
            })
        });
        let size = std::fs::metadata(&path).unwrap().len();
        eprintln!("{name}: 8 frames -> {size} bytes (ratio {:.2})", (img.data.len() * 8) as f64 / size as f64);
        g.bench_function(format!("read 8 frames, {name}"), |b| {
            b.iter(|| {
                let mut n = 0;
                read_bag(&path, |_| {
                    n += 1;
                    Flow::Continue
                })
                .unwrap();
                assert_eq!(n, 8);
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
