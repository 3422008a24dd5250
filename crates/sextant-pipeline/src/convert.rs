//! Core types to and from messages, with every check a message from another process needs.
//!
//! Images: `mono16`/`16UC1` (either byte order) and `mono8`/`8UC1` are read; Sextant writes
//! `mono16`, little endian, `step = 2 * width`. Camera info: `k` gives `fx = fy`, `cx`, `cy`
//! (square pixels only); `plumb_bob` `d = [k1, k2, p1, p2, k3]` is the core's Brown–Conrady model
//! (same OpenCV convention). Quaternions are `(x, y, z, w)` `inertial_from_sensor`.

use anyhow::{bail, ensure, Result};
use sextant_core::attitude::Attitude;
use sextant_core::camera::{Camera, Distortion};
use sextant_core::image::Frame;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::Quaternion;
use sextant_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use sextant_msgs::std_msgs::Header;

/// A header.
pub fn header(stamp: Time, frame_id: &str) -> Header {
    Header { stamp, frame_id: frame_id.to_string() }
}

/// The frame as a `mono16` little-endian image.
pub fn image_from_frame(frame: &Frame, header: Header) -> Image {
    let mut data = vec![0u8; frame.dn.len() * 2];
    for (bytes, v) in data.chunks_exact_mut(2).zip(&frame.dn) {
        bytes.copy_from_slice(&v.to_le_bytes());
    }
    Image {
        header,
        height: frame.height as u32,
        width: frame.width as u32,
        encoding: "mono16".into(),
        is_bigendian: 0,
        step: frame.width as u32 * 2,
        data,
    }
}

/// The image as a frame of DN. Errors name what is wrong: unknown encoding, zero size, a `step`
/// shorter than a row, a data length that is not `step * height`.
pub fn frame_from_image(img: &Image) -> Result<Frame> {
    let bytes_per_px = match img.encoding.as_str() {
        "mono16" | "16UC1" => 2,
        "mono8" | "8UC1" => 1,
        other => bail!("image encoding '{other}' is not supported (mono16, 16UC1, mono8, 8UC1)"),
    };
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    ensure!(w > 0 && h > 0, "empty image ({w}x{h})");
    ensure!(step >= w * bytes_per_px, "step {step} is shorter than a row of {w} {} pixels", img.encoding);
    ensure!(
        img.data.len() == step * h,
        "image data is {} bytes, expected step {step} x height {h} = {}",
        img.data.len(),
        step * h
    );
    let mut dn = Vec::with_capacity(w * h);
    for row in img.data.chunks_exact(step) {
        let row = &row[..w * bytes_per_px];
        if bytes_per_px == 1 {
            dn.extend(row.iter().map(|&b| u16::from(b)));
        } else if img.is_bigendian != 0 {
            dn.extend(row.chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])));
        } else {
            dn.extend(row.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])));
        }
    }
    Ok(Frame { width: w, height: h, dn })
}

/// The `format` of Sextant's compressed frames (image_transport's `compressed` convention:
/// raw encoding; codec `compressed` encoding).
pub const COMPRESSED_FORMAT: &str = "mono16; png compressed mono16";

/// The frame's DN as a 16-bit grey PNG (fast deflate, `Up` filter; big-endian samples, as PNG
/// stores them).
pub fn png_mono16(frame: &Frame) -> Result<Vec<u8>> {
    let be: Vec<u8> = frame.dn.iter().flat_map(|v| v.to_be_bytes()).collect();
    let mut out = Vec::with_capacity(be.len() / 2);
    {
        let mut enc = png::Encoder::new(&mut out, frame.width as u32, frame.height as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        enc.set_compression(png::Compression::Fast);
        enc.set_filter(png::FilterType::Up);
        let mut w = enc.write_header()?;
        w.write_image_data(&be)?;
        w.finish()?;
    }
    Ok(out)
}

/// A frame as `sensor_msgs/CompressedImage`: [`png_mono16`] of the DN, with the raw image's
/// header.
pub fn compressed_from_frame(frame: &Frame, header: Header) -> Result<CompressedImage> {
    Ok(CompressedImage { header, format: COMPRESSED_FORMAT.into(), data: png_mono16(frame)? })
}

/// A compressed frame back to DN (PNG 8- or 16-bit grey).
pub fn frame_from_compressed(img: &CompressedImage) -> Result<Frame> {
    ensure!(img.format.contains("png"), "compressed image format '{}' is not PNG", img.format);
    let mut dec = png::Decoder::new(std::io::Cursor::new(&img.data));
    dec.set_transformations(png::Transformations::IDENTITY);
    let mut reader = dec.read_info()?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf)?;
    ensure!(info.color_type == png::ColorType::Grayscale, "PNG is not grey ({:?})", info.color_type);
    let (w, h) = (info.width as usize, info.height as usize);
    let dn = match info.bit_depth {
        png::BitDepth::Sixteen => buf[..w * h * 2].chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])).collect(),
        png::BitDepth::Eight => buf[..w * h].iter().map(|&b| u16::from(b)).collect(),
        d => bail!("PNG bit depth {d:?} is not supported (8 or 16)"),
    };
    Ok(Frame { width: w, height: h, dn })
}

/// The camera as `CameraInfo`.
pub fn camera_info(camera: &Camera, header: Header) -> CameraInfo {
    let f = camera.focal_length_px();
    let [cx, cy] = camera.principal_point();
    let (distortion_model, d) = match camera.distortion {
        Distortion::None => ("plumb_bob".to_string(), vec![0.0; 5]),
        Distortion::BrownConrady { k1, k2, k3, p1, p2 } => ("plumb_bob".to_string(), vec![k1, k2, p1, p2, k3]),
    };
    CameraInfo {
        header,
        height: camera.height_px,
        width: camera.width_px,
        distortion_model,
        d,
        k: [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: Default::default(),
    }
}

/// The camera `info` describes, keeping `base`'s pixel pitch (CameraInfo has focal lengths in
/// pixels only). Errors for non-square pixels, non-finite or non-positive values, and
/// distortion models other than `plumb_bob` (or none).
pub fn camera_from_info(info: &CameraInfo, base: &Camera) -> Result<Camera> {
    let [fx, _, cx, _, fy, cy, ..] = info.k;
    ensure!(info.width > 0 && info.height > 0, "camera info has an empty image size {}x{}", info.width, info.height);
    ensure!(
        [fx, fy, cx, cy].iter().all(|v| v.is_finite()) && fx > 0.0,
        "camera info k {:?} is not a camera matrix",
        info.k
    );
    ensure!(((fx - fy) / fx).abs() < 1e-6, "camera info has fx {fx} != fy {fy}: only square pixels are supported");
    let distortion = match (info.distortion_model.as_str(), info.d.as_slice()) {
        (_, d) if d.iter().all(|&c| c == 0.0) => Distortion::None,
        ("plumb_bob" | "rational_polynomial", [k1, k2, p1, p2, k3, rest @ ..]) if rest.iter().all(|&c| c == 0.0) => {
            Distortion::BrownConrady { k1: *k1, k2: *k2, k3: *k3, p1: *p1, p2: *p2 }
        }
        ("plumb_bob", [k1, k2, p1, p2]) => Distortion::BrownConrady { k1: *k1, k2: *k2, k3: 0.0, p1: *p1, p2: *p2 },
        (model, d) => bail!("camera info distortion '{model}' {d:?} is not supported (plumb_bob)"),
    };
    let camera = Camera {
        width_px: info.width,
        height_px: info.height,
        focal_length_mm: fx * base.pixel_pitch_um / 1000.0,
        pixel_pitch_um: base.pixel_pitch_um,
        principal_point_px: Some([cx, cy]),
        distortion,
    };
    camera.validate()?;
    Ok(camera)
}

/// The attitude of a quaternion message. Errors for non-finite components; a norm off by more
/// than 1e-3 is an error too (a bug upstream), smaller deviations are normalised.
pub fn attitude_from_msg(q: &Quaternion) -> Result<Attitude> {
    let c = [q.x, q.y, q.z, q.w];
    ensure!(c.iter().all(|v| v.is_finite()), "quaternion {c:?} is not finite");
    let n = c.iter().map(|v| v * v).sum::<f64>().sqrt();
    ensure!((n - 1.0).abs() <= 1e-3, "quaternion {c:?} has norm {n}, expected 1");
    Ok(Attitude::from_xyzw(q.x / n, q.y / n, q.z / n, q.w / n)?)
}

/// The attitude as a quaternion message.
pub fn msg_from_attitude(a: &Attitude) -> Quaternion {
    Quaternion::from(a.to_xyzw())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_compressed_frame_decodes_to_the_same_dn() {
        let dn: Vec<u16> = (0..64 * 48).map(|i| ((i * 37) % 1024) as u16).collect();
        let frame = Frame { width: 64, height: 48, dn };
        let c = compressed_from_frame(&frame, header(Time::default(), "star_tracker")).unwrap();
        assert_eq!(c.format, COMPRESSED_FORMAT);
        assert_eq!(&c.data[1..4], b"PNG");
        assert_eq!(frame_from_compressed(&c).unwrap(), frame);
        let bad = CompressedImage { data: vec![1, 2, 3], ..c.clone() };
        assert!(frame_from_compressed(&bad).is_err());
        let jpeg = CompressedImage { format: "mono8; jpeg compressed mono8".into(), ..c };
        assert!(frame_from_compressed(&jpeg).unwrap_err().to_string().contains("not PNG"));
    }

    #[test]
    fn images_round_trip_and_bad_ones_are_refused() {
        let frame = Frame { width: 3, height: 2, dn: vec![0, 1, 1023, 256, 65535, 7] };
        let img = image_from_frame(&frame, Header::default());
        assert_eq!(img.data.len(), 12);
        assert_eq!(frame_from_image(&img).unwrap(), frame);

        let mut be = img.clone();
        be.is_bigendian = 1;
        be.data = frame.dn.iter().flat_map(|v| v.to_be_bytes()).collect();
        assert_eq!(frame_from_image(&be).unwrap(), frame);

        let mut padded = img.clone();
        padded.step = 8;
        padded.data = img.data.chunks(6).flat_map(|r| r.iter().copied().chain([9, 9])).collect();
        assert_eq!(frame_from_image(&padded).unwrap(), frame);

        let mono8 = Image { encoding: "mono8".into(), step: 3, data: vec![1, 2, 3, 4, 5, 6], ..img.clone() };
        assert_eq!(frame_from_image(&mono8).unwrap().dn, vec![1, 2, 3, 4, 5, 6]);

        let err = |i: Image| frame_from_image(&i).unwrap_err().to_string();
        assert!(err(Image { encoding: "rgb8".into(), ..img.clone() }).contains("'rgb8' is not supported"));
        assert!(err(Image { width: 0, ..img.clone() }).contains("empty image"));
        assert!(err(Image { step: 4, ..img.clone() }).contains("shorter than a row"));
        assert!(err(Image { data: vec![0; 11], ..img.clone() }).contains("expected step 6 x height 2 = 12"));
        assert!(err(Image::default()).contains("encoding ''"));
    }

    #[test]
    fn camera_info_round_trips() {
        let cam = Camera {
            distortion: Distortion::BrownConrady { k1: -0.01, k2: 0.002, k3: 0.0001, p1: 1e-4, p2: -2e-4 },
            principal_point_px: Some([510.0, 515.5]),
            ..Camera::default()
        };
        let info = camera_info(&cam, Header::default());
        let back = camera_from_info(&info, &Camera::default()).unwrap();
        assert!((back.focal_length_mm - cam.focal_length_mm).abs() < 1e-12);
        assert_eq!(back.distortion, cam.distortion);
        assert_eq!(back.principal_point_px, cam.principal_point_px);
        let plain = camera_from_info(&camera_info(&Camera::default(), Header::default()), &Camera::default()).unwrap();
        assert_eq!(plain.distortion, Distortion::None);

        let mut bad = info.clone();
        bad.k[4] *= 1.01;
        assert!(camera_from_info(&bad, &cam).unwrap_err().to_string().contains("square pixels"));
        let mut bad = info.clone();
        bad.k[0] = f64::NAN;
        assert!(camera_from_info(&bad, &cam).is_err());
        let mut bad = info;
        bad.distortion_model = "equidistant".into();
        assert!(camera_from_info(&bad, &cam).unwrap_err().to_string().contains("equidistant"));
    }

    #[test]
    fn quaternions_are_checked() {
        let a = Attitude::from_ra_dec_roll_deg(10.0, 20.0, 30.0).unwrap();
        let q = msg_from_attitude(&a);
        assert!(attitude_from_msg(&q).unwrap().angle_to(&a) < 1e-12);
        assert!(attitude_from_msg(&Quaternion { x: f64::NAN, ..q }).unwrap_err().to_string().contains("not finite"));
        assert!(attitude_from_msg(&Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 })
            .unwrap_err()
            .to_string()
            .contains("norm"));
        let slightly = Quaternion { w: q.w * (1.0 + 1e-5), ..q };
        assert!(attitude_from_msg(&slightly).is_ok());
    }
}
