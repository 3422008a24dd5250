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

//!
//! # Limits
//! No file makes the reader allocate more than its pixel limit allows ([`ReadLimits`]): the
//! image's size is read from its header and checked *before* any pixel buffer exists, every size
//! computed from a header is checked arithmetic (a header that declares 2⁶³ pixels is an error,
//! not an overflow), and a FITS file is converted in two passes over its bytes (no copy of the
//! image as `f64`). The limit is [`DEFAULT_MAX_PIXELS`] unless `SEXTANT_MAX_PIXELS` says
//! otherwise.

use anyhow::{anyhow, bail, Context, Result};
use sextant_core::image::Frame;
use std::path::Path;

/// The pixel limit when `SEXTANT_MAX_PIXELS` is not set: 2²⁶ = 67,108,864 pixels (a 60-megapixel
/// full-frame camera fits; a frame that large takes about 1 GB through detection).
pub const DEFAULT_MAX_PIXELS: u64 = 1 << 26;

/// The environment variable that raises (or lowers) the pixel limit.
pub const MAX_PIXELS_ENV: &str = "SEXTANT_MAX_PIXELS";

/// What an image file may make the reader allocate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadLimits {
    /// Largest image, pixels (width × height of the plane read).
    pub max_pixels: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self { max_pixels: DEFAULT_MAX_PIXELS }
    }
}

impl ReadLimits {
    /// The limits of this process: [`DEFAULT_MAX_PIXELS`], or `SEXTANT_MAX_PIXELS` when set.
    pub fn from_env() -> Result<Self> {
        match std::env::var(MAX_PIXELS_ENV) {
            Err(_) => Ok(Self::default()),
            Ok(v) => match v.trim().parse::<u64>() {
                Ok(n) if n > 0 => Ok(Self { max_pixels: n }),
                _ => bail!("{MAX_PIXELS_ENV}={v:?}: expected a whole number of pixels above 0, e.g. 100000000"),
            },
        }
    }

    /// The largest file read: every supported format stores a pixel in at most 16 bytes
    /// (uncompressed RGBA of 32-bit floats), plus 16 MiB of headers and other HDUs.
    fn max_file_bytes(&self) -> u64 {
        self.max_pixels.saturating_mul(16).saturating_add(16 << 20)
    }

    /// Refuse a `width`×`height` image over the limit, before anything is allocated for it.
    fn check(&self, width: u64, height: u64) -> Result<()> {
        match width.checked_mul(height) {
            Some(n) if n <= self.max_pixels => Ok(()),
            n => Err(anyhow!(
                "a {width}x{height} image ({} pixels) is over the reader's limit of {} pixels; \
                 set {MAX_PIXELS_ENV}=N to read larger images",
                n.map_or_else(|| "over 2^64".to_string(), |n| n.to_string()),
                self.max_pixels
            )),
        }
    }
}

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
/// crate's format detection), within the limits of [`ReadLimits::from_env`].
pub fn read_image(path: &Path) -> Result<LoadedImage> {
    read_image_within(path, &ReadLimits::from_env()?)
}

/// [`read_image`] within the given limits.
pub fn read_image_within(path: &Path, limits: &ReadLimits) -> Result<LoadedImage> {
    let len = std::fs::metadata(path).with_context(|| format!("reading {}", path.display()))?.len();
    if len > limits.max_file_bytes() {
        bail!(
            "{}: the file is {len} bytes, over the {} a {}-pixel image can take in any supported \
             format; set {MAX_PIXELS_ENV}=N to read larger images",
            path.display(),
            limits.max_file_bytes(),
            limits.max_pixels
        );
    }
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    decode_image(&bytes, limits, &path.display().to_string())
}

/// Decode an image held in memory (see [`read_image`]); `name` (a path) leads every error.
pub fn decode_image(bytes: &[u8], limits: &ReadLimits, name: &str) -> Result<LoadedImage> {
    let img = if bytes.starts_with(b"SIMPLE  =") {
        read_fits(bytes, limits).with_context(|| format!("{name}: FITS"))?
    } else {
        decode_raster(bytes, limits).with_context(|| format!("{name}: not a readable PNG, JPEG, TIFF or FITS image"))?
    };
    if img.frame.width == 0 || img.frame.height == 0 {
        bail!("{name}: a {}x{} image has no pixels", img.frame.width, img.frame.height);
    }
    Ok(img)
}

/// The `image` crate's error, said for a user: a file that ends early is called truncated.
fn raster_error(e: image::ImageError) -> anyhow::Error {
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(&e);
    while let Some(c) = cause {
        // The TIFF decoder keeps its io::Error out of the source chain: its text is std's.
        if c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::UnexpectedEof)
            || c.to_string().contains("failed to fill whole buffer")
        {
            return anyhow!("the file ends before its pixel data do (truncated, or a size in its header is wrong)");
        }
        cause = c.source();
    }
    anyhow!(e)
}

fn decode_raster(bytes: &[u8], limits: &ReadLimits) -> Result<LoadedImage> {
    use image::ColorType as C;
    let reader = || -> Result<image::io::Reader<std::io::Cursor<&[u8]>>> {
        Ok(image::io::Reader::new(std::io::Cursor::new(bytes)).with_guessed_format()?)
    };
    if reader()?.format().is_none() {
        bail!("the format is not recognised");
    }
    // The header alone first: the size is checked before the decoder allocates anything.
    let (w, h) = reader()?.into_dimensions().map_err(raster_error)?;
    limits.check(u64::from(w), u64::from(h))?;
    let mut decoder = reader()?;
    let mut decoder_limits = image::io::Limits::default();
    decoder_limits.max_image_width = Some(w);
    decoder_limits.max_image_height = Some(h);
    decoder_limits.max_alloc = Some(limits.max_pixels.saturating_mul(16));
    decoder.limits(decoder_limits);
    let img = decoder.decode().map_err(raster_error)?;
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

    /// An integer card that must be within `range` when present.
    fn int_in(&self, key: &str, range: std::ops::RangeInclusive<i64>) -> Result<Option<i64>> {
        match self.int(key)? {
            Some(v) if !range.contains(&v) => {
                bail!("header {key} = {v} is outside {}..={}", range.start(), range.end())
            }
            v => Ok(v),
        }
    }

    fn float(&self, key: &str, default: f64) -> Result<f64> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => match v.replace(['D', 'd'], "E").parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => bail!("header {key} = '{v}' is not a finite number"),
            },
        }
    }
}

const BLOCK: usize = 2880;

/// Parse the header that starts at byte `start` (a multiple of [`BLOCK`] inside `bytes`). Cards
/// are read as bytes: a keyword or value with non-ASCII bytes is read lossily, never sliced
/// inside a character.
fn parse_header(bytes: &[u8], start: usize) -> Result<FitsHeader> {
    let mut cards = Vec::new();
    let mut pos = start;
    loop {
        let Some(block) = pos.checked_add(BLOCK).and_then(|end| bytes.get(pos..end)) else {
            bail!("header at byte {start} has no END card before the end of the file (truncated?)");
        };
        for card in block.chunks_exact(80) {
            let key = String::from_utf8_lossy(&card[..8]).trim().to_string();
            if key == "END" {
                return Ok(FitsHeader { cards, data_start: pos + BLOCK });
            }
            if &card[8..10] == b"= " {
                let raw = String::from_utf8_lossy(&card[10..]);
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

/// A FITS size that does not fit in 64 bits (or in memory) is a header error.
fn fits_size(what: &str, v: Option<u64>) -> Result<u64> {
    v.ok_or_else(|| anyhow!("{what} overflows 64 bits: the header's sizes are not a real file's"))
}

fn read_fits(bytes: &[u8], limits: &ReadLimits) -> Result<LoadedImage> {
    let mut start = 0usize;
    let mut hdu = 0;
    while start < bytes.len() {
        let h = parse_header(bytes, start).map_err(|e| anyhow!("HDU {hdu}: {e}"))?;
        let bitpix = h.int("BITPIX")?.with_context(|| format!("HDU {hdu}: no BITPIX card"))?;
        if ![8, 16, 32, 64, -32, -64].contains(&bitpix) {
            bail!("HDU {hdu}: BITPIX {bitpix} is not a FITS pixel type (8, 16, 32, 64, -32 or -64)");
        }
        let naxis = h.int_in("NAXIS", 0..=999)?.with_context(|| format!("HDU {hdu}: no NAXIS card"))?;
        let dims: Vec<u64> = (1..=naxis)
            .map(|i| {
                let key = format!("NAXIS{i}");
                let v = h.int_in(&key, 0..=i64::MAX)?.with_context(|| format!("HDU {hdu}: no {key} card"))?;
                Ok(v.unsigned_abs())
            })
            .collect::<Result<_>>()?;
        let bytes_per = bitpix.unsigned_abs() / 8;
        let pcount = h.int_in("PCOUNT", 0..=i64::MAX)?.unwrap_or(0).unsigned_abs();
        let gcount = h.int_in("GCOUNT", 0..=i64::MAX)?.unwrap_or(1).unsigned_abs();
        let is_image = hdu == 0 || h.get("XTENSION").is_some_and(|x| x.trim() == "IMAGE");
        if is_image && naxis >= 2 && dims[0] > 0 && dims[1] > 0 {
            limits.check(dims[0], dims[1]).map_err(|e| anyhow!("HDU {hdu}: {e}"))?;
            // Within the limit, so these products fit in usize.
            let (w, rows) = (dims[0] as usize, dims[1] as usize);
            let n = w * rows;
            let need = n * bytes_per as usize;
            let available = bytes.len() - h.data_start.min(bytes.len());
            if need > available {
                bail!(
                    "HDU {hdu}: {w}x{rows} pixels of BITPIX {bitpix} need {need} bytes, the file has {available} \
                     after the header (truncated?)"
                );
            }
            return fits_image(&bytes[h.data_start..h.data_start + need], &h, hdu, bitpix, &dims, (w, rows));
        }
        // The next HDU starts after this one's data, padded to whole blocks.
        let elements = if naxis == 0 {
            0
        } else {
            fits_size("the product of the axes", dims.iter().try_fold(1u64, |a, &d| a.checked_mul(d)))?
        };
        let data_len = fits_size(
            "the data size",
            pcount.checked_add(elements).and_then(|e| e.checked_mul(gcount)).and_then(|e| e.checked_mul(bytes_per)),
        )?;
        let padded = fits_size("the data size", data_len.div_ceil(BLOCK as u64).checked_mul(BLOCK as u64))?;
        match usize::try_from(padded).ok().and_then(|p| h.data_start.checked_add(p)) {
            Some(next) => start = next,
            None => break,
        }
        hdu += 1;
    }
    bail!("no image HDU (no HDU with a 2-D image of at least 1x1 pixels in {hdu} HDU(s))")
}

/// The first `w`×`rows` plane of an image HDU (`raw`: exactly its bytes), as DN: one pass for
/// the value range, one to convert (rows reversed: FITS stores the bottom row first).
fn fits_image(
    raw: &[u8],
    h: &FitsHeader,
    hdu: usize,
    bitpix: i64,
    dims: &[u64],
    (w, rows): (usize, usize),
) -> Result<LoadedImage> {
    let bytes_per = (bitpix.unsigned_abs() / 8) as usize;
    let (bzero, bscale) = (h.float("BZERO", 0.0)?, h.float("BSCALE", 1.0)?);
    let value = |b: &[u8]| -> f64 {
        let v = match bitpix {
            8 => f64::from(b[0]),
            16 => f64::from(i16::from_be_bytes([b[0], b[1]])),
            32 => f64::from(i32::from_be_bytes([b[0], b[1], b[2], b[3]])),
            64 => i64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64,
            -32 => f64::from(f32::from_be_bytes([b[0], b[1], b[2], b[3]])),
            _ => f64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        };
        bzero + bscale * v
    };
    let (mut lo, mut hi, mut fractional) = (f64::INFINITY, f64::NEG_INFINITY, false);
    for v in raw.chunks_exact(bytes_per).map(value).filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
        fractional |= v.fract() != 0.0;
    }
    if !lo.is_finite() {
        bail!("HDU {hdu}: no finite pixel value");
    }
    let mut notes = Vec::new();
    if dims.len() > 2 && dims[2..].iter().any(|&d| d > 1) {
        notes.push(format!("HDU {hdu} has axes {dims:?}: the first {w}x{rows} plane is read"));
    }
    // Values already in the DN range (integers, or floats such as calibrated DN) are kept
    // (floats rounded); anything else is rescaled.
    let in_range = lo >= 0.0 && hi <= 65535.0;
    if in_range && bitpix < 0 && fractional {
        notes.push(format!("HDU {hdu}: floating-point values rounded to whole DN"));
    }
    let span = if in_range {
        None
    } else {
        notes.push(format!("HDU {hdu}: values {lo}..{hi} scaled linearly onto 0..65535"));
        Some((hi - lo).max(f64::MIN_POSITIVE))
    };
    // `as u16` saturates: a value the range check let through cannot wrap.
    let map = |v: f64| match span {
        _ if !v.is_finite() => 0,
        None => v.round() as u16,
        Some(span) => ((v - lo) / span * 65535.0).round() as u16,
    };
    let bits = if bitpix == 8 { 8 } else { 16 };
    let row_bytes = w * bytes_per;
    let mut dn = Vec::with_capacity(w * rows);
    for row in raw.chunks_exact(row_bytes).rev() {
        dn.extend(row.chunks_exact(bytes_per).map(|b| map(value(b))));
    }
    Ok(LoadedImage { frame: Frame { width: w, height: rows, dn }, bits, notes })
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
        let img = read_fits(&f, &ReadLimits::default()).unwrap();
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
        let e = read_fits(&empty, &ReadLimits::default()).unwrap_err().to_string();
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
        let e = read_fits(&cut, &ReadLimits::default()).unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
        let e = read_fits(&card("SIMPLE  =                    T"), &ReadLimits::default()).unwrap_err().to_string();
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
        let img = read_fits(&f, &ReadLimits::default()).unwrap();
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
        let img = read_fits(&fits(&cards, &data), &ReadLimits::default()).unwrap();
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

    /// The headers of issue 31's fuzz findings: each one panicked or overflowed before.
    #[test]
    fn hostile_fits_headers_are_errors_not_panics() {
        let head =
            ["SIMPLE  =                    T", "BITPIX  =                   16", "NAXIS   =                    2"];
        let with = |extra: &[&str], data: &[u8]| {
            let cards: Vec<&str> = head.iter().copied().chain(extra.iter().copied()).collect();
            fits(&cards, data)
        };
        let limits = ReadLimits::default();
        // A non-ASCII byte at a card's start, in a keyword, and a file with no END card.
        let mut high = with(&["NAXIS1  =                    2", "NAXIS2  =                    2"], &[0; 8]);
        high[80 * 3 + 6] = 0xC3;
        high[80 * 3 + 7] = 0xA9;
        high[80 * 3 + 9] = 0xFF;
        let e = format!("{:#}", read_fits(&high, &limits).unwrap_err());
        assert!(e.contains("NAXIS1"), "{e}");
        let mut no_end = vec![b' '; BLOCK];
        no_end[..9].copy_from_slice(b"SIMPLE  =");
        no_end[7] = 0xE2;
        let e = format!("{:#}", read_fits(&no_end, &limits).unwrap_err());
        assert!(e.contains("no END card"), "{e}");
        let cases: [(&[&str], &str); 6] = [
            (
                &["NAXIS1  =                    2", "NAXIS2  =                    2", "PCOUNT  =                   -1"],
                "PCOUNT = -1 is outside",
            ),
            (&["NAXIS1  =           2147483648", "NAXIS2  =           2147483648"], "over the reader's limit"),
            (&["NAXIS1  =  9223372036854775807", "NAXIS2  =                    2"], "over the reader's limit"),
            (&["NAXIS1  =                    3", "NAXIS2  =  6148914691236517206"], "over the reader's limit"),
            (&["NAXIS1  =                   -4", "NAXIS2  =                    2"], "NAXIS1 = -4 is outside"),
            (&["NAXIS1  =                 4000", "NAXIS2  =                 4000"], "truncated"),
        ];
        for (extra, want) in cases {
            let e = format!("{:#}", read_fits(&with(extra, &[1; 64]), &limits).unwrap_err());
            assert!(e.contains(want), "{extra:?}: {e}");
        }
        // Not an image in the primary HDU, and an extension whose size overflows: no image, no panic.
        let table = fits(
            &[
                "SIMPLE  =                    T",
                "BITPIX  =                  -64",
                "NAXIS   =                    3",
                "NAXIS1  =           2147483648",
                "NAXIS2  =           2147483648",
                "NAXIS3  =           2147483648",
            ],
            &[],
        );
        let e = format!("{:#}", read_fits(&table, &limits).unwrap_err());
        assert!(e.contains("over the reader's limit") || e.contains("overflows"), "{e}");
    }

    #[test]
    fn the_pixel_limit_is_checked_before_decoding_and_named() {
        let small = ReadLimits { max_pixels: 5 };
        let f = fits(
            &[
                "SIMPLE  =                    T",
                "BITPIX  =                    8",
                "NAXIS   =                    2",
                "NAXIS1  =                    3",
                "NAXIS2  =                    2",
            ],
            &[1, 2, 3, 4, 5, 6],
        );
        let e = format!("{:#}", read_fits(&f, &small).unwrap_err());
        assert!(e.contains("3x2 image (6 pixels) is over the reader's limit of 5 pixels"), "{e}");
        assert!(e.contains(MAX_PIXELS_ENV), "{e}");
        assert!(read_fits(&f, &ReadLimits { max_pixels: 6 }).is_ok());
        // A PNG whose header declares 1x400000000 pixels (a few hundred bytes of file): refused
        // from the header, before the decoder allocates.
        let mut png = Vec::new();
        image::DynamicImage::ImageLuma8(image::GrayImage::new(1, 1))
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        png[20..24].copy_from_slice(&400_000_000u32.to_be_bytes());
        let crc = crc32(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        let e = format!("{:#}", decode_image(&png, &ReadLimits::default(), "tall.png").unwrap_err());
        assert!(e.contains("1x400000000 image (400000000 pixels) is over the reader's limit"), "{e}");
    }

    #[test]
    fn a_truncated_tiff_is_called_truncated() {
        let mut tiff = Vec::new();
        image::DynamicImage::ImageLuma16(image::ImageBuffer::from_pixel(64, 64, image::Luma([1000u16])))
            .write_to(&mut std::io::Cursor::new(&mut tiff), image::ImageFormat::Tiff)
            .unwrap();
        // Cut inside the pixels: the directory (written before or after them) is read, the strip
        // is not there.
        for cut in [8 + 64 * 64, tiff.len() - 100] {
            let mut t = tiff.clone();
            t.truncate(cut);
            let e = format!("{:#}", decode_image(&t, &ReadLimits::default(), "cut.tif").unwrap_err());
            assert!(e.starts_with("cut.tif: not a readable") && e.contains("truncated"), "cut at {cut}: {e}");
        }
    }

    /// The CRC-32 of PNG chunks (ISO 3309), for the hand-made header above.
    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 == 1 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
            }
        }
        !c
    }
}
