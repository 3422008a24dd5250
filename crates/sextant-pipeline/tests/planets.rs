//! Planets in the field (issue 33): the simulator draws Jupiter, Venus and Mars where the
//! ephemeris puts them (DE421, the default where the test command installed it), the truth names
//! them, and lost in space with a planet in the field succeeds as without one, never matching
//! the planet to a catalog star, and labels its detection.
//!
//! The epochs are chosen from the ephemeris so that each planet is well away from the Sun and the
//! Moon (elongations 105°, 46° and 175°, checked against skyfield when this test was written);
//! each frame points within a few degrees of the planet at a random roll, from the default
//! sun-synchronous orbit, a minute apart; frames inside an exclusion cone (the Earth) are skipped.

use nalgebra::Vector3;
use sextant_core::attitude::Attitude;
use sextant_core::measure::identify::Observed;
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::centroider::{Centroider, CentroiderConfig};
use sextant_pipeline::convert::attitude_from_msg;
use sextant_pipeline::environment::EnvironmentConfig;
use sextant_pipeline::estimator::{Estimator, EstimatorConfig};
use sextant_pipeline::score::{error_axes_rad, matches_are_right};
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};
use sextant_pipeline::CatalogConfig;

/// Rotation of `v` about a random axis perpendicular to it by `angle_rad`.
fn tilt(v: &Vector3<f64>, axis_seed: &Vector3<f64>, angle_rad: f64) -> Vector3<f64> {
    let axis = v.cross(axis_seed).normalize();
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), angle_rad) * v
}

#[test]
fn lost_in_space_with_a_planet_in_the_field_succeeds_never_matches_it_and_labels_it() {
    use rand::Rng;
    let catalog = CatalogConfig::default().load().expect("Hipparcos");
    let cen = Centroider::new(&CentroiderConfig::default()).expect("centroider");
    let mut rng = sextant_core::rng::stream(33, &[]);
    let (mut frames, mut solved, mut wrong, mut labelled, mut drawn) = (0u32, 0u32, 0u32, 0u32, 0u32);
    let mut worst_place_px = 0.0f64;
    let mut worst_mag = 0.0f64;
    let (mut worst_centroid_px, mut saturated) = (0.0f64, 0u32);
    for (planet, epoch) in
        [("jupiter", "2026-03-20T12:00:00"), ("venus", "2026-08-22T12:00:00"), ("mars", "2027-02-19T12:00:00")]
    {
        let environment = EnvironmentConfig { enabled: true, epoch_utc: epoch.into(), ..Default::default() };
        let built = environment.build().expect("environment").expect("enabled");
        assert_eq!(built.ephemeris().name(), "jpl", "DE421 by default (python3 data/fetch_de421.py)");
        let sim_cfg = SkySimulatorConfig { environment: environment.clone(), ..Default::default() };
        let model = sim_cfg.model;
        let mut sim = SkySimulator::new(sim_cfg, catalog.clone()).expect("simulator");
        let lis = EstimatorConfig { max_track_gap_s: 0.0, environment, ..Default::default() };
        let mut est = Estimator::new(lis, catalog.clone()).expect("estimator");
        let (mut k, mut usable) = (0u32, 0u32);
        while usable < 70 {
            assert!(k < 400, "{planet}: too few frames outside the exclusion cones ({usable} of {k})");
            let stamp = Time::from_secs_f64(f64::from(k) * 60.0).expect("stamp");
            k += 1;
            let moment = built.at(stamp).expect("moment");
            let place = built.planets(&moment).iter().find(|p| p.planet.name() == planet).copied().expect("planet");
            let offset_deg: f64 = rng.random_range(0.0..6.0);
            let seed = Vector3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            let boresight = tilt(&place.direction_icrf, &seed, offset_deg.to_radians());
            let ra = boresight.y.atan2(boresight.x).to_degrees();
            let dec = boresight.z.asin().to_degrees();
            let roll_deg: f64 = rng.random_range(0.0..360.0);
            let att = Attitude::from_ra_dec_roll_deg(ra, dec, roll_deg).expect("attitude");
            if built.excluded_by(&moment, &att.boresight_icrf().into_inner()).is_some() {
                continue;
            }
            usable += 1;
            frames += 1;
            let frame = sim.render(stamp, &att, [0.0; 3]).expect("render");
            let truth = &frame.truth;
            let Some(tp) = truth.planets.iter().find(|p| p.name == planet) else {
                panic!("{planet} {offset_deg:.1}° from the boresight is not on the frame: {:?}", truth.planets)
            };
            drawn += 1;
            // Drawn where its apparent place projects (the place itself is checked against
            // skyfield in tests/integration/solar_system.rs), as bright as its phase law says.
            let v = Vector3::new(
                truth.aberration_velocity_icrf_m_s.x,
                truth.aberration_velocity_icrf_m_s.y,
                truth.aberration_velocity_icrf_m_s.z,
            );
            let apparent = sextant_core::world::aberration::apparent_from_catalog(place.direction_icrf, v).expect("c");
            let uv = model.camera.project(&(att.sensor_from_inertial() * apparent)).expect("in front");
            worst_place_px = worst_place_px.max((uv[0] - tp.u_px).hypot(uv[1] - tp.v_px));
            worst_mag = worst_mag.max((tp.magnitude - place.v_mag).abs());
            assert!(truth.stars.iter().all(|s| s.catalog_id != 0), "a planet among the catalog stars");
            let stars = cen.process(&frame.image).expect("centroids");
            let out = est.process(&stars);
            if !out.valid {
                continue;
            }
            solved += 1;
            // Every match names the right catalog star, none of them the planet.
            let f_px = model.camera.focal_length_px();
            let obs: Vec<Observed> = stars
                .stars
                .iter()
                .map(|s| Observed {
                    direction_sensor: Vector3::new(s.direction_sensor.x, s.direction_sensor.y, s.direction_sensor.z),
                    sigma_rad: 1e-5,
                    flux: s.flux_dn,
                })
                .collect();
            let truth_stars: Vec<_> = truth
                .stars
                .iter()
                .map(|t| sextant_core::sim::sky::TrueStar {
                    hip: t.catalog_id,
                    planet: None,
                    x_px: t.u_px,
                    y_px: t.v_px,
                    v_mag: t.magnitude,
                    flux_dn: t.flux_dn,
                    direction_sensor: [t.direction_sensor.x, t.direction_sensor.y, t.direction_sensor.z],
                    direction_catalog_sensor: [0.0; 3],
                    smear_px: [0.0; 2],
                    row_offset_s: 0.0,
                })
                .collect();
            let matches: Vec<(usize, u32)> = out
                .matched_observation_index
                .iter()
                .zip(&out.matched_catalog_id)
                .map(|(&i, &c)| (i as usize, c))
                .collect();
            let estimate = attitude_from_msg(&out.inertial_from_sensor).expect("quaternion");
            let err_arcsec = error_axes_rad(&att, &estimate).xy().norm() * sextant_core::units::ARCSEC_PER_RAD;
            if !matches_are_right(&matches, &obs, &truth_stars, f_px) || err_arcsec > 30.0 {
                wrong += 1;
            }
            // The planet's detection (the nearest within 3 px of its true place) is labelled.
            let near = stars.stars.iter().position(|s| (s.u_px - tp.u_px).hypot(s.v_px - tp.v_px) < 3.0);
            if let Some(i) = near {
                let d = &stars.stars[i];
                worst_centroid_px = worst_centroid_px.max((d.u_px - tp.u_px).hypot(d.v_px - tp.v_px));
                saturated += u32::from(d.flags & sextant_msgs::sextant::StarObservation::FLAG_SATURATED != 0);
                assert!(
                    !out.matched_observation_index.contains(&(i as u32)),
                    "{planet}: its detection was matched to a catalog star"
                );
                let at = out.planet_observation_index.iter().position(|&j| j as usize == i);
                if at.is_some_and(|a| out.planet_names[a] == planet) {
                    labelled += 1;
                }
            }
        }
    }
    eprintln!(
        "planets in the field: {frames} frames, {drawn} with the planet drawn, {solved} solved lost in space, \
         {wrong} wrong, {labelled} planet detections labelled ({saturated} saturated; their centroids within \
         {worst_centroid_px:.2} px of the true place); drawn within {worst_place_px:.2e} px of the apparent \
         place's projection, magnitude within {worst_mag:.1e} of the phase law"
    );
    assert!(frames >= 200 && drawn == frames);
    assert!(f64::from(solved) >= 0.995 * f64::from(frames), "{solved} of {frames} solved");
    assert_eq!(wrong, 0);
    assert!(f64::from(labelled) >= 0.99 * f64::from(solved), "{labelled} of {solved} labelled");
    assert!(worst_place_px < 0.1 && worst_mag < 0.1);
}
