//! The star tracker's camera: a pinhole with optional Brown–Conrady distortion.
//!
//! # Conventions
//! - **Sensor frame** (ROS optical frame): +z along the boresight, +x towards increasing column
//!   `u`, +y towards increasing row `v`. Directions are unit vectors in this frame.
//! - **Pixels**: ROS convention, the centre of pixel `(u, v)` is at `(u, v)`; the image covers
//!   `[-0.5, width - 0.5) x [-0.5, height - 0.5)`.
//! - **Projection**: normalised coordinates `x = X/Z`, `y = Y/Z`; distortion maps them to
//!   `(x_d, y_d)`; then `u = f·x_d + c_x`, `v = f·y_d + c_y` with `f = focal_length_mm /
//!   pixel_pitch_um · 1000` pixels (square pixels).
//! - **Brown–Conrady** (OpenCV's ordering): with `r² = x² + y²`,
//!   `x_d = x(1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2x²)`,
//!   `y_d = y(1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2y²) + 2 p2 x y`. Back-projection inverts it
//!   by Newton's method on the 2x2 Jacobian.
//!
//! # The default camera ("AST-INPE-like")
//! The paper gives the photometry (PSF σ, `A_ref`, background, read noise, gain, 10-bit ADC) but
//! not the geometry. Sextant assumes a 1024x1024 sensor with 5.5 µm pixels behind a 16 mm lens:
//! `f` = 2909 px and a 19.96° square field, in the range of current nano-satellite star trackers
//! (about 20°, ~1 k pixels across). The principal point is the image centre; no distortion.

use crate::error::{check, Error, Result};
use nalgebra::{Matrix2, Unit, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Lens distortion: `{ model = "none" }` or `{ model = "brown_conrady", k1, k2, k3, p1, p2 }`
/// (all five coefficients). Unknown keys, and coefficients given to `"none"`, are errors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Default)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case", tag = "model")]
pub enum Distortion {
    /// An ideal pinhole.
    #[default]
    None,
    /// Brown–Conrady radial (`k1..k3`) and tangential (`p1, p2`) terms, on normalised
    /// coordinates (see the module docs).
    BrownConrady {
        /// r² coefficient.
        k1: f64,
        /// r⁴ coefficient.
        k2: f64,
        /// r⁶ coefficient.
        k3: f64,
        /// First tangential coefficient.
        p1: f64,
        /// Second tangential coefficient.
        p2: f64,
    },
}

/// The table a [`Distortion`] is read from, checked as a whole (serde's internally tagged enum
/// would let `{ model = "none", k1 = 0.1 }` through).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DistortionTable {
    model: String,
    k1: Option<f64>,
    k2: Option<f64>,
    k3: Option<f64>,
    p1: Option<f64>,
    p2: Option<f64>,
}

impl<'de> Deserialize<'de> for Distortion {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let t = DistortionTable::deserialize(d)?;
        let named = [("k1", t.k1), ("k2", t.k2), ("k3", t.k3), ("p1", t.p1), ("p2", t.p2)];
        match t.model.as_str() {
            "none" => match named.iter().filter(|(_, v)| v.is_some()).map(|(k, _)| *k).collect::<Vec<_>>() {
                given if given.is_empty() => Ok(Distortion::None),
                given => Err(D::Error::custom(format!(
                    "distortion model \"none\" takes no coefficients, but {} given; for a lens with \
                     distortion use model = \"brown_conrady\" with k1, k2, k3, p1, p2",
                    given.join(", ")
                ))),
            },
            "brown_conrady" => match named.map(|(_, v)| v) {
                [Some(k1), Some(k2), Some(k3), Some(p1), Some(p2)] => {
                    Ok(Distortion::BrownConrady { k1, k2, k3, p1, p2 })
                }
                _ => Err(D::Error::custom(format!(
                    "distortion model \"brown_conrady\" needs all of k1, k2, k3, p1, p2; missing {}",
                    named.iter().filter(|(_, v)| v.is_none()).map(|(k, _)| *k).collect::<Vec<_>>().join(", ")
                ))),
            },
            other => {
                Err(D::Error::custom(format!("distortion model \"{other}\" is not one of \"none\", \"brown_conrady\"")))
            }
        }
    }
}

impl Distortion {
    /// Distorted normalised coordinates and the Jacobian `d(x_d, y_d) / d(x, y)`.
    fn apply(&self, p: Vector2<f64>) -> (Vector2<f64>, Matrix2<f64>) {
        match *self {
            Distortion::None => (p, Matrix2::identity()),
            Distortion::BrownConrady { k1, k2, k3, p1, p2 } => {
                let (x, y) = (p.x, p.y);
                let r2 = x * x + y * y;
                let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let d_radial_d_r2 = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
                let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
                let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
                // d r2/dx = 2x, d r2/dy = 2y
                let dxd_dx = radial + x * d_radial_d_r2 * 2.0 * x + 2.0 * p1 * y + p2 * 6.0 * x;
                let dxd_dy = x * d_radial_d_r2 * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;
                let dyd_dx = y * d_radial_d_r2 * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;
                let dyd_dy = radial + y * d_radial_d_r2 * 2.0 * y + p1 * 6.0 * y + 2.0 * p2 * x;
                (Vector2::new(xd, yd), Matrix2::new(dxd_dx, dxd_dy, dyd_dx, dyd_dy))
            }
        }
    }
}

/// A pinhole camera with square pixels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct Camera {
    /// Image width, pixels. Default 1024.
    pub width_px: u32,
    /// Image height, pixels. Default 1024.
    pub height_px: u32,
    /// Focal length, millimetres. Default 16.
    pub focal_length_mm: f64,
    /// Pixel pitch, micrometres. Default 5.5.
    pub pixel_pitch_um: f64,
    /// Principal point `(c_x, c_y)`, pixels. Default: the image centre `((w-1)/2, (h-1)/2)`.
    pub principal_point_px: Option<[f64; 2]>,
    /// Lens distortion. Default none.
    pub distortion: Distortion,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            width_px: 1024,
            height_px: 1024,
            focal_length_mm: 16.0,
            pixel_pitch_um: 5.5,
            principal_point_px: None,
            distortion: Distortion::None,
        }
    }
}

/// Largest sensor, pixels (width × height): 2²⁶ = 67,108,864, a 60-megapixel camera fits. A frame
/// is rendered and detected in memory at about 16 bytes a pixel, so this bounds a frame's memory
/// to about 1 GB; a larger sensor needs this constant raised (and the memory).
pub const MAX_SENSOR_PIXELS: u64 = 1 << 26;

/// The fields of view a camera may have across its width, degrees: from a narrow telescope's to
/// just short of a pinhole's 180°.
pub const FOV_RANGE_DEG: [f64; 2] = [0.1, 170.0];

/// Newton iterations of the distortion inverse, and the residual (normalised units) accepted.
const UNDISTORT_ITERATIONS: usize = 20;
const UNDISTORT_TOLERANCE: f64 = 1e-12;

impl Camera {
    /// Reject cameras that cannot form an image, naming the field.
    pub fn validate(&self) -> Result<()> {
        check(self.width_px > 0, "camera.width_px", self.width_px, "> 0")?;
        check(self.height_px > 0, "camera.height_px", self.height_px, "> 0")?;
        check(
            self.focal_length_mm.is_finite() && self.focal_length_mm > 0.0,
            "camera.focal_length_mm",
            self.focal_length_mm,
            "finite, > 0",
        )?;
        check(
            self.pixel_pitch_um.is_finite() && self.pixel_pitch_um > 0.0,
            "camera.pixel_pitch_um",
            self.pixel_pitch_um,
            "finite, > 0",
        )?;
        let pixels = u64::from(self.width_px) * u64::from(self.height_px);
        check(
            pixels <= MAX_SENSOR_PIXELS,
            "camera.width_px x camera.height_px",
            format!("{}x{} ({pixels} pixels)", self.width_px, self.height_px),
            "at most 67108864 pixels (camera::MAX_SENSOR_PIXELS: a frame takes ~16 bytes a pixel)",
        )?;
        let fov = self.horizontal_fov_deg();
        check(
            (FOV_RANGE_DEG[0]..=FOV_RANGE_DEG[1]).contains(&fov),
            "camera field of view (2 atan(width_px x pixel_pitch_um / 2000 focal_length_mm))",
            format!("{fov:.3e}° from focal_length_mm = {}", self.focal_length_mm),
            "0.1° to 170° across the width",
        )?;
        if let Some([cx, cy]) = self.principal_point_px {
            check(cx.is_finite() && cy.is_finite(), "camera.principal_point_px", format!("[{cx}, {cy}]"), "finite")?;
        }
        if let Distortion::BrownConrady { k1, k2, k3, p1, p2 } = self.distortion {
            check(
                [k1, k2, k3, p1, p2].iter().all(|c| c.is_finite()),
                "camera.distortion",
                format!("{:?}", self.distortion),
                "finite coefficients",
            )?;
        }
        Ok(())
    }

    /// Focal length in pixels.
    #[inline]
    pub fn focal_length_px(&self) -> f64 {
        self.focal_length_mm / self.pixel_pitch_um * 1000.0
    }

    /// Principal point, pixels.
    #[inline]
    pub fn principal_point(&self) -> [f64; 2] {
        self.principal_point_px
            .unwrap_or([(f64::from(self.width_px) - 1.0) * 0.5, (f64::from(self.height_px) - 1.0) * 0.5])
    }

    /// Full field of view across the width, degrees (pinhole, ignoring distortion).
    pub fn horizontal_fov_deg(&self) -> f64 {
        2.0 * (0.5 * f64::from(self.width_px) / self.focal_length_px()).atan().to_degrees()
    }

    /// Angle between the directions seen at the middle of the left and right image edges
    /// (`u = -0.5` and `u = width - 0.5` on the principal point's row), through the distortion,
    /// degrees: the field a lens really covers across the width. Equals
    /// [`Camera::horizontal_fov_deg`] for a centred pinhole; `None` where the distortion cannot
    /// be inverted at the edge.
    pub fn edge_to_edge_fov_deg(&self) -> Option<f64> {
        let [_, cy] = self.principal_point();
        let l = self.unproject([-0.5, cy]).ok()?;
        let r = self.unproject([f64::from(self.width_px) - 0.5, cy]).ok()?;
        Some(l.angle(&r).to_degrees())
    }

    /// Half-angle of the cone that contains the whole image (centre to the farthest corner,
    /// pinhole), radians: what a catalog cone search must cover.
    pub fn half_diagonal_fov_rad(&self) -> f64 {
        let [cx, cy] = self.principal_point();
        let (w, h) = (f64::from(self.width_px), f64::from(self.height_px));
        let dx = (cx + 0.5).max(w - 0.5 - cx);
        let dy = (cy + 0.5).max(h - 0.5 - cy);
        (dx.hypot(dy) / self.focal_length_px()).atan()
    }

    /// Pixel coordinates of a sensor-frame direction; `None` behind the camera (`z <= 0`) or
    /// for a non-finite vector. The point may lie outside the image: see [`Camera::contains`].
    pub fn project(&self, direction_sensor: &Vector3<f64>) -> Option<[f64; 2]> {
        let z = direction_sensor.z;
        if !(z > 0.0) || !direction_sensor.iter().all(|c| c.is_finite()) {
            return None;
        }
        let (pd, _) = self.distortion.apply(Vector2::new(direction_sensor.x / z, direction_sensor.y / z));
        let f = self.focal_length_px();
        let [cx, cy] = self.principal_point();
        Some([f * pd.x + cx, f * pd.y + cy])
    }

    /// Whether pixel coordinates fall on the image.
    #[inline]
    pub fn contains(&self, uv: [f64; 2]) -> bool {
        uv[0] >= -0.5
            && uv[1] >= -0.5
            && uv[0] < f64::from(self.width_px) - 0.5
            && uv[1] < f64::from(self.height_px) - 0.5
    }

    /// The unit sensor-frame direction seen at pixel coordinates `(u, v)`.
    ///
    /// Errors for non-finite coordinates and where the distortion cannot be inverted (Newton's
    /// method does not reach 1e-12 in normalised units within 20 steps, which happens only far
    /// outside the region a real lens model is fitted to).
    pub fn unproject(&self, uv: [f64; 2]) -> Result<Unit<Vector3<f64>>> {
        if !(uv[0].is_finite() && uv[1].is_finite()) {
            return Err(Error::InvalidConfig {
                field: "pixel coordinates",
                value: format!("[{}, {}]", uv[0], uv[1]),
                expected: "finite",
            });
        }
        let f = self.focal_length_px();
        let [cx, cy] = self.principal_point();
        let target = Vector2::new((uv[0] - cx) / f, (uv[1] - cy) / f);
        let mut p = target;
        if self.distortion != Distortion::None {
            let mut converged = false;
            for _ in 0..UNDISTORT_ITERATIONS {
                let (pd, jac) = self.distortion.apply(p);
                let r = pd - target;
                if r.norm() < UNDISTORT_TOLERANCE {
                    converged = true;
                    break;
                }
                let Some(inv) = jac.try_inverse() else { break };
                p -= inv * r;
            }
            if !converged {
                return Err(Error::InvalidConfig {
                    field: "pixel coordinates",
                    value: format!("[{}, {}]", uv[0], uv[1]),
                    expected: "a point where the lens distortion can be inverted",
                });
            }
        }
        Ok(Unit::new_normalize(Vector3::new(p.x, p.y, 1.0)))
    }
}

#[cfg(test)]
mod tests {

    /// Issue 31: sensors whose frame cannot be held, and fields no star tracker has, are refused
    /// with the value and the limit.
    #[test]
    fn oversized_sensors_and_degenerate_fields_are_refused() {
        let big = Camera { width_px: 100_000, height_px: 100_000, ..Camera::default() };
        let e = big.validate().unwrap_err().to_string();
        assert!(e.contains("100000x100000 (10000000000 pixels)") && e.contains("at most 67108864"), "{e}");
        let wide = Camera { width_px: u32::MAX, height_px: 1, ..Camera::default() };
        assert!(wide.validate().is_err());
        let long = Camera { focal_length_mm: 1e9, ..Camera::default() };
        let e = long.validate().unwrap_err().to_string();
        assert!(e.contains("field of view") && e.contains("0.1° to 170°"), "{e}");
        assert!(Camera { focal_length_mm: 1e-4, ..Camera::default() }.validate().is_err());
        assert!(Camera { width_px: 8192, height_px: 8192, ..Camera::default() }.validate().is_ok());
        Camera::default().validate().unwrap();
    }

    use super::*;
    use proptest::prelude::*;

    fn distorted() -> Camera {
        Camera {
            distortion: Distortion::BrownConrady { k1: -0.08, k2: 0.02, k3: -0.004, p1: 3e-4, p2: -2e-4 },
            principal_point_px: Some([515.2, 508.7]),
            ..Camera::default()
        }
    }

    #[test]
    fn default_camera_has_a_20_degree_field() {
        let c = Camera::default();
        assert!((c.focal_length_px() - 2909.0909).abs() < 1e-3);
        assert!((c.horizontal_fov_deg() - 19.96).abs() < 0.01, "{}", c.horizontal_fov_deg());
        assert_eq!(c.principal_point(), [511.5, 511.5]);
        // The boresight lands on the principal point.
        assert_eq!(c.project(&Vector3::z()), Some([511.5, 511.5]));
        // The half-diagonal cone reaches the corner pixel's outer corner.
        let corner = c.unproject([-0.5, -0.5]).unwrap();
        assert!((corner.z.acos() - c.half_diagonal_fov_rad()).abs() < 1e-12);
    }

    #[test]
    fn axes_follow_the_ros_optical_frame() {
        let c = Camera::default();
        let right = c.project(&Vector3::new(0.01, 0.0, 1.0)).unwrap();
        let down = c.project(&Vector3::new(0.0, 0.01, 1.0)).unwrap();
        assert!(right[0] > 511.5 && (right[1] - 511.5).abs() < 1e-12);
        assert!(down[1] > 511.5 && (down[0] - 511.5).abs() < 1e-12);
    }

    #[test]
    fn behind_the_camera_and_nan_do_not_project() {
        let c = Camera::default();
        assert_eq!(c.project(&Vector3::new(0.0, 0.0, -1.0)), None);
        assert_eq!(c.project(&Vector3::new(1.0, 0.0, 0.0)), None);
        assert_eq!(c.project(&Vector3::new(f64::NAN, 0.0, 1.0)), None);
        assert!(c.unproject([f64::NAN, 3.0]).is_err());
    }

    #[test]
    fn bad_cameras_are_rejected_with_the_field_named() {
        for (cam, field) in [
            (Camera { focal_length_mm: 0.0, ..Camera::default() }, "camera.focal_length_mm"),
            (Camera { focal_length_mm: -16.0, ..Camera::default() }, "camera.focal_length_mm"),
            (Camera { pixel_pitch_um: f64::NAN, ..Camera::default() }, "camera.pixel_pitch_um"),
            (Camera { width_px: 0, ..Camera::default() }, "camera.width_px"),
            (Camera { height_px: 0, ..Camera::default() }, "camera.height_px"),
            (
                Camera { principal_point_px: Some([f64::INFINITY, 1.0]), ..Camera::default() },
                "camera.principal_point_px",
            ),
        ] {
            let e = cam.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
        assert!(Camera::default().validate().is_ok());
        assert!(distorted().validate().is_ok());
    }

    #[test]
    fn distortion_jacobian_matches_finite_differences() {
        let d = distorted().distortion;
        let p = Vector2::new(0.12, -0.09);
        let (_, jac) = d.apply(p);
        let h = 1e-7;
        for k in 0..2 {
            let mut dp = Vector2::zeros();
            dp[k] = h;
            let num = (d.apply(p + dp).0 - d.apply(p - dp).0) / (2.0 * h);
            for i in 0..2 {
                assert!((num[i] - jac[(i, k)]).abs() < 1e-7, "d{i}/d{k}: {} vs {}", num[i], jac[(i, k)]);
            }
        }
    }

    proptest! {
        /// Back-projection inverts projection over the whole image, with and without distortion.
        #[test]
        fn pixel_to_direction_to_pixel_round_trips(u in -0.5f64..1023.49, v in -0.5f64..1023.49) {
            for cam in [Camera::default(), distorted()] {
                let dir = cam.unproject([u, v]).unwrap();
                prop_assert!((dir.norm() - 1.0).abs() < 1e-12);
                let back = cam.project(&dir).unwrap();
                prop_assert!((back[0] - u).abs() < 1e-7 && (back[1] - v).abs() < 1e-7, "{:?} -> {:?}", [u, v], back);
                prop_assert!(cam.contains(back));
            }
        }

        /// Projection then back-projection returns the direction.
        #[test]
        fn direction_to_pixel_to_direction_round_trips(x in -0.17f64..0.17, y in -0.17f64..0.17) {
            for cam in [Camera::default(), distorted()] {
                let dir = Unit::new_normalize(Vector3::new(x, y, 1.0));
                let uv = cam.project(&dir).unwrap();
                let back = cam.unproject(uv).unwrap();
                prop_assert!((back.into_inner() - dir.into_inner()).norm() < 1e-11);
            }
        }
    }
}
