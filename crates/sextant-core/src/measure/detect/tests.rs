//! Tests of detection (every step, on rendered frames).

use super::*;
use crate::sim::frame::{FixedPattern, FrameModel, PixelStar, SensorEffects};
use rand::Rng;

fn random_stars(model: &FrameModel, n: usize, seed: u64) -> Vec<(PixelStar, f64)> {
    let mut rng = crate::rng::stream(seed, &[]);
    (0..n)
        .map(|_| {
            let m = 2.0 + 4.5 * rng.random::<f64>();
            (
                PixelStar {
                    x_px: 10.0 + rng.random::<f64>() * 1003.0,
                    y_px: 10.0 + rng.random::<f64>() * 1003.0,
                    flux_dn: model.sensor.flux_dn(m),
                    smear_px: [0.0, 0.0],
                },
                m,
            )
        })
        .collect()
}

#[test]
fn background_is_estimated_without_bias() {
    let model = FrameModel::default();
    let f = model.render(&[], &FixedPattern::new(&model), 4, 0).unwrap();
    let bg = estimate_background(&f, 64);
    // Truth: 56.84 DN + read noise, floored: mean 56.34, sigma sqrt(1.08² + 1/12) = 1.118.
    let n = bg.level_dn.len() as f64;
    let mean_level = bg.level_dn.iter().sum::<f64>() / n;
    let mean_sigma = bg.sigma_dn.iter().sum::<f64>() / n;
    assert!((mean_level - 56.34).abs() < 0.02, "{mean_level}");
    assert!((mean_sigma - 1.118).abs() < 0.03, "{mean_sigma}");
}

#[test]
fn finds_isolated_stars_with_errors_the_bound_predicts() {
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let cfg = DetectionConfig::default();
    let (mut found, mut total, mut spurious) = (0, 0, 0);
    let mut chi2 = Vec::new();
    for frame_index in 0..20 {
        let truth = random_stars(&model, 40, 100 + frame_index);
        // Keep stars at least 12 px from each other and 8 px from the edges.
        let isolated: Vec<_> = truth
            .iter()
            .filter(|(s, _)| {
                s.x_px > 8.0
                    && s.y_px > 8.0
                    && s.x_px < 1015.0
                    && s.y_px < 1015.0
                    && truth.iter().all(|(o, _)| o == s || (o.x_px - s.x_px).hypot(o.y_px - s.y_px) > 12.0)
            })
            .copied()
            .collect();
        let stars: Vec<PixelStar> = isolated.iter().map(|(s, _)| *s).collect();
        let frame = model.render(&stars, &pattern, 7, frame_index).unwrap();
        let dets = detect(&frame, &model.instrument(), &cfg).unwrap();
        let usable: Vec<&StarMeasurement> = dets.iter().filter_map(|d| d.usable()).collect();
        for (s, m) in &isolated {
            if *m > 5.5 {
                continue;
            }
            total += 1;
            if let Some(d) = usable.iter().find(|d| (d.x_px - s.x_px).hypot(d.y_px - s.y_px) < 1.0) {
                found += 1;
                let (dx, dy) = (d.x_px - s.x_px, d.y_px - s.y_px);
                let [[a, b], [_, c]] = d.cov_px2;
                let det = a * c - b * b;
                chi2.push((c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det);
            }
        }
        spurious += usable
            .iter()
            .filter(|d| !isolated.iter().any(|(s, _)| (d.x_px - s.x_px).hypot(d.y_px - s.y_px) < 1.0))
            .count();
    }
    assert!(total > 300, "{total}");
    let completeness = f64::from(found) / f64::from(total);
    assert!(completeness >= 0.99, "completeness {completeness} ({found}/{total})");
    assert!(f64::from(spurious as u32) < 0.01 * f64::from(total), "{spurious} spurious");
    // Normalised squared errors average 2 (two axes) if the covariance is honest; the
    // statistic of n values has sd 2/sqrt(n) for Gaussian errors (heavier tails allowed).
    let mean_chi2 = chi2.iter().sum::<f64>() / chi2.len() as f64;
    // docs/frames.md quotes this line (`-- --nocapture`).
    eprintln!(
        "isolated stars to V 5.5: {found} of {total} found, {spurious} spurious, mean normalised squared error {mean_chi2:.2} over {}",
        chi2.len()
    );
    assert!((mean_chi2 - 2.0).abs() < 0.3, "mean chi2 {mean_chi2} over {}", chi2.len());
}

#[test]
fn hot_pixels_edges_and_saturation_are_flagged_not_dropped() {
    let model =
        FrameModel { effects: SensorEffects { hot_pixel_fraction: 1e-4, ..Default::default() }, ..Default::default() };
    let pattern = FixedPattern::new(&model);
    let hot = pattern.hot_pixels(&model);
    let stars = [
        PixelStar { x_px: 1.2, y_px: 500.0, flux_dn: 2000.0, smear_px: [0.0, 0.0] },
        PixelStar { x_px: 600.0, y_px: 600.0, flux_dn: model.sensor.flux_dn(0.0), smear_px: [0.0, 0.0] },
        PixelStar { x_px: 300.3, y_px: 300.7, flux_dn: 800.0, smear_px: [0.0, 0.0] },
        PixelStar { x_px: 303.1, y_px: 300.9, flux_dn: 800.0, smear_px: [0.0, 0.0] },
    ];
    let frame = model.render(&stars, &pattern, 1, 0).unwrap();
    let dets = detect(&frame, &model.instrument(), &DetectionConfig::default()).unwrap();
    let flagged = |f: u32| dets.iter().filter(|d| d.flags & f != 0).count();
    assert!(flagged(flags::HOT_PIXEL) >= hot.len() * 9 / 10, "{} of {}", flagged(flags::HOT_PIXEL), hot.len());
    assert!(dets.iter().all(|d| d.flags & flags::HOT_PIXEL == 0 || d.usable().is_none()));
    // Every hot-pixel flag sits on a hot pixel of the pattern.
    for d in dets.iter().filter(|d| d.flags & flags::HOT_PIXEL != 0) {
        assert!(hot.contains(&(d.peak_px[0], d.peak_px[1])), "{d:?}");
    }
    let near = |d: &Detection, x: f64, y: f64| (d.peak_px[0] as f64 - x).hypot(d.peak_px[1] as f64 - y) < 3.0;
    assert!(dets.iter().any(|d| near(d, 1.2, 500.0) && d.flags & flags::EDGE != 0));
    assert!(dets.iter().any(|d| near(d, 600.0, 600.0) && d.flags & flags::SATURATED != 0));
    assert!(dets.iter().any(|d| near(d, 301.7, 300.8) && d.flags & flags::MERGED != 0), "{dets:?}");
}

/// A pair 2.8 px apart and a saturated star: each keeps its flag and gets a measured position
/// (two-star fit; fit of the unclipped wings) within 0.05 px of the truth, 20 seeds each.
#[test]
fn merged_pairs_are_split_and_saturated_stars_centred_keeping_their_flags() {
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let mut worst: f64 = 0.0;
    for seed in 0..20u64 {
        let dx = 0.1 * seed as f64 / 20.0;
        let stars = [
            PixelStar { x_px: 300.3 + dx, y_px: 300.7, flux_dn: 800.0, smear_px: [0.0, 0.0] },
            PixelStar { x_px: 303.1 + dx, y_px: 300.9, flux_dn: 500.0, smear_px: [0.0, 0.0] },
            PixelStar { x_px: 600.37 - dx, y_px: 599.81, flux_dn: model.sensor.flux_dn(0.0), smear_px: [0.0, 0.0] },
        ];
        let frame = model.render(&stars, &pattern, seed, 0).unwrap();
        let dets = detect(&frame, &model.instrument(), &DetectionConfig::default()).unwrap();
        for (k, s) in stars.iter().enumerate() {
            let d = dets
                .iter()
                .filter_map(|d| d.measured().map(|m| (d, (m.x_px - s.x_px).hypot(m.y_px - s.y_px))))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or_else(|| panic!("star {k}: {dets:?}"));
            let want = if k < 2 { flags::MERGED } else { flags::SATURATED };
            assert!(d.0.flags & want != 0 && d.0.usable().is_none(), "star {k}: {:?}", d.0);
            worst = worst.max(d.1);
        }
    }
    assert!(worst < 0.05, "worst position error {worst} px");
}

#[test]
fn empty_flat_and_saturated_frames_give_no_stars() {
    let model = FrameModel::default();
    let cfg = DetectionConfig::default();
    for value in [0u16, 56, 1023] {
        let f = Frame { width: 1024, height: 1024, dn: vec![value; 1024 * 1024] };
        assert!(detect(&f, &model.instrument(), &cfg).unwrap().is_empty(), "flat {value}");
    }
    let starless = model.render(&[], &FixedPattern::new(&model), 2, 0).unwrap();
    let dets = detect(&starless, &model.instrument(), &cfg).unwrap();
    assert!(dets.iter().all(|d| d.usable().is_none()), "{dets:?}");
    let wrong = Frame { width: 10, height: 10, dn: vec![0; 100] };
    let e = detect(&wrong, &model.instrument(), &cfg).unwrap_err().to_string();
    assert!(e.contains("10x10"), "{e}");
    let bad = DetectionConfig { roi_px: 6, ..Default::default() };
    assert!(detect(&starless, &model.instrument(), &bad).is_err());
}

/// The seed scan's skip finds what a plain scan finds: every pixel above the threshold, in
/// order, for runs of any length and thresholds below, inside and above the 16-bit range.
#[test]
fn next_above_finds_every_seed_a_plain_scan_finds() {
    let mut rng = crate::rng::stream(8, &[]);
    for len in [0usize, 1, 15, 16, 17, 31, 32, 33, 64, 100] {
        let run: Vec<u16> = (0..len)
            .map(|_| if rng.random::<f64>() < 0.05 { rng.random::<u16>() } else { rng.random_range(90..110) })
            .collect();
        for thr in [-5i64, 0, 99, 105, 120, 40_000, 65_534, 65_535, 70_000] {
            let plain: Vec<usize> = (0..len).filter(|&i| i64::from(run[i]) > thr).collect();
            let mut got = Vec::new();
            let mut next = 0;
            while let Some(i) = super::next_above(&run, next, thr) {
                got.push(i);
                next = i + 1;
            }
            assert_eq!(got, plain, "len {len}, thr {thr}");
        }
    }
}
