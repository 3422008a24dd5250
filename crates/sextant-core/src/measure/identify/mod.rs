//! Star identification: lost-in-space by pattern hashing, and tracking from a prior attitude.
//!
//! # Lost in space (in the style of Tetra: Brown & Stubis 2017)
//! - **Database.** From the catalog, a density-limited set of *pattern stars* (the brightest stars,
//!   at most `stars_per_fov` per field-sized cell, so every field holds some); every set of four
//!   pattern stars whose pairwise separations are all below `max_pattern_sep_rad` is a pattern.
//!   A pattern's key is its shape: the six pairwise angles sorted, divided by the largest, the
//!   five ratios quantised into `bins` bins.
//! - **Query.** The brightest `query_stars` detections; every four of them make a shape, the
//!   brightest stars' sets first (all of the first `k` before any with star `k`: a false star
//!   among the brightest costs only its own sets); the key (and the neighbouring bins of ratios
//!   within `ratio_tolerance` of a bin edge) is looked up.
//! - **Correspondence.** Within a pattern, stars are ordered by their distance to the pattern's
//!   mean direction, in the image and in the catalog alike.
//! - **Verification** (a wrong attitude is worse than none): each candidate attitude (Wahba, 4
//!   pairs) predicts the catalog stars in the field; detections within `match_radius_rad` of a
//!   prediction count as matches. The probability that `k` or more of the `n` detections match by
//!   chance, each with probability `p = (stars in field)·π r² / (field solid angle)`, is the
//!   binomial tail; a candidate is accepted when it is below `max_false_probability` and at least
//!   `min_matches` stars match. The accepted attitude is re-solved from all matches, leaving out
//!   (iteratively) stars whose residual exceeds 4 sigma: blends with unresolved neighbours, which
//!   the real sky has and a centroid covariance cannot know about.
//!
//! # Tracking
//! From a prior attitude, the predicted catalog stars are matched to the nearest detections within
//! `tracking_radius_rad`, and the attitude re-solved; with too few matches the caller falls back
//! to lost in space ([`identify`] does).

use crate::attitude::Attitude;
use crate::catalog::Catalog;
use crate::measure::wahba::{solve_svd, AttitudeSolution, VectorPair};
use nalgebra::Vector3;
use std::collections::HashMap;

mod unknown_focal;
pub use unknown_focal::{
    lost_in_space_fields, lost_in_space_unknown_focal, FieldSearch, FieldSolution, PixelObservation,
};

/// Settings of the identifier.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdentifyConfig {
    /// Half-angle of the field the database is built for (the camera's half-diagonal), radians.
    pub fov_half_rad: f64,
    /// Brightest pattern star: brighter ones saturate the detector and are flagged, not
    /// measured, so patterns using them could never be seen.
    pub pattern_mag_min: f64,
    /// Faintest pattern star.
    pub pattern_mag_limit: f64,
    /// Faintest star used for verification.
    pub verify_mag_limit: f64,
    /// Density limit of pattern stars: at most this many per field-sized cell.
    pub stars_per_fov: usize,
    /// Largest separation within a pattern, radians.
    pub max_pattern_sep_rad: f64,
    /// Quantisation bins per edge ratio.
    pub bins: u32,
    /// Ratios this close to a bin edge are also looked up in the neighbouring bin.
    pub ratio_tolerance: f64,
    /// Brightest detections tried in lost-in-space.
    pub query_stars: usize,
    /// A detection within this angle of a predicted star matches it, radians.
    pub match_radius_rad: f64,
    /// Minimum matched stars to accept an attitude.
    pub min_matches: usize,
    /// Largest accepted probability that the matches are chance.
    pub max_false_probability: f64,
    /// Tracking: match radius around the prior's predictions, radians.
    pub tracking_radius_rad: f64,
}

impl IdentifyConfig {
    /// Settings for a camera of half-diagonal `fov_half_rad` and focal length `f_px` pixels.
    pub fn for_camera(fov_half_rad: f64, f_px: f64) -> Self {
        IdentifyConfig {
            fov_half_rad,
            pattern_mag_min: 1.5,
            pattern_mag_limit: 6.0,
            verify_mag_limit: 6.5,
            stars_per_fov: 20,
            max_pattern_sep_rad: fov_half_rad,
            bins: 40,
            ratio_tolerance: 0.004,
            query_stars: 18,
            match_radius_rad: 2.0 / f_px,
            min_matches: 6,
            max_false_probability: 1e-9,
            tracking_radius_rad: 10.0 / f_px,
        }
    }
}

impl IdentifyConfig {
    /// Settings for a camera known only by the horizontal field it is built for, `hfov_rad`
    /// (real images, [`lost_in_space_unknown_focal`]): pattern stars chosen by density alone
    /// (the brightest 10 within every cone of radius `hfov/2`, to whatever magnitude that takes;
    /// bright stars included, as the detector measures saturated ones), patterns up to 0.6·hfov
    /// across, the brightest 12 detections queried, a wider ratio tolerance for real optics and
    /// compression. Verification depth is chosen per image by the search (brightest catalog stars
    /// in the field), so the magnitude limits are the catalog's.
    pub fn for_field(hfov_rad: f64) -> Self {
        IdentifyConfig {
            fov_half_rad: 0.5 * hfov_rad,
            pattern_mag_min: -30.0,
            pattern_mag_limit: 30.0,
            verify_mag_limit: 30.0,
            stars_per_fov: 10,
            max_pattern_sep_rad: 0.6 * hfov_rad,
            bins: 40,
            ratio_tolerance: 0.006,
            query_stars: 12,
            match_radius_rad: 2e-3 * hfov_rad,
            min_matches: 6,
            max_false_probability: 1e-9,
            tracking_radius_rad: 1e-2 * hfov_rad,
        }
    }
}

/// The configuration's place in the database file (SXDB v1): every field once, in file order,
/// as a little-endian `f64` or `u64` word. Encoder and decoder are generated from this one list.
macro_rules! identify_config_codec {
    ($($field:ident: $kind:ident),* $(,)?) => {
        impl IdentifyConfig {
            fn encode(&self, out: &mut Vec<u8>) {
                $(out.extend_from_slice(&identify_config_codec!(@enc $kind, self.$field));)*
            }

            fn decode(
                word: &mut dyn FnMut() -> crate::Result<[u8; 8]>,
            ) -> crate::Result<IdentifyConfig> {
                Ok(IdentifyConfig { $($field: identify_config_codec!(@dec $kind, word()?)),* })
            }
        }
    };
    (@enc f64, $v:expr) => { $v.to_le_bytes() };
    (@enc usize, $v:expr) => { ($v as u64).to_le_bytes() };
    (@enc u32, $v:expr) => { u64::from($v).to_le_bytes() };
    (@dec f64, $w:expr) => { f64::from_le_bytes($w) };
    (@dec usize, $w:expr) => { u64::from_le_bytes($w) as usize };
    (@dec u32, $w:expr) => { u64::from_le_bytes($w) as u32 };
}

identify_config_codec! {
    fov_half_rad: f64,
    pattern_mag_min: f64,
    pattern_mag_limit: f64,
    verify_mag_limit: f64,
    max_pattern_sep_rad: f64,
    ratio_tolerance: f64,
    match_radius_rad: f64,
    max_false_probability: f64,
    tracking_radius_rad: f64,
    stars_per_fov: usize,
    bins: u32,
    query_stars: usize,
    min_matches: usize,
}

/// The lost-in-space database.
#[derive(Clone, Debug)]
pub struct Database {
    cfg: IdentifyConfig,
    /// Pattern stars: ICRF directions.
    dirs: Vec<Vector3<f64>>,
    /// Patterns (pattern-star indices in the stored order) sorted by key ...
    entries: Vec<[u32; 4]>,
    /// ... and each key's `(start, count)` in `entries`: one allocation for all patterns, a
    /// hash lookup per query key.
    table: KeyIndex,
}

/// Each key's `(start, count)` in the pattern list.
type KeyIndex = HashMap<u64, (u32, u32)>;

/// Index `(key, pattern)` pairs: sort by key (stable, so a key's patterns keep their order) and
/// record each key's run.
fn index(mut pairs: Vec<(u64, [u32; 4])>) -> (Vec<[u32; 4]>, KeyIndex) {
    pairs.sort_by_key(|&(k, _)| k);
    let mut table = KeyIndex::new();
    for (i, &(k, _)) in pairs.iter().enumerate() {
        table.entry(k).or_insert((i as u32, 0)).1 += 1;
    }
    (pairs.into_iter().map(|(_, p)| p).collect(), table)
}

/// Sorted pairwise angles of four directions, and the order of the stars by their distance to
/// the mean direction.
fn shape(v: &[Vector3<f64>; 4]) -> ([f64; 6], [usize; 4]) {
    let mut d = [0.0; 6];
    let mut k = 0;
    for i in 0..4 {
        for j in i + 1..4 {
            d[k] = v[i].angle(&v[j]);
            k += 1;
        }
    }
    d.sort_by(f64::total_cmp);
    let mean = (v[0] + v[1] + v[2] + v[3]).normalize();
    let to_mean = v.map(|x| x.angle(&mean));
    let mut order = [0, 1, 2, 3];
    order.sort_by(|&a, &b| to_mean[a].total_cmp(&to_mean[b]));
    (d, order)
}

/// Every set of four of `0..m` (as ascending indices), those of the first `k` before any that
/// uses index `k`: the brightest stars' patterns are tried first, and one false star among them
/// costs only the patterns that use it before the search moves on to fainter ones.
fn quads(m: usize) -> impl Iterator<Item = [usize; 4]> {
    (3..m).flat_map(|d| (2..d).flat_map(move |c| (1..c).flat_map(move |b| (0..b).map(move |a| [a, b, c, d]))))
}

/// The largest angle between two of four unit vectors.
fn largest_angle(v: &[Vector3<f64>; 4]) -> f64 {
    smallest_dot(v).clamp(-1.0, 1.0).acos()
}

/// The smallest dot product of two of four vectors (at most 1): the cosine of their largest
/// angle, for unit vectors.
fn smallest_dot(v: &[Vector3<f64>; 4]) -> f64 {
    let mut min_dot = 1.0f64;
    for i in 0..4 {
        for j in i + 1..4 {
            min_dot = min_dot.min(v[i].dot(&v[j]));
        }
    }
    min_dot
}

/// The keys of a shape: every combination of the bin of each ratio and, when the ratio is within
/// `tol` of a bin edge, its neighbour.
fn keys(d: &[f64; 6], bins: u32, tol: f64, out: &mut Vec<u64>) {
    out.clear();
    out.push(0);
    let longest = d[5];
    if !(longest > 0.0) {
        out.clear();
        return;
    }
    let b = f64::from(bins);
    for (i, &x) in d[..5].iter().enumerate() {
        let r = x / longest * b;
        let bin = (r.floor() as u64).min(u64::from(bins) - 1);
        let mut options = vec![bin];
        let frac = r - r.floor();
        if frac < tol * b && bin > 0 {
            options.push(bin - 1);
        } else if frac > 1.0 - tol * b && bin + 1 < u64::from(bins) {
            options.push(bin + 1);
        }
        let scale = u64::from(bins).pow(i as u32);
        let n = out.len();
        let mut next = Vec::with_capacity(n * options.len());
        for &o in &options {
            for &k in &out[..n] {
                next.push(k + o * scale);
            }
        }
        *out = next;
    }
}

impl Database {
    /// Build the database from `catalog` (its epoch of use) for `cfg`.
    pub fn build(catalog: &Catalog, cfg: IdentifyConfig) -> Self {
        // Pattern stars: brightest first, at most `stars_per_fov` within any fov-radius cone.
        let mut all = Vec::new();
        catalog.cone(&Vector3::z(), 4.0, cfg.pattern_mag_limit, &mut all);
        all.sort_by(|a, b| a.star.v_mag.total_cmp(&b.star.v_mag));
        let mut dirs: Vec<Vector3<f64>> = Vec::new();
        let cos_fov = cfg.fov_half_rad.cos();
        for hit in all.iter().filter(|h| h.star.v_mag >= cfg.pattern_mag_min) {
            let crowd = dirs.iter().filter(|d| d.dot(&hit.direction_icrf) > cos_fov).count();
            if crowd < cfg.stars_per_fov {
                dirs.push(hit.direction_icrf);
            }
        }
        let cos_sep = cfg.max_pattern_sep_rad.cos();
        let n = dirs.len();
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
        for i in 0..n {
            for j in i + 1..n {
                if dirs[i].dot(&dirs[j]) > cos_sep {
                    neighbours[i].push(j);
                }
            }
        }
        let mut pairs: Vec<(u64, [u32; 4])> = Vec::new();
        let mut key_buf = Vec::new();
        for a in 0..n {
            let na = &neighbours[a];
            for (ib, &b) in na.iter().enumerate() {
                for (ic, &c) in na.iter().enumerate().skip(ib + 1) {
                    if dirs[b].dot(&dirs[c]) <= cos_sep {
                        continue;
                    }
                    for &d in na.iter().skip(ic + 1) {
                        if dirs[b].dot(&dirs[d]) <= cos_sep || dirs[c].dot(&dirs[d]) <= cos_sep {
                            continue;
                        }
                        let idx = [a, b, c, d];
                        let v = [dirs[a], dirs[b], dirs[c], dirs[d]];
                        let (sh, order) = shape(&v);
                        // The stored key is the exact bin (queries look in neighbours).
                        keys(&sh, cfg.bins, 0.0, &mut key_buf);
                        let entry =
                            [idx[order[0]] as u32, idx[order[1]] as u32, idx[order[2]] as u32, idx[order[3]] as u32];
                        for &k in &key_buf {
                            pairs.push((k, entry));
                        }
                    }
                }
            }
        }
        let (entries, table) = index(pairs);
        Database { cfg, dirs, entries, table }
    }

    /// The patterns stored under `key`.
    fn candidates(&self, key: u64) -> &[[u32; 4]] {
        match self.table.get(&key) {
            Some(&(start, n)) => &self.entries[start as usize..(start + n) as usize],
            None => &[],
        }
    }

    /// The database as bytes: magic `SXDB`, format version 1, the configuration, the pattern
    /// stars' directions and the table, little-endian (`from_bytes` reads it back). The caller
    /// stores it: the core writes no files.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(16 + self.dirs.len() * 24 + self.patterns() * 24);
        out.extend_from_slice(b"SXDB");
        out.extend_from_slice(&1u32.to_le_bytes());
        self.cfg.encode(&mut out);
        out.extend_from_slice(&(self.dirs.len() as u64).to_le_bytes());
        for d in &self.dirs {
            for x in d.iter() {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        let mut keys: Vec<u64> = self.table.keys().copied().collect();
        keys.sort_unstable();
        out.extend_from_slice(&(self.patterns() as u64).to_le_bytes());
        for k in keys {
            for p in self.candidates(k) {
                out.extend_from_slice(&k.to_le_bytes());
                for i in p {
                    out.extend_from_slice(&i.to_le_bytes());
                }
            }
        }
        out
    }

    /// Read a database written by [`Database::to_bytes`]; errors say what is wrong (bad magic,
    /// version, truncation, indices out of range) instead of panicking.
    pub fn from_bytes(bytes: &[u8]) -> crate::Result<Self> {
        let bad = |what: String| crate::Error::InvalidDatabase { reason: what };
        let mut pos = 0usize;
        let mut take = |n: usize| -> crate::Result<&[u8]> {
            let end = pos
                .checked_add(n)
                .filter(|&e| e <= bytes.len())
                .ok_or_else(|| bad(format!("truncated at byte {pos}")))?;
            let s = &bytes[pos..end];
            pos = end;
            Ok(s)
        };
        if take(4)? != b"SXDB" {
            return Err(bad("not a Sextant database (bad magic)".into()));
        }
        let u32_at = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        let version = u32_at(take(4)?);
        if version != 1 {
            return Err(bad(format!("format version {version}, this build reads 1")));
        }
        let cfg = IdentifyConfig::decode(&mut || take(8)?.try_into().map_err(|_| bad("config word".into())))?;
        let n = u64::from_le_bytes(take(8)?.try_into().map_err(|_| bad("count".into()))?) as usize;
        if n > bytes.len() / 24 {
            return Err(bad(format!("{n} stars cannot fit in {} bytes", bytes.len())));
        }
        let mut dirs = Vec::with_capacity(n);
        for _ in 0..n {
            let mut v = [0.0; 3];
            for x in &mut v {
                *x = f64::from_le_bytes(take(8)?.try_into().map_err(|_| bad("f64".into()))?);
            }
            dirs.push(Vector3::from(v));
        }
        let m = u64::from_le_bytes(take(8)?.try_into().map_err(|_| bad("count".into()))?) as usize;
        if m > bytes.len() / 24 {
            return Err(bad(format!("{m} patterns cannot fit in {} bytes", bytes.len())));
        }
        let mut pairs: Vec<(u64, [u32; 4])> = Vec::with_capacity(m);
        for _ in 0..m {
            let k = u64::from_le_bytes(take(8)?.try_into().map_err(|_| bad("key".into()))?);
            let mut p = [0u32; 4];
            for x in &mut p {
                *x = u32_at(take(4)?);
                if *x as usize >= n {
                    return Err(bad(format!("pattern star index {x} out of range ({n} stars)")));
                }
            }
            pairs.push((k, p));
        }
        if pos != bytes.len() {
            return Err(bad(format!("{} trailing bytes", bytes.len() - pos)));
        }
        let (entries, table) = index(pairs);
        Ok(Database { cfg, dirs, entries, table })
    }

    /// The configuration the database was built with.
    pub fn config(&self) -> &IdentifyConfig {
        &self.cfg
    }

    /// Pattern stars.
    pub fn pattern_stars(&self) -> usize {
        self.dirs.len()
    }

    /// Stored patterns.
    pub fn patterns(&self) -> usize {
        self.entries.len()
    }
}

/// A detection handed to the identifier: its sensor-frame direction, its angular sigma and its
/// brightness (for ordering).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observed {
    /// Unit direction, sensor frame.
    pub direction_sensor: Vector3<f64>,
    /// Angular standard deviation, radians.
    pub sigma_rad: f64,
    /// Brightness, any unit (larger is brighter).
    pub flux: f64,
}

impl Observed {
    /// From a detector measurement, with the angular sigma the mean of its pixel covariance's
    /// two axes divided by the focal length (pixels).
    pub fn from_measurement(m: &crate::measure::detect::StarMeasurement, focal_length_px: f64) -> Self {
        Observed {
            direction_sensor: Vector3::from(m.direction_sensor),
            sigma_rad: ((m.cov_px2[0][0] + m.cov_px2[1][1]) * 0.5).sqrt() / focal_length_px,
            flux: m.flux_dn,
        }
    }
}

/// How an attitude was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Pattern match without prior.
    LostInSpace,
    /// From the prior attitude.
    Tracking,
}

/// An identified frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Identification {
    /// The attitude solved from all matches.
    pub solution: AttitudeSolution,
    /// `(observation index, catalog id)` of every star used in the solution.
    pub matches: Vec<(usize, u32)>,
    /// The catalog direction (ICRF, at the catalog's epoch) each match was solved against, same
    /// order as `matches`.
    pub references_icrf: Vec<Vector3<f64>>,
    /// Residual of each used star (same order as `matches`): the angle between the solved
    /// attitude's prediction and the observation, arcseconds.
    pub residuals_arcsec: Vec<f64>,
    /// Probability that the matches are chance (lost in space; 0 for tracking).
    pub false_probability: f64,
    /// Which mode found it.
    pub mode: Mode,
}

/// log of the binomial tail `P(X >= k)`, X ~ Bin(n, p), computed in logs.
fn binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if p <= 0.0 {
        return 0.0;
    }
    // ln m! for m = 0..=n, each the running sum of ln i in order (the same additions, so the
    // same bits, as summing each factorial's logs afresh: O(n) logs instead of O(n²)).
    let mut ln_fact = Vec::with_capacity(n + 1);
    let mut acc = 0.0f64;
    ln_fact.push(acc);
    for i in 1..=n {
        acc += (i as f64).ln();
        ln_fact.push(acc);
    }
    let (ln_p, ln_q) = (p.ln(), (1.0 - p).ln());
    let mut total = 0.0;
    for j in k..=n {
        let ln_term = ln_fact[n] - ln_fact[j] - ln_fact[n - j] + j as f64 * ln_p + (n - j) as f64 * ln_q;
        total += ln_term.exp();
    }
    total.min(1.0)
}

/// Match `obs` against the catalog stars predicted by `attitude`; returns the pairs and the
/// number of predicted stars in the field.
fn match_stars(
    catalog: &Catalog,
    cfg: &IdentifyConfig,
    attitude: &Attitude,
    obs: &[Observed],
    radius: f64,
) -> (Vec<Match>, usize) {
    match_in_field(catalog, attitude, cfg.fov_half_rad, cfg.verify_mag_limit, usize::MAX, obs, radius)
}

/// [`match_stars`] against the brightest `max_stars` catalog stars (to `mag_limit`) within
/// `fov_half_rad` of the boresight.
fn match_in_field(
    catalog: &Catalog,
    attitude: &Attitude,
    fov_half_rad: f64,
    mag_limit: f64,
    max_stars: usize,
    obs: &[Observed],
    radius: f64,
) -> (Vec<Match>, usize) {
    let mut hits = Vec::new();
    catalog.cone(&attitude.boresight_icrf().into_inner(), fov_half_rad, mag_limit, &mut hits);
    if hits.len() > max_stars {
        hits.sort_by(|a, b| a.star.v_mag.total_cmp(&b.star.v_mag));
        hits.truncate(max_stars);
    }
    let s_from_i = attitude.sensor_from_inertial();
    let cos_r = radius.cos();
    // Predicted stars in the sensor frame, sorted by their tangent-plane x = X/Z: each
    // observation looks only at the predictions within the match radius in x (binary search),
    // instead of at all of them.
    let mut pred: Vec<(f64, usize, Vector3<f64>)> = hits
        .iter()
        .enumerate()
        .filter_map(|(h, hit)| {
            let d = s_from_i * hit.direction_icrf;
            (d.z > 0.0).then(|| (d.x / d.z, h, d))
        })
        .collect();
    pred.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    // |Δ(X/Z)| <= |Δ angle| / cos²(field) for directions within the field: a safe window.
    let window = radius / fov_half_rad.cos().powi(2) * 1.01;
    let mut pairs = Vec::new();
    let mut used = vec![false; hits.len()];
    for (i, o) in obs.iter().enumerate() {
        if !(o.direction_sensor.z > 0.0) {
            continue;
        }
        let x = o.direction_sensor.x / o.direction_sensor.z;
        let lo = pred.partition_point(|p| p.0 < x - window);
        let mut best: Option<(f64, usize)> = None;
        for &(px, h, d) in &pred[lo..] {
            if px > x + window {
                break;
            }
            let c = d.dot(&o.direction_sensor);
            if c > cos_r && !used[h] && best.is_none_or(|(bc, _)| c > bc) {
                best = Some((c, h));
            }
        }
        if let Some((_, h)) = best {
            used[h] = true;
            pairs.push((i, hits[h].star.hip, hits[h].direction_icrf));
        }
    }
    (pairs, hits.len())
}

/// A match: observation index, catalog id, catalog direction (ICRF).
type Match = (usize, u32, Vector3<f64>);

/// Squared normalised residual above which a matched star is left out of the final solve: a
/// blend with an unresolved neighbour or a mismatch (4 sigma in each axis' combined distance).
const OUTLIER_CHI2: f64 = 16.0;

/// Solve from the matches, then drop stars whose residual exceeds [`OUTLIER_CHI2`] and re-solve
/// until none does (at most five rounds). Returns the solution and the matches it used.
fn solve_matches(obs: &[Observed], matched: &[Match]) -> Option<(AttitudeSolution, Vec<Match>)> {
    let mut kept: Vec<Match> = matched.to_vec();
    for _ in 0..5 {
        let pairs: Vec<VectorPair> = kept
            .iter()
            .map(|&(i, _, r)| VectorPair { body: obs[i].direction_sensor, reference: r, sigma_rad: obs[i].sigma_rad })
            .collect();
        let sol = solve_svd(&pairs).ok()?;
        let a = sol.attitude.inertial_from_sensor();
        let before = kept.len();
        kept.retain(|&(i, _, r)| within_outlier_bound(&(a * obs[i].direction_sensor), &r, obs[i].sigma_rad));
        if kept.len() == before {
            return Some((sol, kept));
        }
        if kept.len() < 3 {
            return None;
        }
    }
    let pairs: Vec<VectorPair> = kept
        .iter()
        .map(|&(i, _, r)| VectorPair { body: obs[i].direction_sensor, reference: r, sigma_rad: obs[i].sigma_rad })
        .collect();
    solve_svd(&pairs).ok().map(|sol| (sol, kept))
}

/// Whether the angle between `u` and `v` is within [`OUTLIER_CHI2`]'s bound for `sigma_rad`:
/// `(angle / sigma)² <= OUTLIER_CHI2` with nalgebra's `angle` (an acos), decided without the
/// acos wherever the chord `|u/|u| − v/|v||` settles it: the angle lies between the chord and
/// `2 asin(chord / 2)`, so away from the bound by more than the acos' own rounding the answer is
/// the same. That rounding, relative, is about `ε / angle²` (the cosine's last bit over
/// `sin angle`): the margin is 1e-4 plus 16 times that.
fn within_outlier_bound(u: &Vector3<f64>, v: &Vector3<f64>, sigma_rad: f64) -> bool {
    let exact = || {
        let e = u.angle(v) / sigma_rad;
        e * e <= OUTLIER_CHI2
    };
    let (nu, nv) = (u.norm(), v.norm());
    let bound = OUTLIER_CHI2.sqrt() * sigma_rad;
    if !(nu > 0.0 && nv > 0.0 && bound.is_finite() && bound > 0.0 && bound < 0.1) {
        return exact();
    }
    let chord = (u / nu - v / nv).norm();
    let margin = 1e-4 + 16.0 * f64::EPSILON / (bound * bound);
    // angle >= chord, and angle <= chord (1 + chord²/20) for chord < 0.2.
    if chord > bound * (1.0 + margin) {
        false
    } else if chord * (1.0 + chord * chord / 20.0) < bound * (1.0 - margin) {
        true
    } else {
        exact()
    }
}

fn residuals(obs: &[Observed], sol: &AttitudeSolution, used: &[Match]) -> Vec<f64> {
    let a = sol.attitude.inertial_from_sensor();
    used.iter().map(|&(i, _, r)| (a * obs[i].direction_sensor).angle(&r) * crate::units::ARCSEC_PER_RAD).collect()
}

/// Fewest clean stars lost in space works with: one pattern of four.
pub const LOST_IN_SPACE_MIN_STARS: usize = 4;

/// Most detections identification looks at: the brightest [`MAX_OBSERVATIONS`] of a longer list
/// (ties by index), so its cost is bounded whatever a frame holds. Verification matches every
/// observation against the field's catalog stars, once per candidate pattern: with 100,000
/// false stars that was minutes; real frames have tens to a few hundred detections.
pub const MAX_OBSERVATIONS: usize = 1000;

/// `f` on the brightest [`MAX_OBSERVATIONS`] of `obs` (all of them when there are no more), its
/// matches' observation indices mapped back to `obs`.
fn on_brightest(obs: &[Observed], f: impl FnOnce(&[Observed]) -> Option<Identification>) -> Option<Identification> {
    if obs.len() <= MAX_OBSERVATIONS {
        return f(obs);
    }
    let mut order: Vec<usize> = (0..obs.len()).collect();
    order.sort_by(|&a, &b| obs[b].flux.total_cmp(&obs[a].flux).then(a.cmp(&b)));
    order.truncate(MAX_OBSERVATIONS);
    let brightest: Vec<Observed> = order.iter().map(|&i| obs[i]).collect();
    let mut id = f(&brightest)?;
    for m in &mut id.matches {
        m.0 = order[m.0];
    }
    Some(id)
}

/// Lost-in-space identification. `None` when no candidate passes verification. Looks at the
/// brightest [`MAX_OBSERVATIONS`] detections.
pub fn lost_in_space(db: &Database, catalog: &Catalog, obs: &[Observed]) -> Option<Identification> {
    on_brightest(obs, |obs| lost_in_space_all(db, catalog, obs))
}

fn lost_in_space_all(db: &Database, catalog: &Catalog, obs: &[Observed]) -> Option<Identification> {
    let cfg = &db.cfg;
    if obs.len() < LOST_IN_SPACE_MIN_STARS || obs.iter().any(|o| !o.direction_sensor.iter().all(|c| c.is_finite())) {
        return None;
    }
    let mut order: Vec<usize> = (0..obs.len()).collect();
    order.sort_by(|&a, &b| obs[b].flux.total_cmp(&obs[a].flux));
    order.truncate(cfg.query_stars);
    let field_sr = 2.0 * std::f64::consts::PI * (1.0 - cfg.fov_half_rad.cos());
    let cos_rigid = (3.0 * cfg.match_radius_rad).cos();
    let mut key_buf = Vec::new();
    let m = order.len();
    for [a, b, c, d] in quads(m) {
        let idx = [order[a], order[b], order[c], order[d]];
        let v = idx.map(|i| obs[i].direction_sensor);
        let (sh, ord) = shape(&v);
        if sh[5] > cfg.max_pattern_sep_rad {
            continue;
        }
        keys(&sh, cfg.bins, cfg.ratio_tolerance, &mut key_buf);
        // A candidate that passes the rigid check below (every star within 3r of its catalog
        // star) has its largest separation within 6r of the query's: candidates outside that
        // are left out before their Wahba solve, without changing what is accepted.
        let slack = 6.0 * cfg.match_radius_rad + 1e-9;
        let (cos_widest, cos_narrowest) =
            ((sh[5] + slack).min(std::f64::consts::PI).cos(), (sh[5] - slack).max(0.0).cos());
        for k in &key_buf {
            for cand in db.candidates(*k) {
                let refs = cand.map(|j| db.dirs[j as usize]);
                let min_dot = smallest_dot(&refs);
                if !(min_dot >= cos_widest && min_dot <= cos_narrowest) {
                    continue;
                }
                let pairs: Vec<VectorPair> = (0..4)
                    .map(|j| VectorPair { body: v[ord[j]], reference: refs[j], sigma_rad: obs[idx[ord[j]]].sigma_rad })
                    .collect();
                // The shapes agree within the bins; the four pairs must also fit as a
                // rigid rotation.
                let Ok(sol) = solve_svd(&pairs) else { continue };
                // (As cosines: angle < 3r ⇔ cos angle > cos 3r, without an acos per pair.)
                let r = sol.attitude.inertial_from_sensor();
                let rigid = pairs.iter().all(|p| {
                    let b = r * p.body;
                    b.dot(&p.reference) / (b.norm() * p.reference.norm()) > cos_rigid
                });
                if !rigid {
                    continue;
                }
                let (matched, in_field) = match_stars(catalog, cfg, &sol.attitude, obs, cfg.match_radius_rad);
                if matched.len() < cfg.min_matches {
                    continue;
                }
                let cap = 2.0 * std::f64::consts::PI * (1.0 - cfg.match_radius_rad.cos());
                let p = (in_field as f64 * cap / field_sr).min(1.0);
                let pf = binomial_tail(obs.len(), matched.len(), p);
                if pf > cfg.max_false_probability {
                    continue;
                }
                let (solution, used) = solve_matches(obs, &matched)?;
                return Some(Identification {
                    residuals_arcsec: residuals(obs, &solution, &used),
                    solution,
                    matches: used.iter().map(|&(i, id, _)| (i, id)).collect(),
                    references_icrf: used.iter().map(|&(_, _, r)| r).collect(),
                    false_probability: pf,
                    mode: Mode::LostInSpace,
                });
            }
        }
    }
    None
}

/// Tracking from `prior`: match and re-solve, `None` with fewer than `min_matches` matches.
/// Looks at the brightest [`MAX_OBSERVATIONS`] detections.
pub fn track(db: &Database, catalog: &Catalog, obs: &[Observed], prior: &Attitude) -> Option<Identification> {
    on_brightest(obs, |obs| track_all(db, catalog, obs, prior))
}

fn track_all(db: &Database, catalog: &Catalog, obs: &[Observed], prior: &Attitude) -> Option<Identification> {
    let cfg = &db.cfg;
    let (matched, _) = match_stars(catalog, cfg, prior, obs, cfg.tracking_radius_rad);
    if matched.len() < cfg.min_matches {
        return None;
    }
    let (first, _) = solve_matches(obs, &matched)?;
    // Re-match tightly around the refined attitude, as the prior may be off by the motion.
    let (matched, _) = match_stars(catalog, cfg, &first.attitude, obs, cfg.match_radius_rad);
    if matched.len() < cfg.min_matches {
        return None;
    }
    let (solution, used) = solve_matches(obs, &matched)?;
    Some(Identification {
        residuals_arcsec: residuals(obs, &solution, &used),
        solution,
        matches: used.iter().map(|&(i, id, _)| (i, id)).collect(),
        references_icrf: used.iter().map(|&(_, _, r)| r).collect(),
        false_probability: 0.0,
        mode: Mode::Tracking,
    })
}

/// The identification re-solved against the apparent places of its matched stars, for an
/// observer moving at `observer_velocity_m_s` (ICRF axes, relative to the solar-system
/// barycentre: the Earth's orbital velocity plus the spacecraft's): the stellar-aberration
/// correction of flight software.
///
/// Identification itself tolerates the ≤ 26″ of aberration (its match radius is larger), so it
/// runs on catalog places and only the final solve changes: the same matches, every reference
/// direction aberrated ([`crate::world::aberration::apparent_from_catalog`]), the residuals recomputed.
/// The result is the true (inertial) attitude; without it the attitude is biased by up to
/// asin(v/c) ≈ 21″ in LEO (`docs/conventions.md`, "Aberration"). Errors for a velocity not below
/// the speed of light or a degenerate re-solve.
pub fn correct_aberration(
    id: &Identification,
    obs: &[Observed],
    observer_velocity_m_s: Vector3<f64>,
) -> crate::error::Result<Identification> {
    let mut used = Vec::with_capacity(id.matches.len());
    for (&(i, hip), r) in id.matches.iter().zip(&id.references_icrf) {
        used.push((i, hip, crate::world::aberration::apparent_from_catalog(*r, observer_velocity_m_s)?));
    }
    let pairs: Vec<VectorPair> = used
        .iter()
        .map(|&(i, _, r)| VectorPair { body: obs[i].direction_sensor, reference: r, sigma_rad: obs[i].sigma_rad })
        .collect();
    let solution = solve_svd(&pairs).map_err(|e| crate::error::Error::InvalidAttitude {
        reason: format!("re-solving against apparent places failed: {e}"),
    })?;
    Ok(Identification {
        residuals_arcsec: residuals(obs, &solution, &used),
        solution,
        matches: id.matches.clone(),
        references_icrf: id.references_icrf.clone(),
        false_probability: id.false_probability,
        mode: id.mode,
    })
}

/// The prior attitude moved on by a body rate `rate_sensor_rad_s` (sensor frame) over `dt_s`
/// seconds: what [`track`] should be given when the previous frame is `dt_s` old.
pub fn propagate(prior: &Attitude, rate_sensor_rad_s: [f64; 3], dt_s: f64) -> Attitude {
    let step = nalgebra::UnitQuaternion::from_scaled_axis(Vector3::from(rate_sensor_rad_s) * dt_s);
    Attitude::from_unit_quaternion(prior.inertial_from_sensor() * step)
}

/// The mean body rate between two solutions `dt_s` apart (`later` after `earlier`), sensor
/// frame, rad/s: `log(earlier⁻¹ · later) / dt` (the inverse of [`propagate`]). `None` when
/// `dt_s` is not positive and finite.
pub fn rate_between(earlier: &Attitude, later: &Attitude, dt_s: f64) -> Option<[f64; 3]> {
    (dt_s.is_finite() && dt_s > 0.0).then(|| {
        ((earlier.inertial_from_sensor().inverse() * later.inertial_from_sensor()).scaled_axis() / dt_s).into()
    })
}

/// For each direction of `sources_icrf` (unit, ICRF: planets, say), the nearest of
/// `directions_sensor` (unit, sensor frame) by `attitude` within `radius_rad`:
/// `(direction index, source index)`, in source order. What the estimator sets aside as
/// planets.
pub fn nearest_within(
    directions_sensor: &[Vector3<f64>],
    attitude: &Attitude,
    sources_icrf: &[Vector3<f64>],
    radius_rad: f64,
) -> Vec<(usize, usize)> {
    let sensor_from_inertial = attitude.sensor_from_inertial();
    let cos_radius = radius_rad.cos();
    let mut out = Vec::new();
    for (k, source) in sources_icrf.iter().enumerate() {
        let s = sensor_from_inertial * source;
        let nearest = directions_sensor
            .iter()
            .enumerate()
            .map(|(i, d)| (i, d.dot(&s)))
            .filter(|&(_, c)| c >= cos_radius)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = nearest {
            out.push((i, k));
        }
    }
    out
}

/// Tracking when a prior is given and it succeeds, lost in space otherwise.
pub fn identify(
    db: &Database,
    catalog: &Catalog,
    obs: &[Observed],
    prior: Option<&Attitude>,
) -> Option<Identification> {
    prior.and_then(|p| track(db, catalog, obs, p)).or_else(|| lost_in_space(db, catalog, obs))
}

#[cfg(test)]
mod tests;
