//! JPL planetary ephemerides in NAIF SPK files (DE421 and the like), read from their bytes.
//!
//! An SPK file is a DAF ("double precision array file"): a file record, a chain of summary
//! records naming each segment (target body, centre body, frame, data type, time span, data
//! addresses), and the segments' data. The JPL development ephemerides store Chebyshev
//! polynomial coefficients of position (type 2; type 3 adds separate velocity coefficients),
//! each record covering a fixed interval: DE421's Moon has 4-day records of 13 coefficients per
//! axis, its Earth–Moon barycentre 16-day records.
//!
//! Conventions:
//! - Time: TDB seconds past J2000 ("ephemeris time", `crate::world::time::tdb_seconds_j2000`).
//! - Frame: only segments in frame 1 (J2000, which the DE files use for the ICRF) are accepted.
//! - Units: the file's km and km/s, converted to m and m/s at this module's boundary.
//! - NAIF body codes: [`SSB`] 0, [`EMB`] 3, [`SUN`] 10, [`MOON`] 301, [`EARTH`] 399.
//!
//! The core does no IO: [`Spk::parse`] takes the bytes, the caller reads the file
//! (`sextant_core::world::ephemeris` documents where DE421 comes from). Both byte orders
//! (`LTL-IEEE`, `BIG-IEEE`) are read. `tests/integration/solar_system.rs` compares positions with
//! skyfield reading the same file.

use crate::error::{Error, Result};
use nalgebra::Vector3;

/// Solar-system barycentre.
pub const SSB: i32 = 0;
/// Earth–Moon barycentre.
pub const EMB: i32 = 3;
/// The Sun.
pub const SUN: i32 = 10;
/// The Moon.
pub const MOON: i32 = 301;
/// The Earth.
pub const EARTH: i32 = 399;

const RECORD_BYTES: usize = 1024;
/// A chain longer than this is a loop in a broken file.
const MAX_CHAIN: usize = 16;

/// One segment's description (from its summary) and its Chebyshev layout (from its trailer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Segment {
    /// NAIF code of the body whose position the segment gives.
    pub target: i32,
    /// NAIF code of the body it is relative to.
    pub center: i32,
    /// First covered instant, TDB seconds past J2000.
    pub start_et_s: f64,
    /// Last covered instant, TDB seconds past J2000.
    pub end_et_s: f64,
    /// SPK data type: 2 (position coefficients) or 3 (position and velocity coefficients).
    pub data_type: i32,
    /// First word (1-based double address) of the data.
    start_word: usize,
    /// Start of the first record, TDB s past J2000.
    init_s: f64,
    /// Length of each record's interval, s.
    interval_s: f64,
    /// Doubles per record.
    record_words: usize,
    /// Number of records.
    records: usize,
}

/// A parsed SPK file: its bytes and the segments found in them.
#[derive(Clone, Debug)]
pub struct Spk {
    bytes: Vec<u8>,
    little_endian: bool,
    segments: Vec<Segment>,
}

fn bad(reason: impl Into<String>) -> Error {
    Error::Ephemeris { reason: reason.into() }
}

impl Spk {
    /// Parse the file's `bytes`: every segment of type 2 or 3 in the J2000 frame is kept (others
    /// are skipped; an SPK without a usable segment is an error).
    pub fn parse(bytes: Vec<u8>) -> Result<Self> {
        if bytes.len() < RECORD_BYTES {
            return Err(bad(format!("{} bytes is shorter than a DAF file record (1024)", bytes.len())));
        }
        if &bytes[0..7] != b"DAF/SPK" && &bytes[0..7] != b"NAIF/DA" {
            return Err(bad(format!(
                "not an SPK file: the file record starts with {:?}, expected \"DAF/SPK\"",
                String::from_utf8_lossy(&bytes[0..8])
            )));
        }
        let little_endian = match &bytes[88..96] {
            b"LTL-IEEE" => true,
            b"BIG-IEEE" => false,
            other => {
                return Err(bad(format!(
                    "unsupported DAF binary format {:?} (expected LTL-IEEE or BIG-IEEE)",
                    String::from_utf8_lossy(other)
                )))
            }
        };
        let mut spk = Self { bytes, little_endian, segments: Vec::new() };
        let (nd, ni) = (spk.int_at(8)?, spk.int_at(12)?);
        if (nd, ni) != (2, 6) {
            return Err(bad(format!("ND = {nd}, NI = {ni}: an SPK has ND = 2, NI = 6")));
        }
        let summary_words = 2 + 3; // ND doubles + NI ints packed two per double
        let mut record = usize::try_from(spk.int_at(76)?).map_err(|_| bad("negative first summary record"))?;
        let mut visited = 0usize;
        while record != 0 {
            visited += 1;
            if visited > spk.bytes.len() / RECORD_BYTES {
                return Err(bad("the summary records form a loop"));
            }
            let base = (record - 1) * RECORD_BYTES;
            let next = spk.f64_at(base)?;
            let count = spk.f64_at(base + 16)?;
            if !(0.0..=25.0).contains(&count) {
                return Err(bad(format!("summary record {record} claims {count} summaries")));
            }
            for k in 0..count as usize {
                let at = base + 24 + k * summary_words * 8;
                let start_et_s = spk.f64_at(at)?;
                let end_et_s = spk.f64_at(at + 8)?;
                let ints: Vec<i32> = (0..6).map(|j| spk.int_at(at + 16 + 4 * j)).collect::<Result<_>>()?;
                let (target, center, frame, data_type, first, last) =
                    (ints[0], ints[1], ints[2], ints[3], ints[4], ints[5]);
                if frame != 1 || !(data_type == 2 || data_type == 3) {
                    continue;
                }
                let segment = spk.segment(target, center, data_type, start_et_s, end_et_s, first, last)?;
                spk.segments.push(segment);
            }
            record = next as usize;
        }
        if spk.segments.is_empty() {
            return Err(bad("no segment of type 2 or 3 in the J2000 frame"));
        }
        Ok(spk)
    }

    #[allow(clippy::too_many_arguments)]
    fn segment(
        &self,
        target: i32,
        center: i32,
        data_type: i32,
        start: f64,
        end: f64,
        first: i32,
        last: i32,
    ) -> Result<Segment> {
        let (first, last) = match (usize::try_from(first), usize::try_from(last)) {
            (Ok(f), Ok(l)) if f >= 1 && l >= f + 4 && l * 8 <= self.bytes.len() => (f, l),
            _ => {
                return Err(bad(format!(
                    "segment {target} wrt {center}: addresses {first}..{last} outside the file's {} words \
                     (a truncated file?)",
                    self.bytes.len() / 8
                )))
            }
        };
        let word = |w: usize| self.f64_at((w - 1) * 8);
        let (init_s, interval_s, rsize, n) = (word(last - 3)?, word(last - 2)?, word(last - 1)?, word(last)?);
        let per_axis = if data_type == 2 { 3.0 } else { 6.0 };
        let coefficients = (rsize - 2.0) / per_axis;
        let consistent = interval_s > 0.0
            && n >= 1.0
            && coefficients >= 1.0
            && coefficients.fract() == 0.0
            && first - 1 + (rsize * n) as usize + 4 == last;
        if !consistent {
            return Err(bad(format!(
                "segment {target} wrt {center}: inconsistent trailer (init {init_s}, interval {interval_s} s, \
                 record size {rsize}, {n} records, words {first}..{last})"
            )));
        }
        Ok(Segment {
            target,
            center,
            start_et_s: start,
            end_et_s: end,
            data_type,
            start_word: first,
            init_s,
            interval_s,
            record_words: rsize as usize,
            records: n as usize,
        })
    }

    fn raw<const N: usize>(&self, at: usize) -> Result<[u8; N]> {
        self.bytes
            .get(at..at + N)
            .and_then(|s| s.try_into().ok())
            .ok_or_else(|| bad(format!("byte {at} is past the end of the file ({} bytes)", self.bytes.len())))
    }

    fn f64_at(&self, at: usize) -> Result<f64> {
        let raw = self.raw::<8>(at)?;
        Ok(if self.little_endian { f64::from_le_bytes(raw) } else { f64::from_be_bytes(raw) })
    }

    fn int_at(&self, at: usize) -> Result<i32> {
        let raw = self.raw::<4>(at)?;
        Ok(if self.little_endian { i32::from_le_bytes(raw) } else { i32::from_be_bytes(raw) })
    }

    /// The segments kept, in file order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// The span every segment covers, TDB seconds past J2000.
    pub fn common_span_et_s(&self) -> (f64, f64) {
        let start = self.segments.iter().map(|s| s.start_et_s).fold(f64::NEG_INFINITY, f64::max);
        let end = self.segments.iter().map(|s| s.end_et_s).fold(f64::INFINITY, f64::min);
        (start, end)
    }

    /// Position (m) and velocity (m/s) of `target` relative to `center`, ICRF axes, at `et_s`
    /// TDB seconds past J2000: geometric (no light time).
    pub fn state(&self, target: i32, center: i32, et_s: f64) -> Result<(Vector3<f64>, Vector3<f64>)> {
        if !et_s.is_finite() {
            return Err(bad(format!("time {et_s} is not finite")));
        }
        let (pt, vt) = self.barycentric(target, et_s)?;
        let (pc, vc) = self.barycentric(center, et_s)?;
        Ok((pt - pc, vt - vc))
    }

    /// The state of `body` relative to the solar-system barycentre, following segments.
    fn barycentric(&self, body: i32, et_s: f64) -> Result<(Vector3<f64>, Vector3<f64>)> {
        let (mut p, mut v) = (Vector3::zeros(), Vector3::zeros());
        let mut current = body;
        for _ in 0..MAX_CHAIN {
            if current == SSB {
                return Ok((p, v));
            }
            let segment = self
                .segments
                .iter()
                .find(|s| s.target == current && s.start_et_s <= et_s && et_s <= s.end_et_s)
                .ok_or_else(|| {
                    let span = self.segments.iter().find(|s| s.target == current);
                    match span {
                        Some(s) => bad(format!(
                            "body {current} at {et_s:.0} s past J2000 (TDB) is outside the file's span \
                             {:.0}..{:.0} s ({:.1}..{:.1} years past J2000)",
                            s.start_et_s,
                            s.end_et_s,
                            s.start_et_s / 3.15576e7,
                            s.end_et_s / 3.15576e7
                        )),
                        None => bad(format!("body {current} is not in the file")),
                    }
                })?;
            let (sp, sv) = self.evaluate(segment, et_s)?;
            p += sp;
            v += sv;
            current = segment.center;
        }
        Err(bad(format!("body {body}: no chain of segments to the barycentre")))
    }

    /// One segment's Chebyshev series at `et_s`, m and m/s.
    fn evaluate(&self, s: &Segment, et_s: f64) -> Result<(Vector3<f64>, Vector3<f64>)> {
        let index = (((et_s - s.init_s) / s.interval_s).floor().max(0.0) as usize).min(s.records - 1);
        let base_word = s.start_word + index * s.record_words;
        let word = |k: usize| self.f64_at((base_word - 1 + k) * 8);
        let (mid, radius) = (word(0)?, word(1)?);
        let per_axis = if s.data_type == 2 { 3 } else { 6 };
        let n = (s.record_words - 2) / per_axis;
        let x = (et_s - mid) / radius;
        // T_k(x) and their derivatives by the three-term recurrences.
        let mut t = vec![0.0; n];
        let mut dt = vec![0.0; n];
        t[0] = 1.0;
        if n > 1 {
            t[1] = x;
            dt[1] = 1.0;
        }
        for k in 2..n {
            t[k] = 2.0 * x * t[k - 1] - t[k - 2];
            dt[k] = 2.0 * t[k - 1] + 2.0 * x * dt[k - 1] - dt[k - 2];
        }
        let mut p = Vector3::zeros();
        let mut v = Vector3::zeros();
        for axis in 0..3 {
            for (k, (tk, dtk)) in t.iter().zip(&dt).enumerate() {
                let c = word(2 + axis * n + k)?;
                p[axis] += c * tk;
                if s.data_type == 2 {
                    v[axis] += c * dtk / radius;
                }
            }
            if s.data_type == 3 {
                for (k, tk) in t.iter().enumerate() {
                    v[axis] += word(2 + (3 + axis) * n + k)? * tk;
                }
            }
        }
        Ok((p * 1e3, v * 1e3))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A little-endian SPK with one type-2 segment (`target` wrt the barycentre), two records of
    /// 100 s, x(t) = a + b s + c T2(s) in km per record.
    fn synthetic(target: i32) -> Vec<u8> {
        let mut bytes = vec![0u8; 3 * RECORD_BYTES];
        bytes[0..8].copy_from_slice(b"DAF/SPK ");
        bytes[8..12].copy_from_slice(&2i32.to_le_bytes());
        bytes[12..16].copy_from_slice(&6i32.to_le_bytes());
        bytes[76..80].copy_from_slice(&2i32.to_le_bytes()); // first summary record
        bytes[88..96].copy_from_slice(b"LTL-IEEE");
        // Data from word 385 (record 4 onwards).
        let first = 3 * 128 + 1;
        let n_coef = 3usize;
        let rsize = 2 + 3 * n_coef;
        let mut data: Vec<f64> = Vec::new();
        for (k, mid) in [50.0, 150.0].iter().enumerate() {
            data.extend([*mid, 50.0]);
            let kf = k as f64;
            data.extend([1.0 + kf, 2.0, 0.5]); // x
            data.extend([0.0, 1.0, 0.0]); // y
            data.extend([-3.0, 0.0, 0.0]); // z
        }
        data.extend([0.0, 100.0, rsize as f64, 2.0]);
        let last = first + data.len() - 1;
        for v in &data {
            bytes.extend(v.to_le_bytes());
        }
        let summary = 1024;
        bytes[summary..summary + 8].copy_from_slice(&0.0f64.to_le_bytes()); // next
        bytes[summary + 16..summary + 24].copy_from_slice(&1.0f64.to_le_bytes()); // count
        let at = summary + 24;
        bytes[at..at + 8].copy_from_slice(&0.0f64.to_le_bytes());
        bytes[at + 8..at + 16].copy_from_slice(&200.0f64.to_le_bytes());
        for (j, v) in [target, SSB, 1, 2, first as i32, last as i32].iter().enumerate() {
            bytes[at + 16 + 4 * j..at + 20 + 4 * j].copy_from_slice(&v.to_le_bytes());
        }
        bytes
    }

    #[test]
    fn chebyshev_records_evaluate_with_their_derivative() {
        let spk = Spk::parse(synthetic(EARTH)).expect("valid");
        assert_eq!(spk.segments().len(), 1);
        // Second record at t = 175: s = 0.5, x = 2 + 2*0.5 + 0.5*(2*0.25 - 1) = 2.75 km.
        let (p, v) = spk.state(EARTH, SSB, 175.0).expect("in span");
        assert!((p.x - 2750.0).abs() < 1e-9, "{p}");
        assert!((p.y - 500.0).abs() < 1e-9 && (p.z + 3000.0).abs() < 1e-9);
        // dx/dt = (2 + 0.5 * 4 s) / 50 km/s = 0.06 km/s.
        assert!((v.x - 60.0).abs() < 1e-9 && (v.y - 20.0).abs() < 1e-9, "{v}");
        // Relative states subtract; a body missing or a time outside is a clear error.
        let (rel, _) = spk.state(EARTH, EARTH, 10.0).expect("self");
        assert_eq!(rel, Vector3::zeros());
        assert!(spk.state(MOON, SSB, 10.0).expect_err("absent").to_string().contains("301 is not in the file"));
        assert!(spk.state(EARTH, SSB, 500.0).expect_err("late").to_string().contains("outside the file's span"));
        assert!(spk.state(EARTH, SSB, f64::NAN).is_err());
    }

    #[test]
    fn damaged_files_are_refused_with_the_reason() {
        assert!(Spk::parse(vec![0; 10]).expect_err("short").to_string().contains("shorter than"));
        let mut wrong = synthetic(EARTH);
        wrong[0..7].copy_from_slice(b"DAF/PCK");
        assert!(Spk::parse(wrong).expect_err("id").to_string().contains("not an SPK"));
        let full = synthetic(EARTH);
        let truncated = full[..full.len() - 40].to_vec();
        assert!(Spk::parse(truncated).expect_err("truncated").to_string().contains("truncated"));
        let mut format = synthetic(EARTH);
        format[88..96].copy_from_slice(b"VAX-GFLT");
        assert!(Spk::parse(format).expect_err("vax").to_string().contains("VAX-GFLT"));
    }
}
