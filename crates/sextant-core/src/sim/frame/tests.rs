//! Tests of the parent module.

use super::*;
use crate::image::Window;
use crate::sim::window::{RenderWindow, StarTruth};
use crate::window::WindowModel;

fn quiet(model: &mut FrameModel) {
    model.sensor.star_shot_noise = false;
    model.sensor.read_noise_e = 0.0;
}

/// Dark current doubles every `dark_doubling_c`; hot pixels grow with dose and keep the
/// ones already hot; the defaults change nothing.
#[test]
fn dark_current_follows_temperature_and_hot_pixels_grow_with_dose() {
    let fx = SensorEffects { dark_current_e_per_s: 50.0, ..Default::default() };
    assert_eq!(fx.dark_current_now_e_per_s(), 50.0);
    let warm = SensorEffects { sensor_temperature_c: 32.0, ..fx };
    assert!((warm.dark_current_now_e_per_s() - 200.0).abs() < 1e-9);
    let cold = SensorEffects { sensor_temperature_c: 14.0, ..fx };
    assert!((cold.dark_current_now_e_per_s() - 25.0).abs() < 1e-9);
    // A 10 s exposure: 500 e- of dark at 20 °C, 2000 e- at 32 °C: 15 DN more.
    let mut fm = FrameModel { exposure_s: 10.0, effects: fx, ..Default::default() };
    quiet(&mut fm);
    let base = fm.render(&[], &FixedPattern::new(&fm), 1, 0).unwrap().dn[0];
    fm.effects = warm;
    let hot = fm.render(&[], &FixedPattern::new(&fm), 1, 0).unwrap().dn[0];
    assert_eq!(hot - base, 15, "{base} -> {hot}");
    // Dose: 1e-4 + 50 krad x 2e-5 = 1.1e-3 of 1,048,576 pixels, ~1153 (binomial sigma 34).
    let fresh =
        FrameModel { effects: SensorEffects { hot_pixel_fraction: 1e-4, ..Default::default() }, ..Default::default() };
    let dosed = FrameModel { effects: SensorEffects { dose_krad: 50.0, ..fresh.effects }, ..fresh };
    let (a, b) = (FixedPattern::new(&fresh).hot_pixels(&fresh), FixedPattern::new(&dosed).hot_pixels(&dosed));
    let expected = 1.1e-3 * 1_048_576.0;
    assert!((b.len() as f64 - expected).abs() < 5.0 * expected.sqrt(), "{} hot pixels vs {expected}", b.len());
    assert!(a.iter().all(|p| b.contains(p)), "the pixels hot before stay hot");
    let bad =
        FrameModel { effects: SensorEffects { dark_doubling_c: 0.0, ..Default::default() }, ..Default::default() };
    assert!(bad.validate().unwrap_err().to_string().contains("dark_doubling_c"));
}

/// The bytes of a frame do not depend on the threads rendering it, with every path of the
/// pixel loop in use (stars, PRNU, DSNU, hot pixels, stray light, particle charge).
#[test]
fn the_bytes_do_not_depend_on_the_thread_count() {
    let fm = FrameModel {
        effects: SensorEffects {
            prnu_sigma: 0.01,
            dsnu_sigma_e: 20.0,
            hot_pixel_fraction: 1e-4,
            dark_current_e_per_s: 100.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let pattern = FixedPattern::new(&fm);
    let stars: Vec<PixelStar> = (0..40)
        .map(|k| PixelStar {
            x_px: 20.0 + 24.5 * f64::from(k),
            y_px: 1000.0 - 24.3 * f64::from(k),
            flux_dn: 500.0 + 100.0 * f64::from(k),
            // Every third smeared across rows (the bands' edges cross some), one off the edge.
            smear_px: if k % 3 == 0 { [6.0, 9.0] } else { [0.0, 0.0] },
        })
        .chain([PixelStar { x_px: -2.0, y_px: 341.6, flux_dn: 3000.0, smear_px: [4.0, 3.0] }])
        .collect();
    let light: Vec<f32> = (0..1024 * 1024).map(|p| (p % 1024) as f32 * 0.2).collect();
    let mut charge = vec![0.0f32; 1024 * 1024];
    charge[500 * 1024 + 300] = 5_000.0;
    let extras = Extras { light_dn: Some(&light), charge_e: Some(&charge), ..Default::default() };
    let one = fm.render_on(&stars, &pattern, 3, 9, extras, 1).unwrap();
    for threads in [2, 3, 4] {
        assert_eq!(one, fm.render_on(&stars, &pattern, 3, 9, extras, threads).unwrap(), "{threads} threads");
    }
    assert_eq!(one, fm.render_with(&stars, &pattern, 3, 9, extras).unwrap());
    assert_eq!(one, fm.render_on(&stars, &pattern, 3, 9, extras, 0).unwrap(), "all cores");
    // The charge's empty rows skipped: the same bytes.
    let rows: Vec<bool> = (0..1024).map(|v| v == 500).collect();
    let flagged = Extras { charge_rows: Some(&rows), ..extras };
    assert_eq!(one, fm.render_on(&stars, &pattern, 3, 9, flagged, 2).unwrap(), "charge rows");
    // Buffers reused from another frame (other stars) change nothing.
    let mut scratch = RenderScratch::default();
    let other = fm.render_into(&stars[5..], &pattern, 4, 1, Extras::default(), 2, &mut scratch).unwrap();
    scratch.recycle(other);
    assert_eq!(one, fm.render_into(&stars, &pattern, 3, 9, extras, 3, &mut scratch).unwrap(), "reused buffers");
}

/// Faint light (below 1000 e⁻) beside a read noise of 12.2 e⁻ or more is one normal draw of
/// the summed variance, below it the exact Poisson draw and the read noise: either way the
/// frame gains the light's mean and its variance. One million pixels: the mean to 5 × 0.11 e⁻,
/// the variance to 5 × its standard error (√(2/n) of it, 17 e⁻² at 108 e⁻).
#[test]
fn faint_light_with_read_noise_keeps_its_mean_and_variance() {
    assert!(one_draw_for_any_mean(108.0) && one_draw_for_any_mean(12.2) && !one_draw_for_any_mean(12.1));
    let n = 1024 * 1024;
    for read_e in [108.0, 5.0] {
        let mut fm = FrameModel::default();
        fm.sensor.gain_e_per_dn = 1.0;
        fm.sensor.adc_bits = 16;
        fm.sensor.background_dn = 1000.0;
        fm.sensor.read_noise_e = read_e;
        let pattern = FixedPattern::new(&fm);
        let stats = |f: &Frame| {
            let m = f.dn.iter().map(|&d| f64::from(d)).sum::<f64>() / n as f64;
            (m, f.dn.iter().map(|&d| (f64::from(d) - m).powi(2)).sum::<f64>() / n as f64)
        };
        let (m0, v0) = stats(&fm.render(&[], &pattern, 5, 1).unwrap());
        let (m1, v1) = stats(&fm.render_with_background(&[], &pattern, 5, 1, Some(&vec![500.0; n])).unwrap());
        let se_var = (v1 + v0) * (2.0 / n as f64).sqrt();
        assert!((m1 - m0 - 500.0).abs() < 5.0 * (v1 / n as f64).sqrt(), "read {read_e}: {m0} -> {m1}");
        assert!((v1 - v0 - 500.0).abs() < 5.0 * se_var, "read {read_e}: {v0} -> {v1} (se {se_var})");
    }
}

/// A map of zeros changes no byte; a map adds its level to the background, with its shot
/// noise; a map of the wrong size is an error.
#[test]
fn an_extra_background_adds_its_level_and_its_noise() {
    let fm = FrameModel::default();
    let pattern = FixedPattern::new(&fm);
    let n = 1024 * 1024;
    let plain = fm.render(&[], &pattern, 3, 7).unwrap();
    let zeros = fm.render_with_background(&[], &pattern, 3, 7, Some(&vec![0.0; n])).unwrap();
    assert_eq!(plain.dn, zeros.dn);
    let lifted = fm.render_with_background(&[], &pattern, 3, 7, Some(&vec![200.0; n])).unwrap();
    let stats = |f: &Frame| {
        let m = f.dn.iter().map(|&d| f64::from(d)).sum::<f64>() / n as f64;
        let var = f.dn.iter().map(|&d| (f64::from(d) - m).powi(2)).sum::<f64>() / n as f64;
        (m, var)
    };
    let ((m0, v0), (m1, v1)) = (stats(&plain), stats(&lifted));
    // +200 DN; the variance grows by the shot noise of 200 DN x 100 e/DN: 200 / 100 DN².
    assert!((m1 - m0 - 200.0).abs() < 0.05, "{m0} -> {m1}");
    assert!((v1 - v0 - 2.0).abs() < 0.1, "{v0} -> {v1}");
    assert!(fm.render_with_background(&[], &pattern, 3, 7, Some(&[1.0; 10])).is_err());
}

/// The single-precision ADC is `SensorModel::digitize`'s rule: every whole DN of a 16-bit ADC
/// and the floats either side of it, NaN, infinities, zeros and negatives, and clamping at
/// 8, 10 and 12 bits.
#[test]
fn the_single_precision_adc_floors_and_clamps() {
    let sensor = SensorModel { adc_bits: 16, ..Default::default() };
    let (g, max) = (sensor.gain_e_per_dn as f32, sensor.adc_max_dn() as f32);
    let mut values = vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0, 0.0, -1.0, 1e-30, 1e12];
    for k in 0..=70_000u32 {
        let dn = k as f32;
        // Whole numbers of DN, and the floats just below and above them.
        for x in [dn, f32::from_bits(dn.to_bits().saturating_sub(1)), f32::from_bits(dn.to_bits() + 1), dn + 0.5] {
            values.push(x * g);
        }
    }
    // `SensorModel::digitize`'s branches on the single-precision quotient.
    let digitize = |e: f32, max: f32| {
        let dn = e / g;
        if dn >= max {
            max as u16
        } else if dn > 0.0 {
            dn as u16
        } else {
            0
        }
    };
    for e in values {
        assert_eq!(adc(e, g, max), digitize(e, max), "{e} e-");
    }
    for bits in [8, 10, 12] {
        let s = SensorModel { adc_bits: bits, ..Default::default() };
        let max = s.adc_max_dn() as f32;
        for e in [1e9, 1023.99 * g, 1024.0 * g, 255.5 * g, -5.0, f32::NAN] {
            assert_eq!(adc(e, g, max), digitize(e, max), "{e} e- at {bits} bits");
        }
    }
}

/// With the frame-only effects off, a star's pixels are the window model's.
#[test]
fn matches_the_window_model() {
    let mut fm = FrameModel::default();
    quiet(&mut fm);
    let star = PixelStar { x_px: 400.27, y_px: 611.81, flux_dn: 3000.0, smear_px: [0.0, 0.0] };
    let frame = fm.render(&[star], &FixedPattern::new(&fm), 1, 0).unwrap();
    let wm = WindowModel { sensor: fm.sensor, ..WindowModel::default() };
    let mut expected = Window::zeros(7);
    // The window's centre pixel is the star's nearest pixel (400, 612).
    wm.expected_star_dn(&StarTruth { x_px: 3.27, y_px: 2.81, flux_dn: 3000.0 }, &mut expected);
    for v in 0..7 {
        for u in 0..7 {
            let want = fm.sensor.digitize((expected.at(u, v) + fm.sensor.background_dn) * fm.sensor.gain_e_per_dn);
            let got = f64::from(frame.at(397 + u, 609 + v));
            // f32 accumulation may move a value sitting on a DN boundary by one count.
            assert!((got - want).abs() <= 1.0, "({u},{v}): {got} vs {want}");
        }
    }
}

#[test]
fn flux_is_conserved_and_smear_spreads_it() {
    let mut fm = FrameModel::default();
    quiet(&mut fm);
    fm.sensor.background_dn = 0.0;
    fm.sensor.adc_bits = 16;
    let pattern = FixedPattern::new(&fm);
    for smear in [[0.0, 0.0], [6.0, 2.0]] {
        let star = PixelStar { x_px: 500.4, y_px: 300.6, flux_dn: 20_000.0, smear_px: smear };
        let f = fm.render(&[star], &pattern, 3, 0).unwrap();
        let total: f64 = f.dn.iter().map(|&d| f64::from(d)).sum();
        // Each pixel floors away < 1 DN: ~121 pixels (more when smeared) lose < 0.5 DN each.
        assert!((total - 20_000.0).abs() < 150.0, "smear {smear:?}: total {total}");
        let peak = *f.dn.iter().max().unwrap();
        if smear[0] > 0.0 {
            assert!(peak < 2500, "smeared peak {peak}");
        } else {
            assert!(peak > 3500, "sharp peak {peak}");
        }
    }
}

#[test]
fn defocus_spreads_the_star_and_keeps_its_centre() {
    let mut fm = FrameModel { defocus_radius_px: 2.0, render_half_px: 7, ..Default::default() };
    quiet(&mut fm);
    fm.sensor.background_dn = 0.0;
    fm.sensor.adc_bits = 16;
    let star = PixelStar { x_px: 200.3, y_px: 700.8, flux_dn: 20_000.0, smear_px: [0.0, 0.0] };
    let f = fm.render(&[star], &FixedPattern::new(&fm), 3, 0).unwrap();
    let (mut total, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for v in 690..712 {
        for u in 190..212 {
            let d = f64::from(f.at(u, v)) + 0.5; // undo the floor's mean loss
            total += d;
            sx += d * u as f64;
            sy += d * v as f64;
        }
    }
    assert!((total / 20_000.0 - 1.0).abs() < 0.02, "{total}");
    // The +0.5 DN per pixel pulls the CoG towards the patch centre (200.5, 700.5) by ~0.003.
    assert!((sx / total - 200.3).abs() < 0.006 && (sy / total - 700.8).abs() < 0.006, "{} {}", sx / total, sy / total);
    let peak = *f.dn.iter().max().unwrap();
    assert!(peak < 1600, "a 2 px defocus lowers the 4,500 DN focused peak to ~1,400: {peak}");
    assert!(FrameModel { defocus_radius_px: 5.0, ..Default::default() }.validate().is_err());
}

#[test]
fn same_seed_same_bytes_and_frames_differ() {
    let fm = FrameModel {
        effects: SensorEffects { prnu_sigma: 0.01, hot_pixel_fraction: 1e-4, ..Default::default() },
        ..Default::default()
    };
    let pattern = FixedPattern::new(&fm);
    let stars = [PixelStar { x_px: 100.0, y_px: 100.0, flux_dn: 500.0, smear_px: [0.0, 0.0] }];
    let a = fm.render(&stars, &pattern, 9, 4).unwrap();
    let b = fm.render(&stars, &FixedPattern::new(&fm), 9, 4).unwrap();
    assert_eq!(a, b);
    let c = fm.render(&stars, &pattern, 9, 5).unwrap();
    assert_ne!(a, c);
}

#[test]
fn hot_pixels_are_fixed_and_bright() {
    let fm =
        FrameModel { effects: SensorEffects { hot_pixel_fraction: 2e-4, ..Default::default() }, ..Default::default() };
    let pattern = FixedPattern::new(&fm);
    let hot = pattern.hot_pixels(&fm);
    // 2e-4 of 1,048,576 = 210 expected; Poisson sd 14.5.
    assert!((150..270).contains(&hot.len()), "{}", hot.len());
    let f = fm.render(&[], &pattern, 1, 0).unwrap();
    for &(u, v) in &hot {
        assert!(f.at(u, v) > 200, "hot pixel ({u},{v}) = {}", f.at(u, v));
    }
}

#[test]
fn bad_models_and_stars_are_handled() {
    let fm = FrameModel { exposure_s: 0.0, ..Default::default() };
    assert!(fm.render(&[], &FixedPattern::new(&fm), 1, 0).is_err());
    let fm = FrameModel { effects: SensorEffects { prnu_sigma: f64::NAN, ..Default::default() }, ..Default::default() };
    assert!(fm.validate().is_err());
    // NaN stars and stars far outside contribute nothing, and do not panic.
    let fm = FrameModel::default();
    let stars = [
        PixelStar { x_px: f64::NAN, y_px: 3.0, flux_dn: 100.0, smear_px: [0.0, 0.0] },
        PixelStar { x_px: -1e9, y_px: 1e9, flux_dn: 100.0, smear_px: [0.0, 0.0] },
        PixelStar { x_px: 5.0, y_px: 5.0, flux_dn: f64::INFINITY, smear_px: [0.0, 0.0] },
        PixelStar { x_px: -1e300, y_px: 1e300, flux_dn: 100.0, smear_px: [3.0, 1.0] },
        PixelStar { x_px: 500.0, y_px: 500.0, flux_dn: 100.0, smear_px: [f64::NAN, 1.0] },
        PixelStar { x_px: -1e12, y_px: 500.0, flux_dn: 100.0, smear_px: [2e12, 0.0] },
    ];
    let f = fm.render(&stars, &FixedPattern::new(&fm), 1, 0).unwrap();
    let g = fm.render(&[], &FixedPattern::new(&fm), 1, 0).unwrap();
    assert_eq!(f, g);
}
