//! `sensor_msgs`.

use crate::geometry_msgs::{Quaternion, Vector3};
use crate::std_msgs::Header;
use serde::{Deserialize, Serialize};

/// `sensor_msgs/msg/Image`. Sextant publishes `mono16` (little endian, 10-bit values by default);
/// the centroider also accepts `mono8`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// Mid-exposure stamp and the sensor frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`mono16`, `mono8`, ...).
    pub encoding: String,
    /// 1 when multi-byte pixels are big endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixel bytes, `step * height` of them.
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/RegionOfInterest`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    /// Leftmost column.
    pub x_offset: u32,
    /// Top row.
    pub y_offset: u32,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Whether to rectify.
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`: the pinhole model (`k`, row-major 3x3) and distortion
/// (`plumb_bob`: `d = [k1, k2, p1, p2, k3]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    /// Stamp and sensor frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob` (Brown–Conrady) or empty.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsics `[fx 0 cx; 0 fy cy; 0 0 1]`.
    pub k: [f64; 9],
    /// Rectification (identity).
    pub r: [f64; 9],
    /// Projection `[fx 0 cx 0; 0 fy cy 0; 0 0 1 0]`.
    pub p: [f64; 12],
    /// Horizontal binning.
    pub binning_x: u32,
    /// Vertical binning.
    pub binning_y: u32,
    /// Region of interest (all zero: the full image).
    pub roi: RegionOfInterest,
}

crate::ros_message!(Image, "sensor_msgs", "Image", "../defs/sensor_msgs/Image.msg", [Header]);
crate::ros_message!(
    RegionOfInterest,
    "sensor_msgs",
    "RegionOfInterest",
    "../defs/sensor_msgs/RegionOfInterest.msg",
    []
);
crate::ros_message!(
    CameraInfo,
    "sensor_msgs",
    "CameraInfo",
    "../defs/sensor_msgs/CameraInfo.msg",
    [Header, RegionOfInterest]
);

/// `sensor_msgs/msg/CompressedImage`: the image_transport `compressed` convention. Sextant
/// publishes `format = "mono16; png compressed mono16"` (16-bit grey PNG, the pixel values of the
/// raw `mono16` image unchanged) on `<image topic>/compressed`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Stamp (mid-exposure) and sensor frame, as the raw image's.
    pub header: Header,
    /// `"<raw encoding>; <codec> compressed <encoding>"`.
    pub format: String,
    /// The encoded file (PNG bytes).
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

crate::ros_message!(
    CompressedImage,
    "sensor_msgs",
    "CompressedImage",
    "../defs/sensor_msgs/CompressedImage.msg",
    [Header]
);

/// `sensor_msgs/msg/Imu`. Sextant's nodes read `angular_velocity`, rad/s, expressed in
/// `header.frame_id` (the spacecraft body frame or the sensor frame) at `header.stamp`: the gyro
/// rate for smear prediction and tracking (docs/streaks.md). A covariance whose element 0 is -1
/// marks that estimate absent (an `angular_velocity` so marked is not used).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Imu {
    /// Sample time and the frame of the vectors.
    pub header: Header,
    /// Orientation (Sextant ignores it).
    pub orientation: Quaternion,
    /// Row-major, rad²; element 0 -1 when absent.
    pub orientation_covariance: [f64; 9],
    /// Body rate, rad/s.
    pub angular_velocity: Vector3,
    /// Row-major, (rad/s)²; element 0 -1 when absent.
    pub angular_velocity_covariance: [f64; 9],
    /// Acceleration, m/s² (Sextant ignores it).
    pub linear_acceleration: Vector3,
    /// Row-major, (m/s²)²; element 0 -1 when absent.
    pub linear_acceleration_covariance: [f64; 9],
}

crate::ros_message!(Imu, "sensor_msgs", "Imu", "../defs/sensor_msgs/Imu.msg", [Header, Quaternion, Vector3]);
