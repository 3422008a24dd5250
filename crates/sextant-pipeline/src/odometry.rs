//! The spacecraft's orbit from outside: `nav_msgs/Odometry` on `orbit/odometry`, so that a GNC
//! simulator that propagates the orbit itself drives the simulator's sky and the estimator's
//! aberration correction (`environment.orbit = { kind = "external" }`).
//!
//! What a message must hold (REP 105's meaning of the fields):
//! - `header.stamp`: the instant of the state, simulation time (the frames' clock);
//! - `header.frame_id`: `environment.odometry_frame_id` (default `gcrf`): geocentric, ICRF axes;
//! - `pose.pose.position`: the spacecraft's position in that frame, metres;
//! - `twist.twist.linear`: its velocity relative to the Earth's centre, m/s, in the axes of
//!   `child_frame_id`: empty or the same frame as `header.frame_id` means GCRF axes; another
//!   frame (e.g. `base_link`) means the body's, turned into GCRF by `pose.pose.orientation`
//!   (the body's orientation in GCRF), which must then be a unit quaternion.
//!
//! The orientation, the angular velocity and the covariances are not used.

use anyhow::{ensure, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use sextant_core::world::orbit::OrbitState;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::nav_msgs::Odometry;

/// The stamp and the GCRF state of `odometry` (module documentation), or why it is refused.
pub fn orbit_state(odometry: &Odometry, gcrf_frame_id: &str) -> Result<(Time, OrbitState)> {
    let frame = &odometry.header.frame_id;
    ensure!(
        frame == gcrf_frame_id,
        "odometry in frame '{frame}', expected '{gcrf_frame_id}' (environment.odometry_frame_id: geocentric, ICRF axes)"
    );
    let p = &odometry.pose.pose.position;
    let v = &odometry.twist.twist.linear;
    let position_m = Vector3::new(p.x, p.y, p.z);
    let twist_m_s = Vector3::new(v.x, v.y, v.z);
    ensure!(
        position_m.iter().chain(twist_m_s.iter()).all(|c| c.is_finite()),
        "odometry position or velocity is not finite"
    );
    let child = &odometry.child_frame_id;
    let velocity_m_s = if child.is_empty() || child == frame {
        twist_m_s
    } else {
        let q = &odometry.pose.pose.orientation;
        let raw = Quaternion::new(q.w, q.x, q.y, q.z);
        ensure!(
            raw.coords.iter().all(|c| c.is_finite()) && (raw.norm() - 1.0).abs() < 1e-3,
            "odometry twist is in '{child}' but pose.orientation {:?} (x, y, z, w) is not a unit quaternion to turn it into '{frame}'",
            [q.x, q.y, q.z, q.w]
        );
        UnitQuaternion::from_quaternion(raw) * twist_m_s
    };
    Ok((odometry.header.stamp, OrbitState { position_m, velocity_m_s }))
}

/// The message a GNC simulator sends for `state` at `stamp`: in `gcrf_frame_id`, the twist in
/// the same axes (`child_frame_id` empty), orientation identity, covariances zero.
pub fn odometry_from_state(stamp: Time, state: &OrbitState, gcrf_frame_id: &str) -> Odometry {
    use sextant_msgs::geometry_msgs::{Point, Vector3 as V3};
    let mut m = Odometry::default();
    m.header.stamp = stamp;
    m.header.frame_id = gcrf_frame_id.into();
    let p = &state.position_m;
    m.pose.pose.position = Point { x: p.x, y: p.y, z: p.z };
    m.pose.pose.orientation.w = 1.0;
    let v = &state.velocity_m_s;
    m.twist.twist.linear = V3 { x: v.x, y: v.y, z: v.z };
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant_msgs::geometry_msgs::{
        Point, Pose, PoseWithCovariance, Quaternion as Q, Twist, TwistWithCovariance, Vector3 as V3,
    };
    use sextant_msgs::std_msgs::Header;

    fn odom(frame: &str, child: &str, q: [f64; 4], v: [f64; 3]) -> Odometry {
        Odometry {
            header: Header { stamp: Time { sec: 12, nanosec: 5 }, frame_id: frame.into() },
            child_frame_id: child.into(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Point { x: 7.0e6, y: -1.0e5, z: 2.0e5 },
                    orientation: Q { x: q[0], y: q[1], z: q[2], w: q[3] },
                },
                ..Default::default()
            },
            twist: TwistWithCovariance {
                twist: Twist { linear: V3 { x: v[0], y: v[1], z: v[2] }, ..Default::default() },
                ..Default::default()
            },
        }
    }

    #[test]
    fn the_twist_is_taken_in_gcrf_or_turned_from_the_body() {
        let (t, s) = orbit_state(&odom("gcrf", "", [0.0, 0.0, 0.0, 1.0], [0.0, 7500.0, 10.0]), "gcrf").unwrap();
        assert_eq!(t, Time { sec: 12, nanosec: 5 });
        assert_eq!(s.position_m, Vector3::new(7.0e6, -1.0e5, 2.0e5));
        assert_eq!(s.velocity_m_s, Vector3::new(0.0, 7500.0, 10.0));
        // The body turned 90° about z: its x axis is GCRF's y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let (_, b) = orbit_state(&odom("gcrf", "base_link", [0.0, 0.0, h, h], [7500.0, 0.0, 0.0]), "gcrf").unwrap();
        assert!((b.velocity_m_s - Vector3::new(0.0, 7500.0, 0.0)).norm() < 1e-9, "{:?}", b.velocity_m_s);
        let e = orbit_state(&odom("map", "", [0.0, 0.0, 0.0, 1.0], [0.0; 3]), "gcrf").unwrap_err().to_string();
        assert!(e.contains("'map'") && e.contains("'gcrf'"), "{e}");
        let e = orbit_state(&odom("gcrf", "base_link", [0.0; 4], [1.0, 0.0, 0.0]), "gcrf").unwrap_err().to_string();
        assert!(e.contains("not a unit quaternion"), "{e}");
        assert!(orbit_state(&odom("gcrf", "", [0.0, 0.0, 0.0, 1.0], [f64::NAN, 0.0, 0.0]), "gcrf").is_err());
    }

    /// The simulator and the estimator driven by odometry (states 50 ms before each frame, from
    /// the sun-synchronous preset) render and correct as with the preset itself: the same stars
    /// to 1e-4 px, the same attitude to 0.01″; without a recent state no frame is rendered and
    /// the estimator says why it has no attitude.
    #[test]
    fn an_external_orbit_renders_and_corrects_as_the_built_in_one() {
        use crate::centroider::{Centroider, CentroiderConfig};
        use crate::convert::attitude_from_msg;
        use crate::environment::EnvironmentConfig;
        use crate::estimator::{Estimator, EstimatorConfig};
        use crate::sky_simulator::{SkySimulator, SkySimulatorConfig};
        use sextant_core::attitude::Attitude;
        use sextant_core::catalog::default_synthetic_catalog;
        use sextant_core::world::orbit::OrbitConfig;
        let cat = default_synthetic_catalog().unwrap();
        let preset = EnvironmentConfig { enabled: true, ..Default::default() };
        let external = EnvironmentConfig { orbit: OrbitConfig::External { max_age_s: 1.0 }, ..preset.clone() };
        let sim = |env: &EnvironmentConfig| {
            SkySimulator::new(SkySimulatorConfig { environment: env.clone(), ..Default::default() }, cat.clone())
                .unwrap()
        };
        let est = |env: &EnvironmentConfig| {
            Estimator::new(
                EstimatorConfig { environment: env.clone(), max_track_gap_s: 0.0, ..Default::default() },
                cat.clone(),
            )
            .unwrap()
        };
        let (mut sim_a, mut sim_b) = (sim(&preset), sim(&external));
        let (mut est_a, mut est_b) = (est(&preset), est(&external));
        let cen = Centroider::new(&CentroiderConfig::default()).unwrap();
        let orbit = preset.build().unwrap().unwrap();
        // Along the orbit normal: ~23° above the Earth's limb, ~67° from the Sun (LTAN 10:30).
        let normal = |t: Time| {
            let s = orbit.at(t).unwrap().state;
            let p = s.position_m.cross(&s.velocity_m_s).normalize();
            Attitude::from_ra_dec_roll_deg(p.y.atan2(p.x).to_degrees(), p.z.asin().to_degrees(), 10.0).unwrap()
        };
        let att = normal(Time::from_secs_f64(10.0).unwrap());
        let first = Time::from_secs_f64(10.0).unwrap();
        assert!(sim_b.orbit_ready(first).unwrap_err().contains("no external orbit state"));
        assert!(sim_b.render(first, &att, [0.0; 3]).is_err());
        for t in [10.0, 600.0, 2400.0] {
            let stamp = Time::from_secs_f64(t).unwrap();
            let att = normal(stamp);
            let before = Time::from_secs_f64(t - 0.05).unwrap();
            let msg = odometry_from_state(before, &orbit.at(before).unwrap().state, "gcrf");
            sim_b.set_odometry(&msg).unwrap();
            est_b.set_odometry(&msg).unwrap();
            assert!(sim_b.orbit_ready(stamp).is_ok());
            let (a, b) = (sim_a.render(stamp, &att, [0.0; 3]).unwrap(), sim_b.render(stamp, &att, [0.0; 3]).unwrap());
            let worst = a
                .truth
                .stars
                .iter()
                .zip(&b.truth.stars)
                .map(|(x, y)| (x.u_px - y.u_px).hypot(x.v_px - y.v_px))
                .fold(0.0, f64::max);
            assert!(worst < 1e-4 && a.truth.stars.len() == b.truth.stars.len(), "t {t}: {worst} px");
            let (pa, pb) = (&a.truth.position_gcrf_m, &b.truth.position_gcrf_m);
            assert!((pa.x - pb.x).hypot(pa.y - pb.y).hypot(pa.z - pb.z) < 0.01);
            let stars = cen.process(&a.image).unwrap();
            let (sa, sb) = (est_a.process(&stars), est_b.process(&stars));
            assert!(sa.valid && sb.valid, "t {t}: {} / {}", sa.invalid_reason, sb.invalid_reason);
            assert_eq!(sb.aberration_correction, sextant_msgs::sextant::AttitudeSolution::ABERRATION_ORBIT);
            let (qa, qb) = (
                attitude_from_msg(&sa.inertial_from_sensor).unwrap(),
                attitude_from_msg(&sb.inertial_from_sensor).unwrap(),
            );
            let d = qa.inertial_from_sensor().angle_to(&qb.inertial_from_sensor()).to_degrees() * 3600.0;
            assert!(d < 0.01, "t {t}: {d}\"");
        }
        // Two seconds after the last state: too old.
        let late = Time::from_secs_f64(2402.0).unwrap();
        let att = normal(late);
        assert!(sim_b.orbit_ready(late).unwrap_err().contains("max_age_s"));
        let stars = cen.process(&sim_a.render(late, &att, [0.0; 3]).unwrap().image).unwrap();
        let sol = est_b.process(&stars);
        assert!(!sol.valid && sol.invalid_reason.contains("max_age_s"), "{}", sol.invalid_reason);
        // Odometry to a node whose orbit is its own is refused.
        let msg = odometry_from_state(late, &orbit.at(late).unwrap().state, "gcrf");
        assert!(sim_a.set_odometry(&msg).unwrap_err().to_string().contains("not \"external\""));
    }
}
