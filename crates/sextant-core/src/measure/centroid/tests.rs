//! Unit tests of the centroiding algorithms.

use super::*;
use crate::sim::window::{RenderWindow, StarTruth};

fn noise_free(truth: StarTruth) -> (Window, WindowModel) {
    let mut m = WindowModel::default();
    m.sensor.star_shot_noise = false;
    m.sensor.read_noise_e = 0.0;
    let mut w = Window::zeros(7);
    m.expected_star_dn(&truth, &mut w);
    for d in w.pixels_mut() {
        *d += m.sensor.background_dn;
    }
    (w, m)
}

#[test]
fn names_round_trip_and_errors_list_valid_names() {
    for a in AlgorithmId::ALL {
        assert_eq!(a.name().parse::<AlgorithmId>().unwrap(), a);
        if let Some(l) = a.paper_label() {
            assert_eq!(l.parse::<AlgorithmId>().unwrap(), a);
        }
    }
    let e = "centroid".parse::<AlgorithmId>().unwrap_err().to_string();
    assert!(e.contains("'centroid'") && e.contains("gauss_fit") && e.contains("fast_gauss"), "{e}");
    assert_eq!(AlgorithmId::parse_list("all").unwrap().len(), 7);
    assert_eq!(AlgorithmId::parse_list("cog, ALG-6,cog").unwrap(), vec![AlgorithmId::Cog, AlgorithmId::GaussFit]);
    assert!(AlgorithmId::parse_list(" , ").is_err());
    assert!(AlgorithmId::parse_list("cog,nope").is_err());
}

/// The shape fit recovers a noise-free star (model = data up to the 10x10 vs 4x4 sub-grid)
/// to better than 1e-3 px, over positions across the central pixel.
#[test]
fn gauss_fit_recovers_noise_free_windows() {
    for &(x, y) in &[(3.0, 3.0), (2.51, 3.49), (3.37, 2.72), (3.49, 3.49), (2.8, 3.1)] {
        let (w, m) = noise_free(StarTruth { x_px: x, y_px: y, flux_dn: 2000.0 });
        let cfg = CentroidConfig::for_model(&m);
        let c = centroid(AlgorithmId::GaussFit, &w, &cfg).unwrap();
        assert!((c.x_px - x).abs() < 1e-3 && (c.y_px - y).abs() < 1e-3, "{x},{y}: {c:?}");
        // The 4x4 sub-grid model is ~0.6 % more peaked than the 10x10 data (midpoint rule,
        // h²/24σ² per axis), which the fit absorbs as ~0.5 % less flux: the paper's model.
        assert!((c.flux_dn / 2000.0 - 1.0).abs() < 1e-2, "{c:?}");
        let mut cfg5 = cfg;
        cfg5.gauss_fit.fit_sigma = true;
        let c = centroid(AlgorithmId::GaussFit, &w, &cfg5).unwrap();
        assert!((c.x_px - x).abs() < 1e-3 && (c.y_px - y).abs() < 1e-3, "sigma free {x},{y}: {c:?}");
    }
}

#[test]
fn fast_gauss_is_nearly_unbiased_on_noise_free_windows() {
    for &(x, y) in &[(3.0, 3.0), (2.51, 3.49), (3.37, 2.72), (3.25, 3.25)] {
        let (w, m) = noise_free(StarTruth { x_px: x, y_px: y, flux_dn: 2000.0 });
        let c = centroid(AlgorithmId::FastGauss, &w, &CentroidConfig::for_model(&m)).unwrap();
        assert!((c.x_px - x).abs() < 2e-3 && (c.y_px - y).abs() < 2e-3, "{x},{y}: {c:?}");
    }
}

/// Every algorithm finds a centred star exactly at the centre (symmetry).
#[test]
fn centred_star_is_found_at_the_centre() {
    let (w, m) = noise_free(StarTruth { x_px: 3.0, y_px: 3.0, flux_dn: 3000.0 });
    let cfg = CentroidConfig::for_model(&m);
    for a in AlgorithmId::ALL {
        let c = centroid(a, &w, &cfg).unwrap();
        assert!((c.x_px - 3.0).abs() < 1e-6 && (c.y_px - 3.0).abs() < 1e-6, "{a}: {c:?}");
    }
}

#[test]
fn brightness_definitions_follow_the_paper() {
    let (w, m) = noise_free(StarTruth { x_px: 3.2, y_px: 2.9, flux_dn: 1000.0 });
    let cfg = CentroidConfig::for_model(&m);
    let bg = edge_background(&w);
    let inner: f64 = (1..6).flat_map(|v| (1..6).map(move |u| (u, v))).map(|(u, v)| w.at(u, v) - bg.mean_dn).sum();
    let t = bg.threshold_dn(3.5);
    let thr: f64 = (1..6)
        .flat_map(|v| (1..6).map(move |u| (u, v)))
        .map(|(u, v)| w.at(u, v))
        .filter(|&d| d > t)
        .map(|d| d - bg.mean_dn)
        .sum();
    let get = |a| centroid(a, &w, &cfg).unwrap().flux_dn;
    assert!((get(AlgorithmId::Cog) - inner).abs() < 1e-9);
    assert!((get(AlgorithmId::Iwcog) - inner).abs() < 1e-9);
    assert!((get(AlgorithmId::Iwc) - inner).abs() < 1e-9);
    assert!((get(AlgorithmId::CogThreshold) - thr).abs() < 1e-9);
    assert!((get(AlgorithmId::IwcThreshold) - thr).abs() < 1e-9);
}

#[test]
fn ldl3_solves_and_rejects_indefinite_matrices() {
    let a = [4.0, 1.0, 0.5, 3.0, 0.25, 2.0];
    let m = nalgebra::Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, 0.25, 0.5, 0.25, 2.0);
    let x = Ldl3::new(a).unwrap().solve([1.0, -2.0, 0.5]);
    let r = m * nalgebra::Vector3::new(x[0], x[1], x[2]) - nalgebra::Vector3::new(1.0, -2.0, 0.5);
    assert!(r.norm() < 1e-14, "{r}");
    assert!(Ldl3::new([1.0, 2.0, 0.0, 1.0, 0.0, 1.0]).is_none());
    assert!(Ldl3::new([0.0, 0.0, 0.0, 1.0, 0.0, 1.0]).is_none());
    assert!(Ldl3::new([1.0, 0.0, 0.0, 1.0, 0.0, f64::NAN]).is_none());
}

#[test]
fn empty_window_fails_with_types() {
    let w = Window::from_pixels(7, vec![56.0; 49]).unwrap();
    let cfg = CentroidConfig::default();
    assert!(matches!(
        centroid(AlgorithmId::CogThreshold, &w, &cfg),
        Err(CentroidFailure::NoPixelAboveThreshold { .. })
    ));
    assert!(matches!(
        centroid(AlgorithmId::IwcThreshold, &w, &cfg),
        Err(CentroidFailure::NoPixelAboveThreshold { .. })
    ));
    for a in [AlgorithmId::Cog, AlgorithmId::Iwcog, AlgorithmId::Iwc] {
        assert!(matches!(centroid(a, &w, &cfg), Err(CentroidFailure::NonPositiveFlux { .. })), "{a}");
    }
    // The fits find no star: they must fail, not return NaN.
    for a in [AlgorithmId::GaussFit, AlgorithmId::FastGauss] {
        match centroid(a, &w, &cfg) {
            Err(_) => {}
            Ok(c) => assert!(c.x_px.is_finite() && c.y_px.is_finite() && c.flux_dn > 0.0, "{a}: {c:?}"),
        }
    }
}

#[test]
fn negative_window_fails() {
    // A "hole": centre below the background.
    let mut px = vec![100.0; 49];
    px[24] = 0.0;
    let w = Window::from_pixels(7, px).unwrap();
    let cfg = CentroidConfig::default();
    for a in AlgorithmId::ALL {
        let r = centroid(a, &w, &cfg);
        assert!(r.is_err(), "{a}: {r:?}");
    }
    // The fits' own failure kind: the least-squares flux would be negative.
    assert!(matches!(centroid(AlgorithmId::GaussFit, &w, &cfg), Err(CentroidFailure::NonPositiveFlux { .. })));
    assert!(matches!(centroid(AlgorithmId::FastGauss, &w, &cfg), Err(CentroidFailure::NonPositiveFlux { .. })));
}

#[test]
fn fit_to_a_star_beyond_the_edge_finds_no_star() {
    // Only the far wing of a star 2 px outside reaches the window and lifts the ring: the
    // best fit has no positive flux.
    let (w, m) = noise_free(StarTruth { x_px: -2.0, y_px: 3.0, flux_dn: 60_000.0 });
    let r = centroid(AlgorithmId::GaussFit, &w, &CentroidConfig::for_model(&m));
    assert!(matches!(r, Err(CentroidFailure::NonPositiveFlux { .. })), "{r:?}");
}

/// Near the detection limit some fits wander off the window: typed `FitDiverged`, found in
/// the first seeded magnitude-7 windows (the search is deterministic).
#[test]
fn faint_fits_that_leave_the_window_diverge() {
    let m = WindowModel::default();
    let cfg = CentroidConfig::for_model(&m);
    let mut w = Window::zeros(7);
    let mut kinds = std::collections::BTreeSet::new();
    for run in 0..3000 {
        crate::montecarlo::simulate_window(&m, 3, 7.0, run, &mut w);
        for a in [AlgorithmId::GaussFit, AlgorithmId::FastGauss] {
            match centroid(a, &w, &cfg) {
                Err(f) => {
                    kinds.insert((a, f.kind()));
                }
                Ok(c) => assert!(c.x_px.is_finite() && c.y_px.is_finite() && c.flux_dn > 0.0),
            }
        }
    }
    for a in [AlgorithmId::GaussFit, AlgorithmId::FastGauss] {
        assert!(kinds.contains(&(a, "fit_diverged")), "{a}: {kinds:?}");
    }
    assert!(kinds.contains(&(AlgorithmId::GaussFit, "fit_not_converged")), "{kinds:?}");
}

#[test]
fn invalid_windows_are_rejected() {
    let cfg = CentroidConfig::default();
    let mut px = vec![56.0; 49];
    px[10] = f64::NAN;
    let nan = Window::from_pixels(7, px).unwrap();
    let even = Window::from_pixels(6, vec![56.0; 36]).unwrap();
    let tiny = Window::from_pixels(3, vec![56.0; 9]).unwrap();
    let mut px = vec![56.0; 49];
    px[48] = f64::NAN; // the last pixel, outside the 4-wide chunks
    let nan_tail = Window::from_pixels(7, px).unwrap();
    let mut px = vec![56.0; 49];
    px[20] = f64::NEG_INFINITY;
    let inf = Window::from_pixels(7, px).unwrap();
    for a in AlgorithmId::ALL {
        for w in [&nan, &even, &tiny, &nan_tail, &inf] {
            assert_eq!(centroid(a, w, &cfg), Err(CentroidFailure::InvalidWindow), "{a}");
        }
    }
}

#[test]
fn fit_not_converging_is_reported() {
    let (w, m) = noise_free(StarTruth { x_px: 3.3, y_px: 2.7, flux_dn: 1500.0 });
    let mut cfg = CentroidConfig::for_model(&m);
    cfg.gauss_fit.max_iterations = 1;
    cfg.gauss_fit.tolerance_px = 1e-12;
    assert_eq!(centroid(AlgorithmId::GaussFit, &w, &cfg), Err(CentroidFailure::FitNotConverged { iterations: 1 }));
}

#[test]
fn iwc_clamp_option_changes_weights_only_for_negative_pixels() {
    // Ring at 56; one negative pixel inside on the left, star on the right.
    let (mut w, m) = noise_free(StarTruth { x_px: 3.3, y_px: 3.0, flux_dn: 800.0 });
    w.pixels_mut()[3 * 7 + 1] = 20.0; // I' = -36.8
    let mut cfg = CentroidConfig::for_model(&m);
    let as_written = centroid(AlgorithmId::Iwc, &w, &cfg).unwrap();
    cfg.iwc_clamp_negative = true;
    let clamped = centroid(AlgorithmId::Iwc, &w, &cfg).unwrap();
    assert!(as_written.x_px < clamped.x_px, "{as_written:?} vs {clamped:?}");
    assert_eq!(as_written.flux_dn, clamped.flux_dn);
}

#[test]
fn saturated_star_still_fits() {
    let mut m = WindowModel::default();
    m.sensor.star_shot_noise = false;
    m.sensor.read_noise_e = 0.0;
    let truth = StarTruth { x_px: 3.2, y_px: 3.1, flux_dn: m.sensor.flux_dn(0.0) };
    let mut w = Window::zeros(7);
    m.expected_star_dn(&truth, &mut w);
    for d in w.pixels_mut() {
        *d = (*d + 56.84).min(1023.0);
    }
    let c = centroid(AlgorithmId::GaussFit, &w, &CentroidConfig::for_model(&m)).unwrap();
    // Saturated pixels are excluded; the wings still hold the position.
    assert!((c.x_px - 3.2).abs() < 0.01 && (c.y_px - 3.1).abs() < 0.01, "{c:?}");
}
