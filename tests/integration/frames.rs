//! Frames end to end on the core library: catalog → sky view → render → detect, over 100 seeded
//! attitudes at the default camera.
//!
//! Run on the real catalog (`data/hipparcos.csv`, Hipparcos to V 7.5) and on the synthetic sky
//! (uniform, with the real magnitude counts), which has no clusters or bright-star crowding.
//! Pass criteria from issue 3: completeness >= 99 % for V <= 5.5 (a
//! detection, clean or flagged saturated, at the star), >= 99 % of the non-saturating ones
//! measured, fewer than 1 % spurious detections, and fewer than 1 % of the matched centroids
//! beyond 5 sigma of the truth under their own covariance.

use sextant_core::attitude::Attitude;
use sextant_core::catalog::{default_synthetic_catalog, Catalog};
use sextant_core::measure::detect::{detect, flags, Detection, DetectionConfig};
use sextant_core::sim::frame::{FixedPattern, FrameModel};
use sextant_core::sim::sky::stars_in_view;

/// The Hipparcos catalog of `data/` (V <= 7.5), propagated to 2026.0.
pub fn hipparcos() -> Catalog {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../data/hipparcos.csv"))
        .expect("data/hipparcos.csv");
    Catalog::parse_csv(&text, 1991.25, 2026.0).expect("parse")
}

#[test]
fn hundred_attitudes_complete_and_clean_synthetic() {
    hundred_attitudes(&default_synthetic_catalog().expect("catalog"), "synthetic");
}

#[test]
fn hundred_attitudes_complete_and_clean_hipparcos() {
    hundred_attitudes(&hipparcos(), "hipparcos");
}

fn hundred_attitudes(catalog: &Catalog, name: &str) {
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let cfg = DetectionConfig::default();
    let (mut bright, mut found, mut usable_total, mut spurious, mut outliers) = (0u32, 0u32, 0u32, 0u32, 0u32);
    let (mut detected, mut saturated) = (0u32, 0u32);
    for k in 0..100u64 {
        let mut rng = sextant_core::rng::stream(77, &[k]);
        let att = Attitude::random(&mut rng);
        let truth = stars_in_view(catalog, &model, &att, [0.0; 3], 7.5, 6.0).expect("view");
        let stars: Vec<_> = truth.iter().map(|t| t.pixel_star()).collect();
        let frame = model.render(&stars, &pattern, 5, k).expect("render");
        let dets = detect(&frame, &model.instrument(), &cfg).expect("detect");
        let usable: Vec<_> = dets.iter().filter_map(|d| d.usable()).collect();
        usable_total += usable.len() as u32;
        // Stars whose ROI fits on the frame and that have no brighter-than-V 7.5 neighbour
        // within 5 px (a merged pair is flagged, correctly, not a miss).
        for t in &truth {
            let inside = t.x_px > 3.5 && t.y_px > 3.5 && t.x_px < 1019.5 && t.y_px < 1019.5;
            let crowded = truth.iter().any(|o| o.hip != t.hip && (o.x_px - t.x_px).hypot(o.y_px - t.y_px) < 5.0);
            if t.v_mag > 5.5 || !inside || crowded {
                continue;
            }
            bright += 1;
            // Detected: a blob peaks at the star. Stars brighter than V ~1.2 saturate the 10-bit
            // ADC and are detected with the SATURATED flag (rejected, as issue 3 asks).
            let near_peak = |d: &&Detection| (d.peak_px[0] as f64 - t.x_px).hypot(d.peak_px[1] as f64 - t.y_px) < 2.0;
            if let Some(d) = dets.iter().find(near_peak) {
                detected += 1;
                if d.flags == flags::SATURATED {
                    saturated += 1;
                }
            }
            if let Some(d) = usable.iter().find(|d| (d.x_px - t.x_px).hypot(d.y_px - t.y_px) < 1.5) {
                found += 1;
                let (dx, dy) = (d.x_px - t.x_px, d.y_px - t.y_px);
                let [[a, b], [_, c]] = d.cov_px2;
                let chi2 = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / (a * c - b * b);
                if chi2 > 25.0 {
                    outliers += 1;
                }
            }
        }
        spurious +=
            usable.iter().filter(|d| !truth.iter().any(|t| (d.x_px - t.x_px).hypot(d.y_px - t.y_px) < 1.5)).count()
                as u32;
    }
    eprintln!(
        "frames ({name}): {bright} stars V <= 5.5; detected {detected} ({saturated} saturated), measured {found}; \
         {usable_total} usable detections, {spurious} spurious; {outliers} beyond 5 sigma"
    );
    assert!(bright > 300, "{bright} bright stars over 100 frames");
    let completeness = f64::from(detected) / f64::from(bright);
    assert!(completeness >= 0.99, "completeness {completeness:.4} ({detected}/{bright})");
    // Every star that does not saturate is measured.
    let measured = f64::from(found) / f64::from(bright - saturated);
    assert!(measured >= 0.99, "measured {measured:.4} ({found}/{})", bright - saturated);
    assert!(f64::from(spurious) < 0.01 * f64::from(usable_total), "{spurious} spurious of {usable_total}");
    assert!(f64::from(outliers) < 0.01 * f64::from(found), "{outliers} centroids beyond 5 sigma of {found}");
}
