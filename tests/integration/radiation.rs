//! Particle hits against the detector: the false-star rate against the flux (issue 15).
//!
//! Frames of the synthetic sky at seeded random attitudes, default camera, with particle hits at
//! fluxes from none to a strong South Atlantic Anomaly pass, detected with and without the
//! particle test ([`DetectionConfig::reject_particles`]). A false star is a clean (usable)
//! detection farther than 1.5 px from every true star. Printed as the table of
//! docs/frames.md, "Radiation":
//! `cargo test --release -p sextant-tests --test integration radiation -- --nocapture`.

use sextant_core::attitude::Attitude;
use sextant_core::catalog::default_synthetic_catalog;
use sextant_core::measure::detect::{detect, flags, DetectionConfig};
use sextant_core::sim::frame::{Extras, FixedPattern, FrameModel};
use sextant_core::sim::radiation::{charge_map, draw_hits, mean_hits, RadiationConfig};
use sextant_core::sim::sky::stars_in_view;

/// Per flux: (hits, false stars with the particle test, without it, true stars flagged
/// PARTICLE, true stars measured with the test, without it).
fn run(flux: f64, frames: u64) -> [u32; 6] {
    let catalog = default_synthetic_catalog().expect("catalog");
    let model = FrameModel::default();
    let pattern = FixedPattern::new(&model);
    let rad = RadiationConfig { enabled: true, ..Default::default() };
    let with = DetectionConfig::default();
    let without = DetectionConfig { reject_particles: false, ..with };
    let mut out = [0u32; 6];
    for k in 0..frames {
        let mut rng = sextant_core::rng::stream(15, &[k]);
        let att = Attitude::random(&mut rng);
        let truth = stars_in_view(&catalog, &model, &att, [0.0; 3], 7.5, 6.0).expect("view");
        let stars: Vec<_> = truth.iter().map(|t| t.pixel_star()).collect();
        let hits = draw_hits(&rad, &model.camera, model.exposure_s, flux, 21, k).expect("hits");
        let charge = charge_map(&hits, &model.camera, rad.diffusion_sigma_px);
        let frame = model
            .render_with(&stars, &pattern, 5, k, Extras { charge_e: charge.as_deref(), ..Default::default() })
            .expect("render");
        out[0] += hits.len() as u32;
        let near_star = |x: f64, y: f64| truth.iter().any(|t| (x - t.x_px).hypot(y - t.y_px) < 1.5);
        for (cfg, false_slot, found_slot) in [(&with, 1, 4), (&without, 2, 5)] {
            let dets = detect(&frame, &model.instrument(), cfg).expect("detect");
            for d in &dets {
                if let Some(s) = d.usable() {
                    if near_star(s.x_px, s.y_px) {
                        out[found_slot] += 1;
                    } else {
                        out[false_slot] += 1;
                    }
                }
                let at_star = near_star(d.peak_px[0] as f64, d.peak_px[1] as f64);
                let at_hit = hits.iter().any(|h| {
                    (h.x_px - d.peak_px[0] as f64).hypot(h.y_px - d.peak_px[1] as f64) < h.length_px / 2.0 + 3.0
                });
                if cfg.reject_particles && d.flags & flags::PARTICLE != 0 && at_star && !at_hit {
                    out[3] += 1;
                }
            }
        }
    }
    out
}

/// Without particles no star is taken for one; with them, the test removes most of the false
/// stars the tracks make and keeps the stars.
#[test]
fn false_stars_against_the_particle_flux() {
    let model = FrameModel::default();
    let frames = 40;
    eprintln!("flux /cm²/s | hits/frame (expected) | false stars/frame with the test | without | stars flagged PARTICLE | stars measured with | without");
    let mut rows = Vec::new();
    for flux in [0.0, 5.0, 50.0, 300.0, 3000.0] {
        let r = run(flux, frames);
        let per = |n: u32| f64::from(n) / frames as f64;
        eprintln!(
            "{flux:>6} | {:.2} ({:.2}) | {:.3} | {:.3} | {} | {} | {}",
            per(r[0]),
            mean_hits(&model.camera, model.exposure_s, flux),
            per(r[1]),
            per(r[2]),
            r[3],
            r[4],
            r[5]
        );
        rows.push((flux, r));
    }
    let (_, none) = rows[0];
    assert_eq!(none[0], 0);
    assert_eq!(none[3], 0, "a star taken for a particle without particles");
    assert_eq!(none[1], none[2], "without particles the test changes nothing");
    assert_eq!(none[4], none[5]);
    for &(flux, r) in &rows[1..] {
        // Stars taken for particles: none but where a track crosses them.
        assert_eq!(r[3], 0, "flux {flux}: {} stars flagged PARTICLE", r[3]);
        // The test keeps at least as many false stars out as it lets in, at every flux with
        // tracks to see, and loses at most 1 % of the stars (those a track lands on).
        assert!(r[1] <= r[2], "flux {flux}: {} false stars with the test, {} without", r[1], r[2]);
        assert!(f64::from(r[4]) >= 0.99 * f64::from(r[5]), "flux {flux}: {} vs {} stars measured", r[4], r[5]);
    }
    // The test removes the dots and the long bright tracks; what is left are short faint tracks
    // (≤ ~3 px, tens of DN) that the PSF (σ 0.66 px, FWHM 1.6 px) can make at their SNR. At the
    // strong flux it removes some (false stars are left to identification: the test below).
    let (_, strong) = rows[4];
    assert!(strong[1] < strong[2], "{} vs {}", strong[1], strong[2]);
}

/// Lost-in-space identification over Hipparcos frames with particle hits: the false stars the
/// tracks leave do not make a wrong attitude, and the solve rate stays.
#[test]
fn lost_in_space_solves_through_particle_hits() {
    use sextant_core::measure::identify::{lost_in_space, Database, IdentifyConfig};
    use sextant_core::measure::observe;
    use sextant_core::measure::wahba::attitude_error_arcsec;
    let catalog = crate::frames::hipparcos();
    let model = FrameModel::default();
    let cam = model.camera;
    let db = Database::build(&catalog, IdentifyConfig::for_camera(cam.half_diagonal_fov_rad(), cam.focal_length_px()));
    let pattern = FixedPattern::new(&model);
    let rad = RadiationConfig { enabled: true, ..Default::default() };
    let frames = 200u64;
    for flux in [0.0, 300.0, 3000.0] {
        let (mut eligible, mut solved, mut wrong, mut observed) = (0u32, 0u32, 0u32, 0usize);
        for k in 0..frames {
            let mut rng = sextant_core::rng::stream(16, &[k]);
            let truth = Attitude::random(&mut rng);
            let stars: Vec<_> = stars_in_view(&catalog, &model, &truth, [0.0; 3], 7.5, 6.0)
                .expect("view")
                .iter()
                .map(|t| t.pixel_star())
                .collect();
            let hits = draw_hits(&rad, &cam, model.exposure_s, flux, 22, k).expect("hits");
            let charge = charge_map(&hits, &cam, rad.diffusion_sigma_px);
            let frame = model
                .render_with(&stars, &pattern, 6, k, Extras { charge_e: charge.as_deref(), ..Default::default() })
                .expect("render");
            let obs = observe(&frame, &model.instrument(), &DetectionConfig::default()).expect("detect");
            observed += obs.len();
            if obs.len() < 4 {
                continue;
            }
            eligible += 1;
            if let Some(id) = lost_in_space(&db, &catalog, &obs) {
                let (cb, roll) = attitude_error_arcsec(&id.solution.attitude, &truth);
                if cb.hypot(roll) < 60.0 {
                    solved += 1;
                } else {
                    wrong += 1;
                }
            }
        }
        eprintln!(
            "lost in space at {flux} particles/cm²/s: {solved} of {eligible} solved, {wrong} wrong, {:.1} stars observed a frame",
            observed as f64 / frames as f64
        );
        assert_eq!(wrong, 0, "flux {flux}: {wrong} wrong attitudes");
        assert!(f64::from(solved) >= 0.98 * f64::from(eligible), "flux {flux}: {solved} of {eligible}");
    }
}
