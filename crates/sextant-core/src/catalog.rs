//! Star catalog: positions, proper motions and magnitudes, propagated to an epoch, with a cone
//! search.
//!
//! # Conventions
//! - Positions are ICRF right ascension and declination in degrees at the catalog epoch
//!   (`epoch_jyear`, Julian years, e.g. 1991.25 for Hipparcos), proper motions in mas/yr with
//!   the RA component already multiplied by `cos(dec)` (as Hipparcos gives `pmRA`).
//! - Magnitudes are Johnson V (`docs/conventions.md`); `b_v` is the B−V colour (NaN if unknown).
//! - Propagation to an epoch is linear on the sphere: the unit vector moves along the local east
//!   and north directions by `pm · Δt` and is renormalised (parallax and radial velocity are
//!   ignored: under 1 mas over decades for all but the nearest few stars).
//!
//! The core reads no files: [`Catalog::parse_csv`] takes the text (the CLI and the nodes read
//! the file), so tests run on catalogs they make.

use crate::error::{Error, Result};
use nalgebra::Vector3;

/// Milliarcseconds to radians.
use crate::units::RAD_PER_MAS as MAS_TO_RAD;

/// One catalog entry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CatalogStar {
    /// Hipparcos identifier.
    pub hip: u32,
    /// Right ascension at the catalog epoch, degrees.
    pub ra_deg: f64,
    /// Declination at the catalog epoch, degrees.
    pub dec_deg: f64,
    /// Proper motion in RA times cos(dec), mas/yr.
    pub pm_ra_cosdec_mas_yr: f64,
    /// Proper motion in Dec, mas/yr.
    pub pm_dec_mas_yr: f64,
    /// Johnson V magnitude.
    pub v_mag: f64,
    /// B−V colour, magnitudes (NaN if unknown).
    pub b_v: f64,
}

impl CatalogStar {
    /// The unit vector (ICRF) at `epoch_jyear`, given the catalog epoch.
    pub fn direction_at(&self, catalog_epoch_jyear: f64, epoch_jyear: f64) -> Vector3<f64> {
        let (ra, dec) = (self.ra_deg.to_radians(), self.dec_deg.to_radians());
        let p = Vector3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin());
        let dt = epoch_jyear - catalog_epoch_jyear;
        if dt == 0.0 || (self.pm_ra_cosdec_mas_yr == 0.0 && self.pm_dec_mas_yr == 0.0) {
            return p;
        }
        let east = Vector3::new(-ra.sin(), ra.cos(), 0.0);
        let north = Vector3::new(-dec.sin() * ra.cos(), -dec.sin() * ra.sin(), dec.cos());
        let motion = (east * self.pm_ra_cosdec_mas_yr + north * self.pm_dec_mas_yr) * (MAS_TO_RAD * dt);
        (p + motion).normalize()
    }
}

/// A catalog propagated to one epoch, indexed for cone searches.
#[derive(Clone, Debug)]
pub struct Catalog {
    stars: Vec<CatalogStar>,
    /// Unit vectors at `epoch_jyear`, in the order of `by_dec`.
    directions: Vec<Vector3<f64>>,
    /// Declinations (radians) of `directions`, ascending: the index of the cone search.
    dec_rad: Vec<f64>,
    /// `stars[by_dec[k]]` is the star of `directions[k]`.
    by_dec: Vec<u32>,
    /// The second level of the cone search, one per magnitude tier ([`TIER_V_MAG`], brightest
    /// first, the last holding every star): a cone to `max_v_mag` looks only at the first tier
    /// that holds every star that bright, so a verification to V 6.5 over a catalog to V 12 does
    /// not test the faint ones.
    tiers: Vec<ConeTier>,
    catalog_epoch_jyear: f64,
    epoch_jyear: f64,
}

/// One magnitude tier of the cone search's second level: the stars to `max_v_mag`.
#[derive(Clone, Debug)]
struct ConeTier {
    /// Every star of the tier is at most this bright (V; `+inf` for the last tier).
    max_v_mag: f64,
    /// Declination bands [`BAND_RAD`] wide, each its stars sorted by right ascension.
    bands: Vec<Vec<TierEntry>>,
    /// Per band, where each of [`RA_CELLS`] equal right-ascension cells starts in it (one more
    /// entry: the band's length), so a window's first star is found without a binary search.
    band_cells: Vec<[u32; RA_CELLS + 1]>,
}

/// A star of a [`ConeTier`]'s band: its direction kept beside its right ascension, so a cone's
/// tests read the band's memory in order.
#[derive(Clone, Copy, Debug)]
struct TierEntry {
    /// Right ascension in `[0, 2π)`, rad.
    ra_rad: f64,
    /// `directions[k]`.
    direction: Vector3<f64>,
    /// Index of the declination order.
    k: u32,
    /// `by_dec[k]`: the star's index in `stars`.
    star: u32,
}

/// The magnitude tiers of the cone search (V): a tier per limit that leaves stars out, then one
/// of every star. The limits star trackers verify and render to (docs/identification.md).
const TIER_V_MAG: [f64; 8] = [4.0, 5.0, 6.0, 6.5, 7.0, 7.5, 8.0, 9.0];

impl ConeTier {
    /// The tier of the stars of `all` (every star's bands) not fainter than `max_v_mag`.
    fn new(all: &[Vec<TierEntry>], max_v_mag: f64, stars: &[CatalogStar]) -> ConeTier {
        let bands: Vec<Vec<TierEntry>> = all
            .iter()
            .map(|b| b.iter().copied().filter(|e| stars[e.star as usize].v_mag <= max_v_mag).collect())
            .collect();
        let band_cells = bands
            .iter()
            .map(|b| {
                let mut cells = [0u32; RA_CELLS + 1];
                for (j, c) in cells.iter_mut().enumerate() {
                    let ra = j as f64 * std::f64::consts::TAU / RA_CELLS as f64;
                    *c = b.partition_point(|e| e.ra_rad < ra) as u32;
                }
                cells[RA_CELLS] = b.len() as u32;
                cells
            })
            .collect();
        ConeTier { max_v_mag, bands, band_cells }
    }

    fn len(&self) -> usize {
        self.bands.iter().map(Vec::len).sum()
    }
}

/// A star found by [`Catalog::cone`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConeHit<'a> {
    /// The catalog entry.
    pub star: &'a CatalogStar,
    /// Its unit vector (ICRF) at the catalog's epoch of use.
    pub direction_icrf: Vector3<f64>,
}

/// Width of the cone search's declination bands, rad (1°).
const BAND_RAD: f64 = std::f64::consts::PI / 180.0;
/// Cones this wide or wider are scanned by declination alone, rad (45°).
const BANDED_MAX_RADIUS_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Right-ascension cells per band of the cone search's lookup.
const RA_CELLS: usize = 64;
/// Added to a cone's right-ascension half-width, rad (~0.2″): the window only has to hold every
/// star the exact tests then keep.
const RA_MARGIN_RAD: f64 = 1e-6;

fn band_count() -> usize {
    (std::f64::consts::PI / BAND_RAD).ceil() as usize + 1
}

/// The band of declination `dec_rad` (clamped to the poles).
fn band_of(dec_rad: f64) -> usize {
    let b = ((dec_rad + std::f64::consts::FRAC_PI_2) / BAND_RAD).floor();
    (b.max(0.0) as usize).min(band_count() - 1)
}

impl Catalog {
    /// Build from entries at `catalog_epoch_jyear`, propagated to `epoch_jyear`. Errors for an
    /// empty list, non-finite values, or positions out of range (the entry is named).
    pub fn new(stars: Vec<CatalogStar>, catalog_epoch_jyear: f64, epoch_jyear: f64) -> Result<Self> {
        if stars.is_empty() {
            return Err(Error::InvalidCatalog { reason: "the catalog has no stars".into() });
        }
        if !(catalog_epoch_jyear.is_finite() && epoch_jyear.is_finite()) {
            return Err(Error::InvalidCatalog {
                reason: format!("epochs must be finite (catalog {catalog_epoch_jyear}, requested {epoch_jyear})"),
            });
        }
        for s in &stars {
            let finite =
                [s.ra_deg, s.dec_deg, s.pm_ra_cosdec_mas_yr, s.pm_dec_mas_yr, s.v_mag].iter().all(|x| x.is_finite());
            if !finite || s.dec_deg.abs() > 90.0 || !(0.0..360.0).contains(&s.ra_deg) {
                return Err(Error::InvalidCatalog { reason: format!("HIP {}: invalid entry {s:?}", s.hip) });
            }
        }
        let directions: Vec<(u32, Vector3<f64>)> = stars
            .iter()
            .enumerate()
            .map(|(i, s)| (i as u32, s.direction_at(catalog_epoch_jyear, epoch_jyear)))
            .collect();
        Ok(Catalog::indexed(stars, directions, catalog_epoch_jyear, epoch_jyear))
    }

    /// A catalog of `stars` whose star `i` points at the direction paired with `i`, with the
    /// declination index of the cone search built (ties in declination ordered by star).
    fn indexed(
        stars: Vec<CatalogStar>,
        directions: Vec<(u32, Vector3<f64>)>,
        catalog_epoch_jyear: f64,
        epoch_jyear: f64,
    ) -> Catalog {
        let mut order: Vec<(f64, u32, Vector3<f64>)> =
            directions.into_iter().map(|(i, d)| (d.z.clamp(-1.0, 1.0).asin(), i, d)).collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut bands: Vec<Vec<TierEntry>> = vec![Vec::new(); band_count()];
        for (k, (dec, star, d)) in order.iter().enumerate() {
            let ra_rad = d.y.atan2(d.x).rem_euclid(std::f64::consts::TAU);
            bands[band_of(*dec)].push(TierEntry { ra_rad, direction: *d, k: k as u32, star: *star });
        }
        for b in &mut bands {
            b.sort_by(|x, y| x.ra_rad.total_cmp(&y.ra_rad).then(x.k.cmp(&y.k)));
        }
        let mut tiers: Vec<ConeTier> = Vec::new();
        for limit in TIER_V_MAG {
            let tier = ConeTier::new(&bands, limit, &stars);
            // A tier that holds as many stars as the one before it adds nothing.
            if tiers.last().is_none_or(|t| t.len() < tier.len()) && tier.len() < order.len() {
                tiers.push(tier);
            }
        }
        tiers.push(ConeTier::new(&bands, f64::INFINITY, &stars));
        Catalog {
            tiers,
            dec_rad: order.iter().map(|o| o.0).collect(),
            by_dec: order.iter().map(|o| o.1).collect(),
            directions: order.iter().map(|o| o.2).collect(),
            stars,
            catalog_epoch_jyear,
            epoch_jyear,
        }
    }

    /// Parse the CSV of `data/` (header `hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,
    /// v_mag,b_v`; `#` lines are comments) and propagate to `epoch_jyear`. Errors name the line.
    pub fn parse_csv(text: &str, catalog_epoch_jyear: f64, epoch_jyear: f64) -> Result<Self> {
        const HEADER: &str = "hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,v_mag,b_v";
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim_start().starts_with('#') && !l.trim().is_empty());
        match lines.next() {
            Some((_, h)) if h.trim() == HEADER => {}
            Some((i, h)) => {
                return Err(Error::InvalidCatalog {
                    reason: format!("line {}: header '{h}', expected '{HEADER}'", i + 1),
                })
            }
            None => return Err(Error::InvalidCatalog { reason: "the catalog text is empty".into() }),
        }
        let mut stars = Vec::new();
        for (i, line) in lines {
            let bad = |what: &str| Error::InvalidCatalog { reason: format!("line {}: {what}: '{line}'", i + 1) };
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != 7 {
                return Err(bad(&format!("{} fields, expected 7", f.len())));
            }
            let num = |k: usize| f[k].parse::<f64>().map_err(|_| bad(&format!("field {} is not a number", k + 1)));
            stars.push(CatalogStar {
                hip: f[0].parse().map_err(|_| bad("HIP is not an unsigned integer"))?,
                ra_deg: num(1)?,
                dec_deg: num(2)?,
                pm_ra_cosdec_mas_yr: num(3)?,
                pm_dec_mas_yr: num(4)?,
                v_mag: num(5)?,
                b_v: if f[6].is_empty() { f64::NAN } else { num(6)? },
            });
        }
        Catalog::new(stars, catalog_epoch_jyear, epoch_jyear)
    }

    /// The same stars at their apparent places for an observer moving at
    /// `observer_velocity_m_s` (ICRF axes, relative to the solar-system barycentre): every
    /// direction aberrated ([`crate::world::aberration::apparent_from_catalog`]) and the cone index
    /// rebuilt. The sky a moving star tracker sees, and the reference its attitude must be solved
    /// against to be the true one. Errors for a velocity not below the speed of light.
    pub fn apparent(&self, observer_velocity_m_s: Vector3<f64>) -> Result<Catalog> {
        let mut moved = Vec::with_capacity(self.directions.len());
        for (d, &i) in self.directions.iter().zip(&self.by_dec) {
            moved.push((i, crate::world::aberration::apparent_from_catalog(*d, observer_velocity_m_s)?));
        }
        Ok(Catalog::indexed(self.stars.clone(), moved, self.catalog_epoch_jyear, self.epoch_jyear))
    }

    /// The stars, in the order they were given.
    pub fn stars(&self) -> &[CatalogStar] {
        &self.stars
    }

    /// Number of stars.
    pub fn len(&self) -> usize {
        self.stars.len()
    }

    /// Always false: a catalog has stars (construction rejects empty ones).
    pub fn is_empty(&self) -> bool {
        self.stars.is_empty()
    }

    /// The epoch positions are propagated to, Julian years.
    pub fn epoch_jyear(&self) -> f64 {
        self.epoch_jyear
    }

    /// The catalog's own epoch, Julian years.
    pub fn catalog_epoch_jyear(&self) -> f64 {
        self.catalog_epoch_jyear
    }

    /// Every star within `radius_rad` of `center_icrf` (a unit vector) and not fainter than
    /// `max_v_mag`, appended to `out` (cleared first) in order of declination.
    ///
    /// The stars of the first magnitude tier that holds every star to `max_v_mag` are looked at
    /// by declination band of [`BAND_RAD`]. Where the cone leaves both poles out, only the stars
    /// of each band within the cone's right-ascension half-width at that band (where the cap is
    /// widest within the band, plus a margin) are tested, by one dot product each; near a pole,
    /// or for a wide cone, every star of the bands the cone's declinations cross. The result is
    /// the same stars, in the same order, as the scan of every star in the declination band
    /// ([`Self::cone_scan`]; `cone_search_matches_brute_force` and `banded_cone_equals_the_scan`
    /// check it), at a fraction of the tests and of the memory read.
    pub fn cone<'a>(&'a self, center_icrf: &Vector3<f64>, radius_rad: f64, max_v_mag: f64, out: &mut Vec<ConeHit<'a>>) {
        out.clear();
        let Some((dec_c, lo, hi, cos_r)) = self.cone_band(center_icrf, radius_rad) else { return };
        let tau = std::f64::consts::TAU;
        let half_pi = std::f64::consts::FRAC_PI_2;
        // The cap's widest right-ascension half-width (at declination `asin(sin δc / cos r)`).
        let half_width = (radius_rad.sin() / dec_c.cos()).asin() + RA_MARGIN_RAD;
        let banded = dec_c.abs() + radius_rad + BAND_RAD < half_pi
            && radius_rad < BANDED_MAX_RADIUS_RAD
            && half_width.is_finite();
        let ra_c = center_icrf.y.atan2(center_icrf.x).rem_euclid(tau);
        let (sin_c, cos_c) = dec_c.sin_cos();
        let dec_widest = (sin_c / cos_r).clamp(-1.0, 1.0).asin();
        // The first tier holding every star to `max_v_mag` (the last holds them all); its
        // stars fainter than that are left out by magnitude after the direction test.
        let tier = self.tiers.iter().find(|t| t.max_v_mag >= max_v_mag).unwrap_or(&self.tiers[self.tiers.len() - 1]);
        let check_mag = tier.max_v_mag > max_v_mag;
        // The k, star and direction of every star in the cone (read from the tier, whose memory
        // the scan has just walked): bands in declination order hold ascending runs of k, each
        // band's sorted on its own (a window wrapping through RA 0 takes two runs).
        let mut ks: Vec<(u32, u32, Vector3<f64>)> = Vec::new();
        for b in band_of(dec_c - radius_rad)..=band_of(dec_c + radius_rad) {
            let (band, cells) = (&tier.bands[b], &tier.band_cells[b]);
            let start = ks.len();
            let mut take = |a: f64, z: f64| {
                let cell = ((a / tau * RA_CELLS as f64) as usize).min(RA_CELLS);
                let mut i = cells[cell] as usize;
                while i < band.len() && band[i].ra_rad < a {
                    i += 1;
                }
                ks.extend(
                    band[i..]
                        .iter()
                        .take_while(|e| e.ra_rad <= z)
                        .filter(|e| e.direction.dot(center_icrf) >= cos_r)
                        .map(|e| (e.k, e.star, e.direction)),
                );
            };
            if banded {
                // This band's half-width: the cap's at the band's declination (within the cone)
                // nearest its widest, where cos Δα = (cos r − sin δ sin δc) / (cos δ cos δc).
                let band_lo = b as f64 * BAND_RAD - half_pi;
                let (d1, d2) = (band_lo.max(dec_c - radius_rad), (band_lo + BAND_RAD).min(dec_c + radius_rad));
                let d = dec_widest.max(d1).min(d2);
                let c = (cos_r - d.sin() * sin_c) / (d.cos() * cos_c);
                let w = if c >= 1.0 { 0.0 } else { c.max(-1.0).acos() };
                let w = if w.is_finite() { (w + RA_MARGIN_RAD).min(half_width) } else { half_width };
                let (from, to) = (ra_c - w, ra_c + w);
                take(from.max(0.0), to.min(tau));
                if from < 0.0 {
                    take(from + tau, tau);
                }
                if to > tau {
                    take(0.0, to - tau);
                }
            } else {
                take(0.0, tau);
            }
            ks[start..].sort_unstable_by_key(|e| e.0);
        }
        ks.dedup_by_key(|e| e.0);
        for (_, star, direction_icrf) in ks.into_iter().filter(|e| (lo..hi).contains(&(e.0 as usize))) {
            let star = &self.stars[star as usize];
            if !check_mag || star.v_mag <= max_v_mag {
                out.push(ConeHit { star, direction_icrf });
            }
        }
    }

    /// [`Self::cone`] by scanning the whole declination band: the reference the banded search
    /// is checked against.
    pub fn cone_scan<'a>(
        &'a self,
        center_icrf: &Vector3<f64>,
        radius_rad: f64,
        max_v_mag: f64,
        out: &mut Vec<ConeHit<'a>>,
    ) {
        out.clear();
        if let Some((_, lo, hi, cos_r)) = self.cone_band(center_icrf, radius_rad) {
            self.scan_into(lo..hi, center_icrf, cos_r, max_v_mag, out);
        }
    }

    /// What both cone searches start from: the centre's declination, the declination band
    /// `lo..hi` (indices of the declination order) the cone lies in, and `cos r`; `None` for a
    /// negative or NaN radius or a non-finite centre.
    fn cone_band(&self, center_icrf: &Vector3<f64>, radius_rad: f64) -> Option<(f64, usize, usize, f64)> {
        if !(radius_rad >= 0.0) || !center_icrf.iter().all(|c| c.is_finite()) {
            return None;
        }
        let dec_c = center_icrf.z.clamp(-1.0, 1.0).asin();
        let lo = self.dec_rad.partition_point(|&d| d < dec_c - radius_rad);
        let hi = self.dec_rad.partition_point(|&d| d <= dec_c + radius_rad);
        Some((dec_c, lo, hi, radius_rad.min(std::f64::consts::PI).cos()))
    }

    fn scan_into<'a>(
        &'a self,
        ks: std::ops::Range<usize>,
        center_icrf: &Vector3<f64>,
        cos_r: f64,
        max_v_mag: f64,
        out: &mut Vec<ConeHit<'a>>,
    ) {
        for k in ks {
            self.test_into(k, center_icrf, cos_r, max_v_mag, out);
        }
    }

    #[inline]
    fn test_into<'a>(
        &'a self,
        k: usize,
        center_icrf: &Vector3<f64>,
        cos_r: f64,
        max_v_mag: f64,
        out: &mut Vec<ConeHit<'a>>,
    ) {
        let d = &self.directions[k];
        if d.dot(center_icrf) >= cos_r {
            let star = &self.stars[self.by_dec[k] as usize];
            if star.v_mag <= max_v_mag {
                out.push(ConeHit { star, direction_icrf: *d });
            }
        }
    }
}

/// The synthetic sky Sextant uses wherever a catalog path says `synthetic` (and in tests and
/// benchmarks): 23,268 stars (as many as Hipparcos to Hp 7.5) from V −1.5 to 7.5, seed 2026.
pub fn default_synthetic_catalog() -> Result<Catalog> {
    synthetic_catalog(23_268, -1.5, 7.5, 2026)
}

/// A synthetic sky for tests and demos: `n` stars uniform on the sphere at epoch 2000, with the
/// magnitude counts of the real sky, `N(< V) ∝ 10^(0.48 V)` (close to the Hipparcos counts:
/// 23,268 stars to Hp 7.5), from `v_min` to `v_max`. Not a star catalog: no star is real.
pub fn synthetic_catalog(n: usize, v_min: f64, v_max: f64, seed: u64) -> Result<Catalog> {
    use rand::Rng;
    if !(v_min.is_finite() && v_max.is_finite() && v_max > v_min) {
        return Err(Error::InvalidCatalog {
            reason: format!("synthetic magnitudes {v_min}..{v_max}: need v_min < v_max"),
        });
    }
    let mut rng = crate::rng::stream(seed, &[]);
    let (lo, hi) = (10f64.powf(0.48 * v_min), 10f64.powf(0.48 * v_max));
    let stars = (0..n)
        .map(|i| {
            let u: f64 = rng.random();
            let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
            CatalogStar {
                hip: i as u32 + 1,
                ra_deg: rng.random::<f64>() * 360.0,
                dec_deg: z.asin().to_degrees(),
                pm_ra_cosdec_mas_yr: 0.0,
                pm_dec_mas_yr: 0.0,
                v_mag: (lo + u * (hi - lo)).log10() / 0.48,
                b_v: f64::NAN,
            }
        })
        .collect();
    Catalog::new(stars, 2000.0, 2000.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn random_catalog(n: usize, seed: u64) -> Catalog {
        synthetic_catalog(n, 0.0, 7.5, seed).unwrap()
    }

    #[test]
    fn the_apparent_sky_moves_every_star_towards_the_apex_and_keeps_the_cone_search_right() {
        let cat = random_catalog(5_000, 3);
        let v = Vector3::new(0.0, 29_800.0, 7_500.0);
        let apparent = cat.apparent(v).unwrap();
        let apex = v.normalize();
        let beta = v.norm() / crate::world::aberration::SPEED_OF_LIGHT_M_S;
        // Same stars, each moved by β sin θ (first order) towards the apex.
        let (mut hits, mut moved) = (Vec::new(), Vec::new());
        cat.cone(&Vector3::x(), 0.3, 9.0, &mut hits);
        apparent.cone(&Vector3::x(), 0.3, 9.0, &mut moved);
        assert!(hits.len() > 50);
        // Stars near the cone's edge may cross it; the rest are found, each where it should be.
        let by_hip: std::collections::HashMap<u32, Vector3<f64>> =
            moved.iter().map(|h| (h.star.hip, h.direction_icrf)).collect();
        let mut found = 0;
        for h in &hits {
            let Some(a) = by_hip.get(&h.star.hip) else { continue };
            found += 1;
            let theta = h.direction_icrf.angle(&apex);
            let shift = h.direction_icrf.angle(a);
            assert!((shift - beta * theta.sin()).abs() < 2.0 * beta * beta, "HIP {}", h.star.hip);
            assert!(a.angle(&apex) < theta, "towards the apex");
        }
        assert!(found + 2 >= hits.len(), "{found} of {}", hits.len());
        // The index is rebuilt: a cone search agrees with a scan of every apparent direction.
        let all: Vec<u32> = {
            let mut v = Vec::new();
            apparent.cone(&Vector3::z(), 4.0, 9.0, &mut v);
            v.iter().map(|h| h.star.hip).collect()
        };
        assert_eq!(all.len(), cat.len());
        let centre = Vector3::new(0.3, -0.5, 0.8).normalize();
        apparent.cone(&centre, 0.2, 9.0, &mut moved);
        let mut scan = Vec::new();
        apparent.cone(&Vector3::z(), 4.0, 9.0, &mut scan);
        let expect = scan.iter().filter(|h| h.direction_icrf.dot(&centre) >= 0.2f64.cos()).count();
        assert_eq!(moved.len(), expect);
        assert!(cat.apparent(Vector3::new(3.0e8, 0.0, 0.0)).is_err());
    }

    #[test]
    fn parses_the_csv_and_names_bad_lines() {
        let text = "# comment\nhip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,v_mag,b_v\n1,0.5,10.0,1.0,-2.0,5.5,0.3\n2,359.9,-89.5,0,0,3.1,\n";
        let c = Catalog::parse_csv(text, 1991.25, 1991.25).unwrap();
        assert_eq!(c.len(), 2);
        let e = Catalog::parse_csv(
            "hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,v_mag,b_v\n1,0.5,x,0,0,5,0\n",
            1991.25,
            2000.0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("line 2") && e.contains("field 3"), "{e}");
        let e = Catalog::parse_csv("ra,dec\n", 1991.25, 2000.0).unwrap_err().to_string();
        assert!(e.contains("header"), "{e}");
        let e = Catalog::parse_csv("hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,v_mag,b_v\n", 1991.25, 2000.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no stars"), "{e}");
        assert!(Catalog::parse_csv("", 1991.25, 2000.0).is_err());
        let e = Catalog::parse_csv(
            "hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,v_mag,b_v\n7,10,95,0,0,5,0\n",
            1991.25,
            2000.0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("HIP 7"), "{e}");
    }

    #[test]
    fn proper_motion_moves_a_star_by_pm_times_dt() {
        // Barnard's star-like motion: 10 arcsec/yr north at dec 4.7°, over 30 years = 300".
        let s = CatalogStar {
            hip: 87937,
            ra_deg: 269.45,
            dec_deg: 4.7,
            pm_ra_cosdec_mas_yr: 0.0,
            pm_dec_mas_yr: 10_000.0,
            v_mag: 9.5,
            b_v: 1.7,
        };
        let a = s.direction_at(1991.25, 1991.25);
        let b = s.direction_at(1991.25, 2021.25);
        let moved_arcsec = a.angle(&b).to_degrees() * 3600.0;
        assert!((moved_arcsec - 300.0).abs() < 1e-3, "{moved_arcsec}");
        assert!(b.z > a.z, "moved north");
        // East motion: RA grows.
        let e = CatalogStar { pm_ra_cosdec_mas_yr: 10_000.0, pm_dec_mas_yr: 0.0, ..s }.direction_at(1991.25, 2021.25);
        assert!(e.y.atan2(e.x) > a.y.atan2(a.x));
    }

    proptest! {
        /// The indexed cone search finds exactly what a brute-force scan finds.
        #[test]
        fn cone_search_matches_brute_force(ra in 0.0f64..360.0, dec in -90.0f64..90.0, r_deg in 0.0f64..40.0) {
            let cat = random_catalog(3000, 5);
            let (ra, dec) = (ra.to_radians(), dec.to_radians());
            let c = Vector3::new(dec.cos() * ra.cos(), dec.cos() * ra.sin(), dec.sin());
            let r = r_deg.to_radians();
            let mut hits = Vec::new();
            cat.cone(&c, r, 6.0, &mut hits);
            let mut got: Vec<u32> = hits.iter().map(|h| h.star.hip).collect();
            got.sort_unstable();
            let mut want: Vec<u32> = cat
                .stars
                .iter()
                .filter(|s| s.v_mag <= 6.0 && s.direction_at(2000.0, 2000.0).dot(&c) >= r.cos())
                .map(|s| s.hip)
                .collect();
            want.sort_unstable();
            prop_assert_eq!(got, want);
        }
    }

    /// The banded search gives the whole band's scan: the same stars in the same order, for
    /// cones anywhere (across RA 0, near the poles, wide) and magnitude limits in every tier on
    /// the default synthetic sky.
    #[test]
    fn banded_cone_equals_the_scan() {
        let cat = default_synthetic_catalog().unwrap();
        let mut rng = crate::rng::stream(12, &[]);
        use rand::Rng;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for k in 0..2000 {
            let z: f64 = if k % 10 == 0 { 0.999 - rng.random::<f64>() * 0.01 } else { rng.random::<f64>() * 2.0 - 1.0 };
            let ra = if k % 7 == 0 { rng.random::<f64>() * 0.02 - 0.01 } else { rng.random::<f64>() * 6.3 };
            let c = Vector3::new((1.0 - z * z).sqrt() * ra.cos(), (1.0 - z * z).sqrt() * ra.sin(), z);
            let r = [0.0, 0.01, 0.12, 0.25, 0.5, 0.9][k % 6];
            // Magnitude limits on, between and past the tiers' (TIER_V_MAG).
            let m = [3.5, 4.0, 5.2, 6.5, 6.9, 7.5, 20.0][(k / 3) % 7];
            cat.cone(&c, r, m, &mut a);
            cat.cone_scan(&c, r, m, &mut b);
            // (By id and direction: the synthetic stars' B-V is NaN, which equals nothing.)
            let ids = |h: &[ConeHit]| h.iter().map(|x| (x.star.hip, x.direction_icrf)).collect::<Vec<_>>();
            assert_eq!(ids(&a), ids(&b), "centre {c:?}, radius {r}");
        }
    }

    #[test]
    fn cone_with_bad_input_is_empty_not_a_panic() {
        let cat = random_catalog(100, 1);
        let mut hits = vec![];
        cat.cone(&Vector3::new(f64::NAN, 0.0, 1.0), 0.1, 10.0, &mut hits);
        assert!(hits.is_empty());
        cat.cone(&Vector3::z(), -1.0, 10.0, &mut hits);
        assert!(hits.is_empty());
        cat.cone(&Vector3::z(), 4.0, 10.0, &mut hits);
        assert_eq!(hits.len(), 100, "a radius past pi covers the sky");
    }
}
