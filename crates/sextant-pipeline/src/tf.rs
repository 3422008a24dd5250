//! The attitude estimate in the shapes stock ROS 2 tools read: the TF tree (`/tf`, `/tf_static`)
//! and `geometry_msgs/PoseWithCovarianceStamped`.
//!
//! # Frames (REP-103 / REP-105 names)
//! * `icrf`: the inertial frame of every attitude (the solution's `header.frame_id`).
//! * `base_link`: the spacecraft body ([`TfConfig::base_frame_id`]).
//! * the sensor frame: the images' `frame_id` (`star_tracker` by default). It is an *optical*
//!   frame in REP-103's sense (+z along the boresight, +x along image columns, +y along rows);
//!   graphs that follow the `_optical` naming set the simulator's `frame_id` to
//!   `star_tracker_optical` and every node follows the headers.
//!
//! # The tree
//! tf2 needs one parent per frame, so the estimate and the mount cannot both end at the sensor:
//! `/tf_static` carries the mount `base_link → sensor` ([`TfConfig::base_from_sensor_xyzw`],
//! [`TfConfig::sensor_in_base_m`]) and `/tf` the body attitude `icrf → base_link` computed from
//! the estimate through the mount (`icrf_from_base = icrf_from_sensor · sensor_from_base`). A
//! lookup of `icrf → sensor` composes the two and gives the estimate itself. With an empty
//! `base_frame_id` there is no mount: `/tf` carries `icrf → sensor` directly.
//!
//! # Covariance
//! [`pose_with_covariance`]: the 6x6 row-major covariance over `(x, y, z, rot x, rot y, rot z)`.
//! The orientation block (rows and columns 3–5) is the solution's rotation-error covariance turned
//! from sensor axes into the header frame's (ICRF) axes, `R C Rᵀ` with `R` = `inertial_from_sensor`,
//! rad². The position is not estimated: its diagonal is `-1` (the `sensor_msgs/Imu` mark of a
//! quantity not provided), and every other position entry is 0.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use sextant_msgs::geometry_msgs::{
    Point, Pose, PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, Transform, TransformStamped,
};
use sextant_msgs::sextant::AttitudeSolution;
use sextant_msgs::std_msgs::Header;
use sextant_msgs::tf2_msgs::TFMessage;

/// TF output of the attitude estimator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct TfConfig {
    /// Publish `/tf` and `/tf_static` (default true; side-by-side chains turn it off but one,
    /// since several estimates of one frame would fight in the tree).
    pub publish: bool,
    /// The spacecraft body frame, parent of the sensor on `/tf_static`. Empty: no mount, `/tf`
    /// carries `icrf → sensor`.
    pub base_frame_id: String,
    /// The sensor frame of the mount on `/tf_static` (before any image says otherwise; the
    /// estimate uses the star lists' `frame_id`). Default `star_tracker`.
    pub sensor_frame_id: String,
    /// Orientation of the sensor in the body, `base_from_sensor`, `(x, y, z, w)`. Default: the
    /// identity (boresight along body +z).
    pub base_from_sensor_xyzw: [f64; 4],
    /// Position of the sensor in the body frame, m.
    pub sensor_in_base_m: [f64; 3],
}

impl Default for TfConfig {
    fn default() -> Self {
        TfConfig {
            publish: true,
            base_frame_id: "base_link".into(),
            sensor_frame_id: "star_tracker".into(),
            base_from_sensor_xyzw: [0.0, 0.0, 0.0, 1.0],
            sensor_in_base_m: [0.0; 3],
        }
    }
}

impl TfConfig {
    /// The mount rotation, checked: a finite quaternion of norm 1 ± 1e-6 (normalised).
    pub fn base_from_sensor(&self) -> anyhow::Result<UnitQuaternion<f64>> {
        let q = checked_mount("tf.base_from_sensor_xyzw", self.base_from_sensor_xyzw)?;
        anyhow::ensure!(self.sensor_in_base_m.iter().all(|v| v.is_finite()), "tf.sensor_in_base_m is not finite");
        Ok(q)
    }

    /// Whether there is a mount (`base_frame_id` not empty).
    pub fn has_mount(&self) -> bool {
        !self.base_frame_id.is_empty()
    }
}

/// A mount given as `(x, y, z, w)` in the parameter `name`, checked: a finite quaternion of norm
/// 1 ± 1e-6 (normalised). The TF mount and the gyro's use it.
pub(crate) fn checked_mount(name: &str, xyzw: [f64; 4]) -> anyhow::Result<UnitQuaternion<f64>> {
    let [x, y, z, w] = xyzw;
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let n = q.norm();
    anyhow::ensure!(n.is_finite() && (n - 1.0).abs() < 1e-6, "{name} = {xyzw:?} is not a unit quaternion (norm {n})");
    Ok(UnitQuaternion::from_quaternion(q))
}

fn quat_msg(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion { x: q.i, y: q.j, z: q.k, w: q.w }
}

fn quat_of(q: &Quaternion) -> Option<UnitQuaternion<f64>> {
    let raw = nalgebra::Quaternion::new(q.w, q.x, q.y, q.z);
    let n = raw.norm();
    (n.is_finite() && n > 0.5).then(|| UnitQuaternion::from_quaternion(raw))
}

/// `/tf_static`'s message: the mount `base_link → sensor`, stamped `stamp`; `None` without a
/// mount.
pub fn static_mount(
    cfg: &TfConfig,
    stamp: sextant_msgs::builtin_interfaces::Time,
) -> anyhow::Result<Option<TFMessage>> {
    if !cfg.has_mount() {
        return Ok(None);
    }
    let q = cfg.base_from_sensor()?;
    let [x, y, z] = cfg.sensor_in_base_m;
    Ok(Some(TFMessage {
        transforms: vec![TransformStamped {
            header: Header { stamp, frame_id: cfg.base_frame_id.clone() },
            child_frame_id: cfg.sensor_frame_id.clone(),
            transform: Transform { translation: [x, y, z].into(), rotation: quat_msg(&q) },
        }],
    }))
}

/// `/tf`'s message for a valid solution whose star list came in `sensor_frame`: `icrf →
/// base_link` through the mount, or `icrf → sensor` without one. `None` for an invalid solution.
pub fn estimate_transform(cfg: &TfConfig, sol: &AttitudeSolution, sensor_frame: &str) -> Option<TFMessage> {
    if !sol.valid {
        return None;
    }
    let inertial_from_sensor = quat_of(&sol.inertial_from_sensor)?;
    let (child, rotation) = if cfg.has_mount() {
        let base_from_sensor = cfg.base_from_sensor().ok()?;
        (cfg.base_frame_id.clone(), inertial_from_sensor * base_from_sensor.inverse())
    } else {
        (sensor_frame.to_string(), inertial_from_sensor)
    };
    Some(TFMessage {
        transforms: vec![TransformStamped {
            header: sol.header.clone(),
            child_frame_id: child,
            transform: Transform { translation: Default::default(), rotation: quat_msg(&rotation) },
        }],
    })
}

/// The solution as a pose with covariance (see the module docs); `None` for an invalid one.
pub fn pose_with_covariance(sol: &AttitudeSolution) -> Option<PoseWithCovarianceStamped> {
    if !sol.valid {
        return None;
    }
    let q = quat_of(&sol.inertial_from_sensor)?;
    let c_sensor = Matrix3::from_row_slice(&sol.covariance_rad2);
    let r = q.to_rotation_matrix();
    let c_icrf = r.matrix() * c_sensor * r.matrix().transpose();
    let mut covariance = [0.0; 36];
    for i in 0..3 {
        covariance[i * 6 + i] = -1.0;
        for j in 0..3 {
            covariance[(i + 3) * 6 + (j + 3)] = c_icrf[(i, j)];
        }
    }
    Some(PoseWithCovarianceStamped {
        header: sol.header.clone(),
        pose: PoseWithCovariance { pose: Pose { position: Point::default(), orientation: quat_msg(&q) }, covariance },
    })
}

/// The rotation error covariance about ICRF axes back out of a pose's 6x6 (for tests and tools).
pub fn orientation_block(p: &PoseWithCovariance) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| p.covariance[(i + 3) * 6 + (j + 3)])
}

/// Compose `parent_from_mid · mid_from_child` (a TF lookup through one intermediate frame).
pub fn compose(parent_from_mid: &Transform, mid_from_child: &Transform) -> Option<(Vector3<f64>, UnitQuaternion<f64>)> {
    let q1 = quat_of(&parent_from_mid.rotation)?;
    let q2 = quat_of(&mid_from_child.rotation)?;
    let t1: [f64; 3] = parent_from_mid.translation.into();
    let t2: [f64; 3] = mid_from_child.translation.into();
    Some((Vector3::from(t1) + q1 * Vector3::from(t2), q1 * q2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant_core::attitude::Attitude;

    fn solution() -> AttitudeSolution {
        let a = Attitude::from_ra_dec_roll_deg(310.0, 45.0, 30.0).unwrap();
        let [x, y, z, w] = a.to_xyzw();
        let mut cov = [0.0; 9];
        // 1" cross-boresight, 10" roll (rad²), one off-diagonal term.
        let s = 1.0_f64.to_radians() / 3600.0;
        cov[0] = s * s;
        cov[4] = s * s;
        cov[8] = 100.0 * s * s;
        cov[1] = 0.3 * s * s;
        cov[3] = 0.3 * s * s;
        AttitudeSolution {
            header: Header { stamp: Default::default(), frame_id: "icrf".into() },
            valid: true,
            inertial_from_sensor: Quaternion { x, y, z, w },
            covariance_rad2: cov,
            ..Default::default()
        }
    }

    #[test]
    fn the_tree_through_the_mount_gives_back_the_estimate() {
        let sol = solution();
        let cfg = TfConfig {
            base_from_sensor_xyzw: {
                let q = UnitQuaternion::from_euler_angles(0.1, -0.4, 1.2);
                [q.i, q.j, q.k, q.w]
            },
            sensor_in_base_m: [0.3, -0.1, 0.5],
            ..TfConfig::default()
        };
        let mount = static_mount(&cfg, Default::default()).unwrap().unwrap();
        let tf = estimate_transform(&cfg, &sol, "star_tracker").unwrap();
        assert_eq!(tf.transforms[0].header.frame_id, "icrf");
        assert_eq!(tf.transforms[0].child_frame_id, "base_link");
        assert_eq!(mount.transforms[0].header.frame_id, "base_link");
        assert_eq!(mount.transforms[0].child_frame_id, "star_tracker");
        let (_, icrf_from_sensor) = compose(&tf.transforms[0].transform, &mount.transforms[0].transform).unwrap();
        let truth = quat_of(&sol.inertial_from_sensor).unwrap();
        assert!(icrf_from_sensor.angle_to(&truth) < 1e-12, "{}", icrf_from_sensor.angle_to(&truth));
        // Without a mount, the estimate itself.
        let bare = TfConfig { base_frame_id: String::new(), ..TfConfig::default() };
        assert!(static_mount(&bare, Default::default()).unwrap().is_none());
        let tf = estimate_transform(&bare, &sol, "st_optical").unwrap();
        assert_eq!(tf.transforms[0].child_frame_id, "st_optical");
        assert!(quat_of(&tf.transforms[0].transform.rotation).unwrap().angle_to(&truth) < 1e-15);
        assert!(estimate_transform(&cfg, &AttitudeSolution::default(), "x").is_none());
    }

    #[test]
    fn the_covariance_is_rotated_into_icrf_and_the_position_marked_unknown() {
        let sol = solution();
        let p = pose_with_covariance(&sol).unwrap();
        for i in 0..3 {
            assert_eq!(p.pose.covariance[i * 6 + i], -1.0);
            for j in 0..6 {
                if j != i {
                    assert_eq!(p.pose.covariance[i * 6 + j], 0.0);
                    assert_eq!(p.pose.covariance[j * 6 + i], 0.0);
                }
            }
        }
        let c = orientation_block(&p.pose);
        // Symmetric, same trace and determinant as the sensor-frame matrix (a rotation).
        let cs = Matrix3::from_row_slice(&sol.covariance_rad2);
        assert!((c - c.transpose()).norm() < 1e-12 * c.norm());
        assert!((c.trace() - cs.trace()).abs() < 1e-9 * cs.trace());
        assert!((c.determinant() - cs.determinant()).abs() < 1e-6 * cs.determinant());
        // The roll variance lies along the boresight, in ICRF.
        let b = Attitude::from_ra_dec_roll_deg(310.0, 45.0, 30.0).unwrap().boresight_icrf().into_inner();
        assert!(((b.transpose() * c * b)[0] - cs[(2, 2)]).abs() < 1e-9 * cs[(2, 2)]);
        assert!(pose_with_covariance(&AttitudeSolution::default()).is_none());
    }

    #[test]
    fn a_bad_mount_is_an_error_naming_the_key() {
        let cfg = TfConfig { base_from_sensor_xyzw: [0.0, 0.0, 0.0, 2.0], ..TfConfig::default() };
        let e = static_mount(&cfg, Default::default()).unwrap_err().to_string();
        assert!(e.contains("tf.base_from_sensor_xyzw"), "{e}");
    }
}
