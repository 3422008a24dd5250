//! Stray light and blinding from the Sun, the Moon and the Earth.
//!
//! # Model (documented once here; `docs/frames.md`, "Bright bodies")
//! - **Stray light**: a body at angle θ < 90° from a pixel's line of sight adds
//!   `edge_dn · (α / θ)^slope · cos θ / cos α` DN to that pixel's mean signal, α the body's
//!   exclusion half-angle ([`ExclusionConfig`]): `edge_dn` when the body sits on the cone's edge,
//!   growing towards it, and fading to nothing as the body goes behind the aperture plane (the
//!   cosine; nothing at all beyond 90°).
//!   For the Earth θ is counted from its limb (with the atmosphere margin), as its cone is. A
//!   power law in the off-axis angle is the usual shape of a baffle's point-source transmittance;
//!   `slope` (default 3) and the three `*_edge_dn` are the model's parameters. The map varies over
//!   degrees, so it is evaluated every [`GRID_PX`] pixels and interpolated bilinearly (along a
//!   row, a straight line over each grid cell; rows in bands over threads with [`glare_dn_on`]).
//!   [`glare_field`] keeps the grid and the blinded spans and makes any row on demand
//!   ([`GlareField::row`]): the renderer draws the light row by row without a map.
//! - **Blinding**: a Sun or Moon whose disc reaches the image saturates the pixels within its
//!   disc radius plus `bloom_radius_px`, and the columns through that disc (charge bloom along
//!   the readout columns); the Earth's disc saturates every pixel whose line of sight meets it.
//! - The Sun gives nothing while the spacecraft is in the Earth's shadow; the Earth's disc and glare
//!   are those of its day side whatever the phase (the night side's airglow and city lights are
//!   not modelled).
//!
//! The extra signal enters [`crate::sim::frame::FrameModel::render_with_background`] as a mean
//! added to the background, with its shot noise (always, whatever the background's switch), so a
//! glared frame is noisier where it is brighter.

use crate::camera::Camera;
use crate::error::{check, Result};
use crate::world::solar_system::ExclusionConfig;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Grid step of the stray-light map, pixels.
pub const GRID_PX: usize = 32;
/// Angular radius of the Sun seen from 1 au, rad (959.63″).
pub const SUN_RADIUS_RAD: f64 = 959.63 / 206_264.806;
/// Mean angular radius of the Moon from the Earth's centre, rad (0.259°).
pub const MOON_RADIUS_RAD: f64 = 0.259 * std::f64::consts::PI / 180.0;

/// The simulator's stray-light and blinding settings. Off by default.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct GlareConfig {
    /// Render stray light and blinding (needs the simulator's `environment`). Default false.
    pub enabled: bool,
    /// Stray light from the Sun at the edge of its exclusion cone, DN per pixel. Default 100.
    pub sun_edge_dn: f64,
    /// From the Moon at the edge of its cone, DN per pixel. Default 20.
    pub moon_edge_dn: f64,
    /// From the Earth at the edge of its limb cone, DN per pixel. Default 50.
    pub earth_edge_dn: f64,
    /// Power-law slope of the stray light in the off-axis angle. Default 3.
    pub slope: f64,
    /// Saturated margin around a Sun or Moon in the field, pixels. Default 30.
    pub bloom_radius_px: f64,
}

impl Default for GlareConfig {
    fn default() -> Self {
        GlareConfig {
            enabled: false,
            sun_edge_dn: 100.0,
            moon_edge_dn: 20.0,
            earth_edge_dn: 50.0,
            slope: 3.0,
            bloom_radius_px: 30.0,
        }
    }
}

impl GlareConfig {
    /// Reject negative or non-finite levels and slopes.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("glare.sun_edge_dn", self.sun_edge_dn),
            ("glare.moon_edge_dn", self.moon_edge_dn),
            ("glare.earth_edge_dn", self.earth_edge_dn),
            ("glare.bloom_radius_px", self.bloom_radius_px),
        ] {
            check(v.is_finite() && v >= 0.0, field, v, "finite and >= 0")?;
        }
        check(self.slope.is_finite() && (0.5..=10.0).contains(&self.slope), "glare.slope", self.slope, "0.5..=10")
    }
}

/// The bodies as the camera sees them: unit directions in the sensor frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlareSources {
    /// The Sun's direction, `None` while eclipsed.
    pub sun_sensor: Option<Vector3<f64>>,
    /// The Moon's direction.
    pub moon_sensor: Vector3<f64>,
    /// The Earth's centre and its angular radius with the atmosphere margin, rad.
    pub earth_sensor: (Vector3<f64>, f64),
}

/// The extra mean signal of every pixel (row-major, DN), or `None` when no pixel gets as much as
/// 0.01 DN and nothing is blinded (the common case: the frame is rendered as without glare).
/// `full_scale_dn` is what saturates (the ADC's maximum).
pub fn glare_dn(
    camera: &Camera,
    cfg: &GlareConfig,
    cones: &ExclusionConfig,
    src: &GlareSources,
    full_scale_dn: f64,
) -> Result<Option<Vec<f32>>> {
    glare_dn_on(camera, cfg, cones, src, full_scale_dn, 1)
}

/// [`glare_dn`] with its fill on `threads` threads (0: the machine's cores, at most 4); the
/// map does not depend on it.
pub fn glare_dn_on(
    camera: &Camera,
    cfg: &GlareConfig,
    cones: &ExclusionConfig,
    src: &GlareSources,
    full_scale_dn: f64,
    threads: usize,
) -> Result<Option<Vec<f32>>> {
    let mut out = Vec::new();
    Ok(glare_dn_into(camera, cfg, cones, src, full_scale_dn, threads, &mut out)?.then_some(out))
}

/// [`glare_dn_on`] into `out` (resized to the frame; a renderer reuses it from frame to frame):
/// `true` when there is glare, `false` (and `out` left as it was) when there is none.
pub fn glare_dn_into(
    camera: &Camera,
    cfg: &GlareConfig,
    cones: &ExclusionConfig,
    src: &GlareSources,
    full_scale_dn: f64,
    threads: usize,
    out: &mut Vec<f32>,
) -> Result<bool> {
    let Some(field) = glare_field(camera, cfg, cones, src, full_scale_dn)? else {
        return Ok(false);
    };
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    // Every pixel is written below (each row whole).
    out.resize(w * h, 0.0);
    let threads = if threads == 0 { crate::sim::rows::render_threads(h) } else { threads };
    crate::sim::rows::for_each_row(out, w, threads, &|v, line| field.row(v, line));
    Ok(true)
}

/// The stray light and blinding of a frame, row by row: [`glare_dn`]'s map without the map. The
/// renderer takes it in place of the map ([`crate::sim::frame::Extras::light_field`]) and makes
/// each row as it draws it, so no 4 MiB map is written and read back (the simulator's still
/// frame with every effect: 8.2 and 8.7 ms with the map, 6.6 ms without, single runs minutes
/// apart).
#[derive(Clone, Debug, PartialEq)]
pub struct GlareField {
    width: usize,
    /// The coarse grid's nodes (columns `us`, rows `vs`) and their stray light, DN.
    us: Vec<usize>,
    vs: Vec<usize>,
    grid: Vec<f64>,
    /// Saturated spans per row, `[u_lo, u_hi)`: the Sun's and the Moon's discs with their bloom
    /// and bloom columns, the Earth's disc.
    blind: Vec<Vec<(usize, usize)>>,
    full: f32,
}

/// The frame's [`GlareField`], or `None` when no pixel gets as much as 0.01 DN and nothing is
/// blinded ([`glare_dn`]'s case for `None`).
pub fn glare_field(
    camera: &Camera,
    cfg: &GlareConfig,
    cones: &ExclusionConfig,
    src: &GlareSources,
    full_scale_dn: f64,
) -> Result<Option<GlareField>> {
    cfg.validate()?;
    cones.validate()?;
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let stray = |d: &Vector3<f64>| -> f64 {
        let term = |edge_dn: f64, half_deg: f64, theta: f64| {
            let alpha = half_deg.to_radians();
            if edge_dn <= 0.0 || alpha <= 0.0 {
                return 0.0;
            }
            if theta >= std::f64::consts::FRAC_PI_2 {
                return 0.0;
            }
            // Inside 0.1° of the source the law is capped (the disc itself is blinding's).
            let theta = theta.max(0.1f64.to_radians());
            edge_dn * (alpha / theta).powf(cfg.slope) * theta.cos() / alpha.cos()
        };
        let mut dn = term(cfg.moon_edge_dn, cones.moon_half_angle_deg, d.angle(&src.moon_sensor));
        if let Some(sun) = src.sun_sensor {
            dn += term(cfg.sun_edge_dn, cones.sun_half_angle_deg, d.angle(&sun));
        }
        let (earth, radius) = src.earth_sensor;
        dn += term(cfg.earth_edge_dn, cones.earth_limb_half_angle_deg, d.angle(&earth) - radius);
        dn.min(full_scale_dn)
    };
    // The coarse grid, nodes at 0, GRID_PX, ... and the last pixel.
    let nodes = |n: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (0..n).step_by(GRID_PX).collect();
        if *v.last().unwrap_or(&0) != n - 1 {
            v.push(n - 1);
        }
        v
    };
    let (us, vs) = (nodes(w), nodes(h));
    let mut grid = vec![0.0f64; us.len() * vs.len()];
    let mut peak = 0.0f64;
    for (j, &v) in vs.iter().enumerate() {
        for (i, &u) in us.iter().enumerate() {
            let d = camera.unproject([u as f64, v as f64])?.into_inner();
            let g = stray(&d);
            grid[j * us.len() + i] = g;
            peak = peak.max(g);
        }
    }
    // Blinding: discs (and bloom columns) of the Sun and the Moon that reach the image, the
    // Earth's disc.
    let f = camera.focal_length_px();
    let mut discs: Vec<([f64; 2], f64)> = Vec::new();
    for (dir, radius) in [(src.sun_sensor, SUN_RADIUS_RAD), (Some(src.moon_sensor), MOON_RADIUS_RAD)] {
        let Some(dir) = dir else { continue };
        if let Some(uv) = camera.project(&dir) {
            let r_px = radius * f + cfg.bloom_radius_px;
            let near = uv[0] > -r_px && uv[1] > -r_px && uv[0] < w as f64 + r_px && uv[1] < h as f64 + r_px;
            if near {
                discs.push((uv, r_px));
            }
        }
    }
    let (earth, earth_radius) = src.earth_sensor;
    let earth_in_field = earth.angle(&Vector3::z()) - earth_radius < camera.half_diagonal_fov_rad();
    if peak < 0.01 && discs.is_empty() && !earth_in_field {
        return Ok(None);
    }
    let mut blind: Vec<Vec<(usize, usize)>> = vec![Vec::new(); h];
    for (uv, r_px) in &discs {
        let (u_lo, u_hi) = ((uv[0] - r_px).floor().max(0.0) as usize, ((uv[0] + r_px).ceil().max(0.0) as usize).min(w));
        // The bloom columns through the disc, the whole height.
        let (c_lo, c_hi) = (
            (uv[0] - (r_px - cfg.bloom_radius_px).max(1.0)).floor().max(0.0) as usize,
            ((uv[0] + (r_px - cfg.bloom_radius_px).max(1.0)).ceil().max(0.0) as usize).min(w),
        );
        for (v, spans) in blind.iter_mut().enumerate() {
            if c_lo < c_hi {
                spans.push((c_lo, c_hi));
            }
            let dv = v as f64 - uv[1];
            if dv.abs() > *r_px {
                continue;
            }
            // The disc's pixels on this row: a run (the disc is convex), from its first to its last.
            let in_disc = |u: &usize| (*u as f64 - uv[0]).hypot(dv) <= *r_px;
            if let (Some(a), Some(b)) = ((u_lo..u_hi).find(in_disc), (u_lo..u_hi).rfind(in_disc)) {
                spans.push((a, b + 1));
            }
        }
    }
    if earth_in_field {
        // Inside or outside at the grid's nodes; cells whose corners agree are filled or left
        // whole, the others (along the limb) tested pixel by pixel.
        let inside = |u: usize, v: usize| -> Result<bool> {
            Ok(camera.unproject([u as f64, v as f64])?.into_inner().angle(&earth) < earth_radius)
        };
        let mut node_in = vec![false; us.len() * vs.len()];
        for (j, &v) in vs.iter().enumerate() {
            for (i, &u) in us.iter().enumerate() {
                node_in[j * us.len() + i] = inside(u, v)?;
            }
        }
        for j in 0..vs.len() - 1 {
            for i in 0..us.len() - 1 {
                let corners = [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)].map(|(a, b)| node_in[b * us.len() + a]);
                // Cells own their lower and left edges; the last ones their far edges too.
                let v_end = if j + 2 == vs.len() { vs[j + 1] + 1 } else { vs[j + 1] };
                let u_stop = if i + 2 == us.len() { us[i + 1] + 1 } else { us[i + 1] };
                if corners.iter().all(|c| !c) {
                    continue;
                }
                let all = corners.iter().all(|c| *c);
                for (v, spans) in blind.iter_mut().enumerate().take(v_end).skip(vs[j]) {
                    if all {
                        spans.push((us[i], u_stop));
                        continue;
                    }
                    for u in us[i]..u_stop {
                        if inside(u, v)? {
                            spans.push((u, u + 1));
                        }
                    }
                }
            }
        }
    }
    Ok(Some(GlareField { width: w, us, vs, grid, blind, full: full_scale_dn as f32 }))
}

impl GlareField {
    /// Row `v` of the map into `line` (the frame's width): the grid interpolated bilinearly, a
    /// straight line over each cell along the row, then the blinded spans at full scale.
    pub fn row(&self, v: usize, line: &mut [f32]) {
        let (us, vs, grid) = (&self.us, &self.vs, &self.grid);
        let nu = us.len();
        let jv = (v / GRID_PX).min(vs.len().saturating_sub(2));
        let jn = (jv + 1).min(vs.len() - 1);
        let (v0, v1) = (vs[jv], vs[jn]);
        let tv = if v1 > v0 { (v - v0) as f64 / (v1 - v0) as f64 } else { 0.0 };
        let at = |i: usize| grid[jv * nu + i] + (grid[jn * nu + i] - grid[jv * nu + i]) * tv;
        if nu == 1 {
            line.fill(at(0) as f32);
        } else {
            for iu in 0..nu - 1 {
                let (u0, u1) = (us[iu], us[iu + 1]);
                let (a, b) = (at(iu), at(iu + 1));
                let slope = (b - a) / (u1 - u0) as f64;
                let end = if iu + 2 == nu { u1 + 1 } else { u1 };
                // An i32 count: its conversion vectorises, a usize's does not (the same values).
                for (px, k) in line[u0..end].iter_mut().zip(0i32..) {
                    *px = (a + slope * f64::from(k)) as f32;
                }
            }
        }
        debug_assert_eq!(line.len(), self.width);
        for &(lo, hi) in &self.blind[v] {
            line[lo..hi].fill(self.full);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(az_deg: f64, off_deg: f64) -> Vector3<f64> {
        // `off_deg` from the boresight (+z), towards azimuth `az_deg` from +x.
        let (o, a) = (off_deg.to_radians(), az_deg.to_radians());
        Vector3::new(o.sin() * a.cos(), o.sin() * a.sin(), o.cos())
    }

    fn far() -> GlareSources {
        GlareSources {
            sun_sensor: Some(dir(0.0, 150.0)),
            moon_sensor: dir(90.0, 150.0),
            earth_sensor: (dir(180.0, 170.0), 0.3),
        }
    }

    #[test]
    fn bodies_far_from_the_field_add_nothing() {
        let cam = Camera::default();
        let cfg = GlareConfig { enabled: true, ..Default::default() };
        let g = glare_dn(&cam, &cfg, &ExclusionConfig::default(), &far(), 1023.0).unwrap();
        assert!(g.is_none());
    }

    #[test]
    fn the_sun_at_the_cone_edge_gives_the_edge_level_growing_towards_it() {
        let cam = Camera::default();
        let cfg = GlareConfig { enabled: true, ..Default::default() };
        let src = GlareSources { sun_sensor: Some(dir(0.0, 30.0)), ..far() };
        let g = glare_dn(&cam, &cfg, &ExclusionConfig::default(), &src, 1023.0).unwrap().expect("glare");
        let (w, c) = (1024usize, 512usize);
        let centre = f64::from(g[c * w + c]);
        // At the principal point the Sun is 30° away: edge_dn (100), within the interpolation.
        assert!((centre - 100.0).abs() < 1.0, "{centre}");
        // The Sun is towards +x (+u): brighter at the right edge than at the left.
        let (left, right) = (f64::from(g[c * w]), f64::from(g[c * w + w - 1]));
        assert!(right > centre && centre > left, "{left} {centre} {right}");
        // The law itself at the right edge, ~20° from the Sun (a node of the grid: no interpolation).
        let d_right = cam.unproject([1023.0, 512.0]).unwrap().into_inner();
        let theta = d_right.angle(&dir(0.0, 30.0));
        let expected = 100.0 * (30f64.to_radians() / theta).powi(3) * theta.cos() / 30f64.to_radians().cos();
        assert!((right - expected).abs() < 0.01 * expected, "{right} vs {expected}");
    }

    #[test]
    fn a_sun_in_the_field_blinds_its_disc_and_its_columns() {
        let cam = Camera::default();
        // A faint stray-light law, so the blinded pixels stand out from it.
        let cfg = GlareConfig { enabled: true, sun_edge_dn: 0.01, ..Default::default() };
        let src = GlareSources { sun_sensor: Some(Vector3::z()), ..far() };
        let g = glare_dn(&cam, &cfg, &ExclusionConfig::default(), &src, 1023.0).unwrap().expect("glare");
        let w = 1024;
        assert_eq!(g[511 * w + 511], 1023.0);
        assert_eq!(g[3 * w + 511], 1023.0, "bloom column");
        assert!(g[511 * w + 100] < 1023.0, "far along the row is glare, not saturation");
        // The disc (13.5 px) plus the bloom (30 px) around (511.5, 511.5), outside the columns.
        assert!(g[511 * w + 470] == 1023.0 && g[511 * w + 460] < 1023.0, "the disc plus bloom: 43.5 px");
        // Eclipsed: nothing from the Sun at all.
        let dark = GlareSources { sun_sensor: None, ..far() };
        assert!(glare_dn(&cam, &cfg, &ExclusionConfig::default(), &dark, 1023.0).unwrap().is_none());
    }

    #[test]
    fn the_earth_in_the_field_fills_its_disc() {
        let cam = Camera::default();
        let cfg = GlareConfig { enabled: true, ..Default::default() };
        // The Earth's centre 60° towards -u, radius 58°: its limb 2° inside the field's left edge.
        let src = GlareSources { earth_sensor: (dir(180.0, 60.0), 58f64.to_radians()), ..far() };
        let g = glare_dn(&cam, &cfg, &ExclusionConfig::default(), &src, 1023.0).unwrap().expect("glare");
        let w = 1024;
        assert_eq!(g[512 * w], 1023.0, "left edge inside the Earth");
        assert!(g[512 * w + 1023] < 1023.0);
    }

    /// The renderer given the field draws the frame the map gives, byte for byte: stray light
    /// only, a Sun and a Moon in the field (discs, bloom, columns), the Earth's limb across it.
    #[test]
    fn a_frame_drawn_from_the_field_is_the_frame_drawn_from_its_map() {
        use crate::sim::frame::{Extras, FixedPattern, FrameModel, PixelStar};
        let model = FrameModel::default();
        let pattern = FixedPattern::new(&model);
        let stars: Vec<PixelStar> = (0..30)
            .map(|k| PixelStar {
                x_px: 30.0 + 33.1 * f64::from(k),
                y_px: 990.0 - 31.7 * f64::from(k),
                flux_dn: 800.0,
                smear_px: [0.0, 0.0],
            })
            .collect();
        let cfg = GlareConfig { enabled: true, ..Default::default() };
        let cones = ExclusionConfig::default();
        for src in [
            GlareSources { sun_sensor: Some(dir(0.0, 40.0)), ..far() },
            GlareSources { sun_sensor: Some(dir(30.0, 4.0)), moon_sensor: dir(200.0, 3.0), ..far() },
            GlareSources { earth_sensor: (dir(180.0, 60.0), 58f64.to_radians()), ..far() },
        ] {
            let map = glare_dn(&model.camera, &cfg, &cones, &src, 1023.0).unwrap().expect("glare");
            let field = glare_field(&model.camera, &cfg, &cones, &src, 1023.0).unwrap().expect("glare");
            let mut row = vec![0.0f32; 1024];
            for v in [0, 17, 511, 1023] {
                field.row(v, &mut row);
                assert_eq!(row[..], map[v * 1024..(v + 1) * 1024]);
            }
            let from_map = Extras { light_dn: Some(&map), ..Default::default() };
            let from_field = Extras { light_field: Some(&field), ..Default::default() };
            let a = model.render_on(&stars, &pattern, 8, 2, from_map, 1).unwrap();
            assert_eq!(a, model.render_on(&stars, &pattern, 8, 2, from_field, 1).unwrap());
            assert_eq!(a, model.render_on(&stars, &pattern, 8, 2, from_field, 3).unwrap(), "3 threads");
            let both = Extras { light_dn: Some(&map), light_field: Some(&field), ..Default::default() };
            assert!(model.render_on(&stars, &pattern, 8, 2, both, 1).is_err());
        }
    }
}
