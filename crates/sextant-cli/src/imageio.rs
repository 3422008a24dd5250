//! Reading star images Sextant did not render: PNG (8/16-bit), JPEG, TIFF and FITS, colour turned
//! to grey, into a [`Frame`] of DN with the bit depth the file had.
//!
//! # Conventions
//! - Pixel `(0, 0)` is the top-left corner of the image as a viewer shows it, `x` to the right,
//!   `y` down (the ROS `sensor_msgs/Image` convention every Sextant pixel coordinate uses).
//! - Colour images become grey with the Rec. 709 luma weights (the `image` crate's conversion).
//! - FITS: the first HDU holding a 2-D (or 3-D, first plane) image is read; `BZERO`/`BSCALE` are
//!   applied. FITS stores the bottom row first (its `y` axis points up, as ds9 and astropy's
//!   `origin="lower"` display it), so rows are reversed to give the top-down frame a viewer shows.
//!   Data within 0..=65535 are kept as they are (floats rounded to whole DN, and the read says
//!   so); anything else (negative values, larger ones) is scaled linearly from its
//!   minimum..maximum onto 0..=65535, and the read says so.

use anyhow::{bail, Context, Result};
use sextant_core::image::Frame;
use std::path::Path;

/// A decoded image.
#[derive(Debug)]
pub struct LoadedImage {
    /// The pixels, DN.
    pub frame: Frame,
    /// Bit depth of the DN (8 or 16): the ADC range the saturation level follows from.
    pub bits: u32,
    /// What the reader did that the user should know (a rescale, a colour conversion).
    pub notes: Vec<String>,
}

/// Read an image file by its content (FITS by its `SIMPLE  =` card, the rest by the `image`
/// crate's format detection).
pub fn read_image(path: &Path) -> Result<LoadedImage> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let img = if bytes.starts_with(b"SIMPLE  =") {
        read_fits(&bytes).with_context(|| format!("{}: FITS", path.display()))?
    } else {
        decode_raster(&bytes)
            .with_context(|| format!("{}: not a readable PNG, JPEG, TIFF or FITS image", path.display()))?
    };
    if img.frame.width == 0 || img.frame.height == 0 {
        bail!("{}: a {}x{} image has no pixels", path.display(), img.frame.width, img.frame.height);
    }
    Ok(img)
}

fn decode_raster(bytes: &[u8]) -> Result<LoadedImage> {
    use image::ColorType as C;
    let img = image::load_from_memory(bytes)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let mut notes = Vec::new();
    let colour = img.color();
    if !matches!(colour, C::L8 | C::L16 | C::La8 | C::La16) {
        notes.push(format!("{colour:?} converted to grey (Rec. 709 luma)"));
    }
    let (dn, bits) = match colour {
        C::L8 | C::La8 | C::Rgb8 | C::Rgba8 => (img.into_luma8().into_raw().into_iter().map(u16::from).collect(), 8),
        _ => (img.into_luma16().into_raw(), 16),
    };
    Ok(LoadedImage { frame: Frame { width: w, height: h, dn }, bits, notes })
}

/// One FITS header: its keyword values (as written) and where its data start.
struct FitsHeader {
    cards: Vec<(String, String)>,
    data_start: usize,
}

impl FitsHeader {
    fn get(&self, key: &str) -> Option<&str> {
        self.cards.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    fn int(&self, key: &str) -> Result<Option<i64>> {
        self.get(key)
            .map(|v| v.parse::<i64>().with_context(|| format!("header {key} = '{v}' is not an integer")))
            .transpose()
    }

    fn float(&self, key: &str, default: f64) -> Result<f64> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v
                .replace(['D', 'd'], "E")
                .parse::<f64>()
                .with_context(|| format!("header {key} = '{v}' is not a number")),
        }
    }
}

const BLOCK: usize = 2880;

fn parse_header(bytes: &[u8], start: usize) -> Result<FitsHeader> {
    let mut cards = Vec::new();
    let mut pos = start;
    loop {
        if pos + BLOCK > bytes.len() {
            bail!("header at byte {start} has no END card before the end of the file (truncated?)");
        }
        for card in bytes[pos..pos + BLOCK].chunks_exact(80) {
            let text = String::from_utf8_lossy(card);
            let key = text[..8].trim().to_string();
            if key == "END" {
                return Ok(FitsHeader { cards, data_start: pos + BLOCK });
            }
            if text.get(8..10) == Some("= ") {
                let raw = &text[10..];
                // A quoted string keeps its content; otherwise the value ends at a comment.
                let value = if let Some(rest) = raw.trim_start().strip_prefix('\'') {
                    rest.split('\'').next().unwrap_or("").trim_end().to_string()
                } else {
                    raw.split('/').next().unwrap_or("").trim().to_string()
                };
                cards.push((key, value));
            }
        }
        pos += BLOCK;
    }
}

fn read_fits(bytes: &[u8]) -> Result<LoadedImage> {
    let mut start = 0;
    let mut hdu = 0;
    while start < bytes.len() {
        let h = parse_header(bytes, start)?;
        let bitpix = h.int("BITPIX")?.context("no BITPIX card")?;
        let naxis = h.int("NAXIS")?.context("no NAXIS card")?;
        let dims: Vec<i64> =
            (1..=naxis).map(|i| h.int(&format!("NAXIS{i}"))?.context("missing NAXISn")).collect::<Result<_>>()?;
        if dims.iter().any(|&d| d < 0) {
            bail!("HDU {hdu}: negative axis length {dims:?}");
        }
        let elements: i64 = if naxis == 0 { 0 } else { dims.iter().product() };
        let pcount = h.int("PCOUNT")?.unwrap_or(0);
        let gcount = h.int("GCOUNT")?.unwrap_or(1);
        let bytes_per = (bitpix.unsigned_abs() / 8) as usize;
        if ![8, 16, 32, 64, -32, -64].contains(&bitpix) {
            bail!("HDU {hdu}: BITPIX {bitpix} is not a FITS pixel type");
        }
        let data_len = (bytes_per as i64 * gcount * (pcount + elements)) as usize;
        let is_image = hdu == 0 || h.get("XTENSION").is_some_and(|x| x.trim() == "IMAGE");
        if is_image && naxis >= 2 && dims[0] > 0 && dims[1] > 0 {
            let (w, rows) = (dims[0] as usize, dims[1] as usize);
            let n = w * rows;
            let end = h.data_start + n * bytes_per;
            if end > bytes.len() {
                bail!(
                    "HDU {hdu}: {w}x{rows} pixels of BITPIX {bitpix} need {} bytes, the file has {} (truncated?)",
                    n * bytes_per,
                    bytes.len() - h.data_start
                );
            }
            let raw = &bytes[h.data_start..end];
            let (bzero, bscale) = (h.float("BZERO", 0.0)?, h.float("BSCALE", 1.0)?);
            let value = |i: usize| -> f64 {
                let b = &raw[i * bytes_per..(i + 1) * bytes_per];
                let v = match bitpix {
                    8 => f64::from(b[0]),
                    16 => f64::from(i16::from_be_bytes([b[0], b[1]])),
                    32 => f64::from(i32::from_be_bytes([b[0], b[1], b[2], b[3]])),
                    64 => i64::from_be_bytes(b.try_into().expect("8 bytes")) as f64,
                    -32 => f64::from(f32::from_be_bytes([b[0], b[1], b[2], b[3]])),
                    _ => f64::from_be_bytes(b.try_into().expect("8 bytes")),
                };
                bzero + bscale * v
            };
            let values: Vec<f64> = (0..n).map(value).collect();
            let finite = || values.iter().copied().filter(|v| v.is_finite());
            let lo = finite().fold(f64::INFINITY, f64::min);
            let hi = finite().fold(f64::NEG_INFINITY, f64::max);
            if !lo.is_finite() {
                bail!("HDU {hdu}: no finite pixel value");
            }
            let mut notes = Vec::new();
            if naxis > 2 && dims[2..].iter().any(|&d| d > 1) {
                notes.push(format!("HDU {hdu} has axes {dims:?}: the first {w}x{rows} plane is read"));
            }
            // Values already in the DN range (integers, or floats such as calibrated DN) are
            // kept (floats rounded); anything else is rescaled.
            let in_range = lo >= 0.0 && hi <= 65535.0;
            if in_range && bitpix < 0 && finite().any(|v| v.fract() != 0.0) {
                notes.push(format!("HDU {hdu}: floating-point values rounded to whole DN"));
            }
            let map: Box<dyn Fn(f64) -> u16> = if in_range {
                Box::new(|v: f64| if v.is_finite() { v.round() as u16 } else { 0 })
            } else {
                notes.push(format!("HDU {hdu}: values {lo}..{hi} scaled linearly onto 0..65535"));
                let span = (hi - lo).max(f64::MIN_POSITIVE);
                Box::new(move |v: f64| if v.is_finite() { ((v - lo) / span * 65535.0).round() as u16 } else { 0 })
            };
            let bits = if bitpix == 8 { 8 } else { 16 };
            // Bottom row first in the file: reverse the rows.
            let mut dn = Vec::with_capacity(n);
            for r in (0..rows).rev() {
                dn.extend(values[r * w..(r + 1) * w].iter().map(|&v| map(v)));
            }
            return Ok(LoadedImage { frame: Frame { width: w, height: rows, dn }, bits, notes });
        }
        start = h.data_start + data_len.div_ceil(BLOCK) * BLOCK;
        hdu += 1;
    }
    bail!("no image HDU (no HDU with a 2-D image of at least 1x1 pixels in {hdu} HDU(s))")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn card(s: &str) -> Vec<u8> {
        let mut c = s.as_bytes().to_vec();
        c.resize(80, b' ');
        c
    }

    fn fits(cards: &[&str], data: &[u8]) -> Vec<u8> {
        let mut out: Vec<u8> = cards.iter().flat_map(|c| card(c)).collect();
        out.extend(card("END"));
        out.resize(out.len().div_ceil(BLOCK) * BLOCK, b' ');
        out.extend_from_slice(data);
        out.resize(out.len().div_ceil(BLOCK) * BLOCK, 0);
        out
    }

    #[test]
    fn fits_16_bit_unsigned_with_bzero_is_read_bottom_row_first() {
        // 3x2 image, rows stored bottom first: bottom row 1 2 3, top row 4 5 6.
        let vals: [i32; 6] = [1, 2, 3, 4, 5, 65535];
        let data: Vec<u8> = vals.iter().flat_map(|&v| ((v - 32768) as i16).to_be_bytes()).collect();
        let f = fits(
            &[
                "SIMPLE  =                    T",
                "BITPIX  =                   16",
                "NAXIS   =                    2",
                "NAXIS1  =                    3",
                "NAXIS2  =                    2",
                "BZERO   =                32768",
                "BSCALE  =                    1",
            ],
            &data,
        );
        let img = read_fits(&f).unwrap();
        assert_eq!((img.frame.width, img.frame.height, img.bits), (3, 2, 16));
        assert_eq!(img.frame.dn, vec![4, 5, 65535, 1, 2, 3]);
        assert!(img.notes.is_empty());
    }

    #[test]
    fn fits_without_an_image_and_truncated_fits_are_clear_errors() {
        let empty = fits(
            &["SIMPLE  =                    T", "BITPIX  =                    8", "NAXIS   =                    0"],
            &[],
        );
        let e = read_fits(&empty).unwrap_err().to_string();
        assert!(e.contains("no image HDU"), "{e}");
        let mut cut = fits(
            &[
                "SIMPLE  =                    T",
                "BITPIX  =                    8",
                "NAXIS   =                    2",
                "NAXIS1  =                  100",
                "NAXIS2  =                  100",
            ],
            &[7u8; 100],
        );
        cut.truncate(BLOCK + 500);
        let e = read_fits(&cut).unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
        let e = read_fits(&card("SIMPLE  =                    T")).unwrap_err().to_string();
        assert!(e.contains("END"), "{e}");
    }

    #[test]
    fn fits_floats_are_rescaled_and_said_so() {
        let vals: [f32; 4] = [-1.0, 0.0, 1.0, 3.0];
        let data: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
        let f = fits(
            &[
                "SIMPLE  =                    T",
                "BITPIX  =                  -32",
                "NAXIS   =                    2",
                "NAXIS1  =                    2",
                "NAXIS2  =                    2",
            ],
            &data,
        );
        let img = read_fits(&f).unwrap();
        assert_eq!(img.frame.dn, vec![32768, 65535, 0, 16384]);
        assert!(img.notes[0].contains("scaled"), "{:?}", img.notes);
    }

    #[test]
    fn fits_floats_in_the_dn_range_are_kept() {
        let vals: [f32; 4] = [56.0, 57.4, 1023.0, 0.0];
        let data: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
        let cards = [
            "SIMPLE  =                    T",
            "BITPIX  =                  -32",
            "NAXIS   =                    2",
            "NAXIS1  =                    2",
            "NAXIS2  =                    2",
        ];
        let img = read_fits(&fits(&cards, &data)).unwrap();
        assert_eq!(img.frame.dn, vec![1023, 0, 56, 57]);
        assert!(img.notes[0].contains("rounded"), "{:?}", img.notes);
    }

    #[test]
    fn garbage_and_empty_files_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.png");
        std::fs::write(&p, b"not an image").unwrap();
        let e = format!("{:#}", read_image(&p).unwrap_err());
        assert!(e.contains("not a readable"), "{e}");
        let e = format!("{:#}", read_image(&dir.path().join("missing.png")).unwrap_err());
        assert!(e.contains("reading"), "{e}");
    }
}
