//! From an attitude to the stars on the detector: the catalog seen through the camera.
//!
//! For `inertial_from_sensor`, the catalog stars within the camera's half-diagonal field (plus a
//! margin for the PSF and the smear) are rotated into the sensor frame and projected, and so are
//! the planets a [`Vantage`] carries (point sources, [`TrueStar::planet`]). A body
//! rate `rate_sensor_rad_s` (the sensor's angular velocity, in the sensor frame) moves every star
//! by `−ω × d` during the exposure; the returned position is the mid-exposure one and the smear
//! runs from start to end. Ground truth comes with every star: catalog id, pixel position,
//! magnitude and flux.

use crate::attitude::Attitude;
use crate::catalog::Catalog;
use crate::error::{Error, Result};
use crate::sim::frame::{FrameModel, PixelStar};
use crate::world::planets::{Planet, PlanetPlace};
use nalgebra::Vector3;

/// The truth about one star (or planet) in a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrueStar {
    /// Hipparcos identifier (0 for a planet).
    pub hip: u32,
    /// The planet this point source is, `None` for a catalog star.
    pub planet: Option<Planet>,
    /// Mid-exposure position, pixels (of the star's row, with a rolling shutter).
    pub x_px: f64,
    /// Mid-exposure position, pixels (of the star's row, with a rolling shutter).
    pub y_px: f64,
    /// Johnson V magnitude (a planet's from its phase law, [`crate::world::planets::v_magnitude`]).
    pub v_mag: f64,
    /// Total signal, DN.
    pub flux_dn: f64,
    /// Unit direction in the sensor frame at mid-exposure (of the star's row, with a rolling
    /// shutter): the apparent one (aberrated when the [`Vantage`] moves), where the star is drawn.
    pub direction_sensor: [f64; 3],
    /// The star's catalog direction (unaberrated) in the sensor frame, by the same attitude:
    /// `direction_sensor` when the vantage is at rest.
    pub direction_catalog_sensor: [f64; 3],
    /// Image motion over the exposure, pixels.
    pub smear_px: [f64; 2],
    /// When the star's row is exposed, seconds after the frame's stamp: 0 with a global
    /// shutter; `(y_px − (height − 1)/2) · row_time_s` with a rolling one. Positions and
    /// directions are those of that instant.
    pub row_offset_s: f64,
}

impl TrueStar {
    /// The star as the renderer wants it.
    pub fn pixel_star(&self) -> PixelStar {
        PixelStar { x_px: self.x_px, y_px: self.y_px, flux_dn: self.flux_dn, smear_px: self.smear_px }
    }
}

/// Where the camera looks from: what moves or hides the stars before the optics, and the planets
/// in its sky.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vantage<'a> {
    /// The observer's velocity relative to the solar-system barycentre, ICRF axes, m/s: stars
    /// are drawn at their aberrated places ([`crate::world::aberration`]). `None`: catalog places.
    pub observer_velocity_m_s: Option<Vector3<f64>>,
    /// The Earth's disc seen from the spacecraft: (unit direction of its centre, ICRF; angular
    /// radius with the atmosphere margin, rad). Stars behind it are not drawn.
    pub earth_disc: Option<(Vector3<f64>, f64)>,
    /// The planets' astrometric places from the vantage ([`crate::world::planets`]): drawn as
    /// point sources brighter than the magnitude limit, aberrated and hidden like the stars.
    pub planets: &'a [PlanetPlace],
}

/// The stars of a frame and the number hidden by the Earth.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct View {
    /// The stars drawn, as [`stars_in_view`] returns them.
    pub stars: Vec<TrueStar>,
    /// Stars that would be in view but are behind the Earth's disc.
    pub occulted: usize,
}

/// Stars brighter than `max_v_mag` whose mid-exposure position falls on the image (or within
/// `margin_px` of it, so stars just outside still light the edge pixels), sorted by magnitude.
/// A field with no stars gives an empty list. Errors for a non-finite rate.
pub fn stars_in_view(
    catalog: &Catalog,
    model: &FrameModel,
    attitude: &Attitude,
    rate_sensor_rad_s: [f64; 3],
    max_v_mag: f64,
    margin_px: f64,
) -> Result<Vec<TrueStar>> {
    Ok(stars_seen_from(catalog, model, attitude, rate_sensor_rad_s, max_v_mag, margin_px, &Vantage::default())?.stars)
}

/// [`stars_in_view`] from a [`Vantage`]: aberrated by its velocity, hidden by its Earth, with its
/// planets among the stars (sorted with them by magnitude).
pub fn stars_seen_from(
    catalog: &Catalog,
    model: &FrameModel,
    attitude: &Attitude,
    rate_sensor_rad_s: [f64; 3],
    max_v_mag: f64,
    margin_px: f64,
    vantage: &Vantage,
) -> Result<View> {
    model.validate()?;
    if !rate_sensor_rad_s.iter().all(|r| r.is_finite()) {
        return Err(Error::InvalidAttitude { reason: format!("rate {rate_sensor_rad_s:?} rad/s is not finite") });
    }
    let cam = &model.camera;
    let f = cam.focal_length_px();
    let omega = Vector3::from(rate_sensor_rad_s);
    // The cone: the image's half-diagonal, the margin, and the smear's half-length.
    let smear_rad = omega.norm() * model.exposure_s * 0.5;
    // Aberration moves a star by at most asin(v/c) (~1.1e-4 rad): the catalog cone grows by it.
    let aberration_rad = match vantage.observer_velocity_m_s {
        Some(v) => (v.norm() / crate::world::aberration::SPEED_OF_LIGHT_M_S).min(1.0).asin() * 1.01,
        None => 0.0,
    };
    let radius = cam.half_diagonal_fov_rad() + margin_px.max(0.0) / f + smear_rad + aberration_rad;
    let sensor_from_inertial = attitude.sensor_from_inertial();
    let boresight = attitude.boresight_icrf().into_inner();
    let mut hits = Vec::new();
    catalog.cone(&boresight, radius, max_v_mag, &mut hits);
    // (catalog id, planet, catalog direction, V) of every point source in the cone.
    let sources = hits.iter().map(|h| (h.star.hip, None, h.direction_icrf, h.star.v_mag)).chain(
        vantage
            .planets
            .iter()
            .filter(|p| p.v_mag <= max_v_mag && p.direction_icrf.dot(&boresight) >= radius.cos())
            .map(|p| (0, Some(p.planet), p.direction_icrf, p.v_mag)),
    );
    let (w, h) = (f64::from(cam.width_px), f64::from(cam.height_px));
    let row_mid = (h - 1.0) / 2.0;
    let mut out = Vec::with_capacity(hits.len());
    let mut occulted = 0;
    for (hip, planet, direction_icrf, v_mag) in sources {
        let seen_icrf = match vantage.observer_velocity_m_s {
            Some(v) => crate::world::aberration::apparent_from_catalog(direction_icrf, v)?,
            None => direction_icrf,
        };
        let d_stamp = sensor_from_inertial * seen_icrf;
        // The sensor turns by ω: fixed stars move by -ω × d in the sensor frame.
        let motion = -omega.cross(&d_stamp);
        // Rolling shutter: the star is drawn where it is when its row is exposed, the row being
        // where it is drawn (a fixed point, reached in a few steps: a row moves by far less than
        // a row per row time).
        let (mut d, mut row_offset_s) = (d_stamp, 0.0);
        let Some(mut uv) = cam.project(&d) else { continue };
        if model.row_time_s > 0.0 {
            for _ in 0..ROLLING_SHUTTER_ITERATIONS {
                row_offset_s = (uv[1] - row_mid) * model.row_time_s;
                d = (d_stamp + motion * row_offset_s).normalize();
                match cam.project(&d) {
                    Some(p) => uv = p,
                    None => break,
                }
            }
        }
        if uv[0] < -0.5 - margin_px
            || uv[1] < -0.5 - margin_px
            || uv[0] > w - 0.5 + margin_px
            || uv[1] > h - 0.5 + margin_px
        {
            continue;
        }
        if let Some((earth, radius_rad)) = vantage.earth_disc {
            if seen_icrf.angle(&earth) < radius_rad {
                occulted += 1;
                continue;
            }
        }
        let catalog_sensor = sensor_from_inertial * direction_icrf;
        let catalog_sensor = if row_offset_s == 0.0 {
            catalog_sensor
        } else {
            (catalog_sensor - omega.cross(&catalog_sensor) * row_offset_s).normalize()
        };
        let dt = model.exposure_s * 0.5;
        let motion = -omega.cross(&d);
        let smear_px = match (cam.project(&(d - motion * dt)), cam.project(&(d + motion * dt))) {
            (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1]],
            _ => [0.0, 0.0],
        };
        out.push(TrueStar {
            hip,
            planet,
            x_px: uv[0],
            y_px: uv[1],
            v_mag,
            flux_dn: model.sensor.flux_dn(v_mag),
            direction_sensor: [d.x, d.y, d.z],
            direction_catalog_sensor: [catalog_sensor.x, catalog_sensor.y, catalog_sensor.z],
            smear_px,
            row_offset_s,
        });
    }
    out.sort_by(|a, b| a.v_mag.total_cmp(&b.v_mag).then(a.hip.cmp(&b.hip)).then(a.planet.cmp(&b.planet)));
    Ok(View { stars: out, occulted })
}

/// Fixed-point steps of a star's rolling-shutter row (each shrinks the row's error by the image
/// speed times the row time: at 10°/s and 30 µs per row, a factor ~0.015).
const ROLLING_SHUTTER_ITERATIONS: usize = 4;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::CatalogStar;

    fn star(hip: u32, ra: f64, dec: f64, v: f64) -> CatalogStar {
        CatalogStar { hip, ra_deg: ra, dec_deg: dec, pm_ra_cosdec_mas_yr: 0.0, pm_dec_mas_yr: 0.0, v_mag: v, b_v: 0.6 }
    }

    #[test]
    fn a_star_at_the_boresight_lands_on_the_principal_point() {
        let cat = Catalog::new(vec![star(1, 83.0, -5.0, 3.0), star(2, 83.0, 40.0, 3.0)], 2000.0, 2000.0).unwrap();
        let model = FrameModel::default();
        let att = Attitude::from_ra_dec_roll_deg(83.0, -5.0, 30.0).unwrap();
        let stars = stars_in_view(&cat, &model, &att, [0.0; 3], 7.0, 0.0).unwrap();
        assert_eq!(stars.len(), 1, "the star 45° away is out of view");
        assert!((stars[0].x_px - 511.5).abs() < 1e-9 && (stars[0].y_px - 511.5).abs() < 1e-9, "{:?}", stars[0]);
        assert_eq!(stars[0].smear_px, [0.0, 0.0]);
    }

    #[test]
    fn north_is_up_at_zero_roll() {
        // A star 1° north of the boresight appears above the centre (smaller v) at roll 0,
        // and to the side at roll 90°.
        let cat = Catalog::new(vec![star(1, 120.0, 21.0, 4.0)], 2000.0, 2000.0).unwrap();
        let model = FrameModel::default();
        let up =
            stars_in_view(&cat, &model, &Attitude::from_ra_dec_roll_deg(120.0, 20.0, 0.0).unwrap(), [0.0; 3], 7.0, 0.0)
                .unwrap();
        assert!(up[0].y_px < 511.5 - 50.0 && (up[0].x_px - 511.5).abs() < 1.0, "{:?}", up[0]);
        let side = stars_in_view(
            &cat,
            &model,
            &Attitude::from_ra_dec_roll_deg(120.0, 20.0, 90.0).unwrap(),
            [0.0; 3],
            7.0,
            0.0,
        )
        .unwrap();
        assert!((side[0].y_px - 511.5).abs() < 1.0 && (side[0].x_px - 511.5).abs() > 50.0, "{:?}", side[0]);
    }

    #[test]
    fn a_rate_about_the_y_axis_smears_along_u() {
        let cat = Catalog::new(vec![star(1, 10.0, 0.0, 4.0)], 2000.0, 2000.0).unwrap();
        let model = FrameModel { exposure_s: 0.1, ..Default::default() };
        let att = Attitude::from_ra_dec_roll_deg(10.0, 0.0, 0.0).unwrap();
        // 0.01 rad/s about sensor y for 0.1 s = 1 mrad = 2.9 px.
        let s = stars_in_view(&cat, &model, &att, [0.0, 0.01, 0.0], 7.0, 0.0).unwrap();
        let len = s[0].smear_px[0].hypot(s[0].smear_px[1]);
        assert!((len - 2.909).abs() < 0.01 && s[0].smear_px[1].abs() < 1e-6, "{:?}", s[0].smear_px);
        assert!(stars_in_view(&cat, &model, &att, [f64::NAN, 0.0, 0.0], 7.0, 0.0).is_err());
    }

    /// A rolling shutter skews a scene turning across the rows (a star moves along u by the
    /// image speed times its row's delay) and stretches one turning along them (rows and stars
    /// move together: `y − mid = (y₀ − mid) / (1 − v·t_row)`); a global shutter does neither.
    #[test]
    fn a_rolling_shutter_skews_and_stretches_a_turning_scene() {
        let cat = Catalog::new(
            vec![star(1, 10.0, 8.0, 4.0), star(2, 10.0, -8.0, 4.0), star(3, 10.0, 0.0, 4.0)],
            2000.0,
            2000.0,
        )
        .unwrap();
        let global = FrameModel::default();
        let rolling = FrameModel { row_time_s: 30e-6, ..global };
        let att = Attitude::from_ra_dec_roll_deg(10.0, 0.0, 0.0).unwrap();
        let f = global.camera.focal_length_px();
        let by_hip = |m: &FrameModel, rate: [f64; 3]| {
            let mut s = stars_in_view(&cat, m, &att, rate, 7.0, 0.0).unwrap();
            s.sort_by_key(|t| t.hip);
            s
        };
        // 2°/s about sensor y: stars move along u at ~f·ω px/s.
        let rate = [0.0, 2f64.to_radians(), 0.0];
        let (g, r) = (by_hip(&global, rate), by_hip(&rolling, rate));
        assert_eq!(g.len(), 3);
        for (a, b) in g.iter().zip(&r) {
            let expected_dt = (b.y_px - 511.5) * 30e-6;
            assert!((b.row_offset_s - expected_dt).abs() < 1e-12 && a.row_offset_s == 0.0);
            let speed_px_s = a.smear_px[0] / global.exposure_s;
            let skew = b.x_px - a.x_px;
            assert!((skew - speed_px_s * expected_dt).abs() < 0.01, "skew {skew} px at dt {expected_dt}");
            assert!((b.y_px - a.y_px).abs() < 0.01);
        }
        // The stars 8° above and below the centre skew in opposite directions, by ~ f·ω·Δt
        // (+ω about y moves the stars towards −u).
        let spread = (r[0].x_px - g[0].x_px) - (r[1].x_px - g[1].x_px);
        let expected = -f * 2f64.to_radians() * (r[0].y_px - r[1].y_px) * 30e-6;
        assert!((spread - expected).abs() < 0.05 * expected.abs(), "{spread} vs {expected}");
        // 2°/s about sensor x: stars move along v, and the rows stretch.
        let rate = [2f64.to_radians(), 0.0, 0.0];
        let (g, r) = (by_hip(&global, rate), by_hip(&rolling, rate));
        for (a, b) in g.iter().zip(&r) {
            let vy = a.smear_px[1] / global.exposure_s;
            let expected = 511.5 + (a.y_px - 511.5) / (1.0 - vy * 30e-6);
            assert!((b.y_px - expected).abs() < 0.01, "{} vs {expected}", b.y_px);
        }
        // The direction follows the drawn place.
        let back = rolling.camera.project(&Vector3::from(r[0].direction_sensor)).unwrap();
        assert!((back[0] - r[0].x_px).abs() < 1e-9 && (back[1] - r[0].y_px).abs() < 1e-9);
        let bad = FrameModel { row_time_s: 0.01, ..global };
        assert!(stars_in_view(&cat, &bad, &att, rate, 7.0, 0.0).unwrap_err().to_string().contains("row_time_s"));
    }

    #[test]
    fn a_moving_vantage_draws_stars_aberrated_and_the_earth_hides_them() {
        let cat = Catalog::new(vec![star(1, 10.0, 0.0, 4.0), star(2, 10.0, 3.0, 4.0)], 2000.0, 2000.0).unwrap();
        let model = FrameModel::default();
        let att = Attitude::from_ra_dec_roll_deg(10.0, 0.0, 0.0).unwrap();
        let rest = stars_in_view(&cat, &model, &att, [0.0; 3], 7.0, 0.0).unwrap();
        // 30 km/s towards the north pole: stars move north (up the image) by ~20.6".
        let moving = Vantage { observer_velocity_m_s: Some(Vector3::new(0.0, 0.0, 30_000.0)), ..Default::default() };
        let seen = stars_seen_from(&cat, &model, &att, [0.0; 3], 7.0, 0.0, &moving).unwrap();
        assert_eq!(seen.stars.len(), 2);
        let shift_px = rest[0].y_px - seen.stars[0].y_px;
        let expected_px = 20.6 / crate::units::ARCSEC_PER_RAD * model.camera.focal_length_px();
        assert!((shift_px - expected_px).abs() < 0.02 * expected_px, "{shift_px} px vs {expected_px}");
        assert_eq!(seen.stars[0].direction_catalog_sensor, rest[0].direction_sensor);
        assert_ne!(seen.stars[0].direction_sensor, seen.stars[0].direction_catalog_sensor);
        // An Earth disc of 2° radius centred 3.5° north hides the northern star only.
        let north = Vector3::new(
            3.5f64.to_radians().cos() * 10f64.to_radians().cos(),
            3.5f64.to_radians().cos() * 10f64.to_radians().sin(),
            3.5f64.to_radians().sin(),
        );
        let earth = Vantage { earth_disc: Some((north, 2f64.to_radians())), ..Default::default() };
        let hidden = stars_seen_from(&cat, &model, &att, [0.0; 3], 7.0, 0.0, &earth).unwrap();
        assert_eq!((hidden.stars.len(), hidden.occulted), (1, 1));
        assert_eq!(hidden.stars[0].hip, 1);
    }

    #[test]
    fn a_planet_of_the_vantage_is_drawn_among_the_stars_and_named() {
        use crate::world::planets::{Planet, PlanetPlace};
        let cat = Catalog::new(vec![star(1, 83.0, -5.0, 3.0)], 2000.0, 2000.0).unwrap();
        let model = FrameModel::default();
        let att = Attitude::from_ra_dec_roll_deg(83.0, -5.0, 0.0).unwrap();
        let at = |ra: f64, dec: f64| {
            let (ra, dec) = (f64::to_radians(ra), f64::to_radians(dec));
            Vector3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin())
        };
        let place = |planet, d, v_mag| PlanetPlace {
            planet,
            direction_icrf: d,
            distance_au: 4.0,
            sun_distance_au: 5.0,
            phase_angle_deg: 5.0,
            v_mag,
        };
        let planets = [
            place(Planet::Jupiter, at(84.0, -4.0), -2.3),
            place(Planet::Neptune, at(82.5, -5.5), 7.9), // fainter than the limit
            place(Planet::Mars, at(263.0, 5.0), 1.0),    // behind the camera
        ];
        let vantage = Vantage { planets: &planets, ..Default::default() };
        let view = stars_seen_from(&cat, &model, &att, [0.0; 3], 7.0, 0.0, &vantage).unwrap();
        assert_eq!(view.stars.len(), 2, "{:?}", view.stars);
        let jupiter = view.stars[0];
        assert_eq!((jupiter.planet, jupiter.hip, jupiter.v_mag), (Some(Planet::Jupiter), 0, -2.3));
        let uv = model.camera.project(&(att.sensor_from_inertial() * planets[0].direction_icrf)).unwrap();
        assert!((uv[0] - jupiter.x_px).abs() < 1e-9 && (uv[1] - jupiter.y_px).abs() < 1e-9);
        assert_eq!(jupiter.flux_dn, model.sensor.flux_dn(-2.3));
        assert_eq!((view.stars[1].planet, view.stars[1].hip), (None, 1));
    }

    #[test]
    fn empty_sky_is_an_empty_list() {
        let cat = Catalog::new(vec![star(1, 0.0, 89.0, 2.0)], 2000.0, 2000.0).unwrap();
        let att = Attitude::from_ra_dec_roll_deg(180.0, -60.0, 0.0).unwrap();
        assert!(stars_in_view(&cat, &FrameModel::default(), &att, [0.0; 3], 7.0, 5.0).unwrap().is_empty());
    }
}
