//! Built-in attitude scenarios of the sky simulator, for runs without a GNC loop.
//!
//! Rates are body rates in the sensor frame (x, y cross-boresight, z about the boresight), degrees
//! per second in the configuration; attitudes are `inertial_from_sensor`, starting from a boresight
//! at `(ra_deg, dec_deg)` rolled by `roll_deg` (docs/conventions.md). Time `t_s` counts from the
//! scenario's start.

use anyhow::{bail, ensure, Context, Result};
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use sextant_core::attitude::Attitude;
use std::path::PathBuf;

/// A scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Scenario {
    /// A fixed attitude.
    InertialHold {
        /// Boresight right ascension, degrees (default 83.8, as the default slew's start).
        #[serde(default = "default_ra_deg")]
        ra_deg: f64,
        /// Boresight declination, degrees (default −1.2).
        #[serde(default = "default_dec_deg")]
        dec_deg: f64,
        /// Roll about the boresight, degrees (default 0).
        #[serde(default)]
        roll_deg: f64,
    },
    /// A constant body rate from the start attitude.
    Slew {
        /// Start boresight right ascension, degrees (default 83.8).
        #[serde(default = "default_ra_deg")]
        ra_deg: f64,
        /// Start boresight declination, degrees (default −1.2).
        #[serde(default = "default_dec_deg")]
        dec_deg: f64,
        /// Start roll, degrees (default 0).
        #[serde(default)]
        roll_deg: f64,
        /// Body rate, sensor frame, degrees per second.
        rate_deg_s: [f64; 3],
    },
    /// Torque-free axisymmetric tumble: the body rate's cross-boresight part turns about the
    /// boresight at `nutation_deg_s` while its boresight part stays (a spinning, nutating body).
    Tumble {
        /// Start boresight right ascension, degrees (default 83.8).
        #[serde(default = "default_ra_deg")]
        ra_deg: f64,
        /// Start boresight declination, degrees (default −1.2).
        #[serde(default = "default_dec_deg")]
        dec_deg: f64,
        /// Start roll, degrees (default 0).
        #[serde(default)]
        roll_deg: f64,
        /// Body rate at t = 0, sensor frame, degrees per second.
        rate_deg_s: [f64; 3],
        /// Rate at which the transverse rate turns in the body frame, degrees per second.
        nutation_deg_s: f64,
    },
    /// An attitude time series: a CSV with header `t_s,qx,qy,qz,qw` (inertial_from_sensor),
    /// times increasing; attitudes between rows are slerped, the rate is that of the segment.
    /// Before the first row and after the last, the end attitudes hold.
    Csv {
        /// The file.
        path: PathBuf,
    },
}

/// The default pointing of every scenario kind: the default slew's start (Orion).
fn default_ra_deg() -> f64 {
    83.8
}

fn default_dec_deg() -> f64 {
    -1.2
}

impl Default for Scenario {
    /// A slow slew across Orion (0.1°/s about sensor x, 0.05°/s roll: 0.5 px of smear in the
    /// default 0.1 s exposure).
    fn default() -> Self {
        Scenario::Slew {
            ra_deg: default_ra_deg(),
            dec_deg: default_dec_deg(),
            roll_deg: 0.0,
            rate_deg_s: [0.1, 0.0, 0.05],
        }
    }
}

/// A scenario ready to evaluate.
#[derive(Clone, Debug)]
pub struct Trajectory {
    start: Attitude,
    kind: Kind,
}

#[derive(Clone, Debug)]
enum Kind {
    Hold,
    Slew { rate: Vector3<f64> },
    Tumble { rate0: Vector3<f64>, nutation: f64 },
    Series { t: Vec<f64>, q: Vec<UnitQuaternion<f64>> },
}

fn finite(v: &[f64], what: &str) -> Result<()> {
    ensure!(v.iter().all(|x| x.is_finite()), "scenario {what} {v:?} is not finite");
    Ok(())
}

/// Parse a `t_s,qx,qy,qz,qw` CSV.
pub fn parse_series(text: &str) -> Result<(Vec<f64>, Vec<UnitQuaternion<f64>>)> {
    let mut t = Vec::new();
    let mut q = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || (i == 0 && line.starts_with('t')) {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        ensure!(cols.len() == 5, "line {}: expected t_s,qx,qy,qz,qw, got {} columns", i + 1, cols.len());
        let v: Vec<f64> = cols
            .iter()
            .map(|c| c.parse::<f64>().with_context(|| format!("line {}: '{c}' is not a number", i + 1)))
            .collect::<Result<_>>()?;
        let a = Attitude::from_xyzw(v[1], v[2], v[3], v[4]).with_context(|| format!("line {}", i + 1))?;
        ensure!(v[0].is_finite(), "line {}: time is not finite", i + 1);
        if let Some(&last) = t.last() {
            ensure!(v[0] > last, "line {}: time {} does not increase", i + 1, v[0]);
        }
        t.push(v[0]);
        q.push(a.inertial_from_sensor());
    }
    if t.is_empty() {
        bail!("the attitude series has no rows");
    }
    Ok((t, q))
}

impl Trajectory {
    /// Validate the scenario (and read its file).
    pub fn new(s: &Scenario) -> Result<Trajectory> {
        let deg = |v: [f64; 3]| Vector3::from(v).map(f64::to_radians);
        Ok(match s {
            Scenario::InertialHold { ra_deg, dec_deg, roll_deg } => {
                Trajectory { start: Attitude::from_ra_dec_roll_deg(*ra_deg, *dec_deg, *roll_deg)?, kind: Kind::Hold }
            }
            Scenario::Slew { ra_deg, dec_deg, roll_deg, rate_deg_s } => {
                finite(rate_deg_s, "rate_deg_s")?;
                Trajectory {
                    start: Attitude::from_ra_dec_roll_deg(*ra_deg, *dec_deg, *roll_deg)?,
                    kind: Kind::Slew { rate: deg(*rate_deg_s) },
                }
            }
            Scenario::Tumble { ra_deg, dec_deg, roll_deg, rate_deg_s, nutation_deg_s } => {
                finite(rate_deg_s, "rate_deg_s")?;
                finite(&[*nutation_deg_s], "nutation_deg_s")?;
                Trajectory {
                    start: Attitude::from_ra_dec_roll_deg(*ra_deg, *dec_deg, *roll_deg)?,
                    kind: Kind::Tumble { rate0: deg(*rate_deg_s), nutation: nutation_deg_s.to_radians() },
                }
            }
            Scenario::Csv { path } => {
                let text = std::fs::read_to_string(path)
                    .with_context(|| format!("reading the attitude series {}", path.display()))?;
                let (t, q) = parse_series(&text).with_context(|| format!("attitude series {}", path.display()))?;
                Trajectory { start: Attitude::from_unit_quaternion(q[0]), kind: Kind::Series { t, q } }
            }
        })
    }

    /// Attitude and body rate (sensor frame, rad/s) at `t_s`.
    pub fn at(&self, t_s: f64) -> (Attitude, [f64; 3]) {
        let q0 = self.start.inertial_from_sensor();
        match &self.kind {
            Kind::Hold => (self.start, [0.0; 3]),
            Kind::Slew { rate } => {
                let q = q0 * UnitQuaternion::from_scaled_axis(rate * t_s);
                (Attitude::from_unit_quaternion(q), (*rate).into())
            }
            Kind::Tumble { rate0, nutation } => {
                // q(t) = q0 · exp(t (ω0 + λẑ)) · exp(−t λẑ) has body rate R_z(λt) ω0: the
                // transverse rate turns about the boresight at λ, its z part stays.
                let lz = Vector3::new(0.0, 0.0, *nutation);
                let a = q0 * UnitQuaternion::from_scaled_axis((rate0 + lz) * t_s);
                let q = a * UnitQuaternion::from_scaled_axis(-lz * t_s);
                let omega = UnitQuaternion::from_scaled_axis(lz * t_s) * rate0;
                (Attitude::from_unit_quaternion(q), omega.into())
            }
            Kind::Series { t, q } => {
                let n = t.len();
                if n == 1 || t_s <= t[0] {
                    return (Attitude::from_unit_quaternion(q[0]), [0.0; 3]);
                }
                if t_s >= t[n - 1] {
                    return (Attitude::from_unit_quaternion(q[n - 1]), [0.0; 3]);
                }
                let i = t.partition_point(|&x| x <= t_s) - 1;
                let (ta, tb) = (t[i], t[i + 1]);
                let step = q[i].inverse() * q[i + 1];
                let rate = step.scaled_axis() / (tb - ta);
                let qi = q[i] * UnitQuaternion::from_scaled_axis(rate * (t_s - ta));
                (Attitude::from_unit_quaternion(qi), rate.into())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Numerical body rate from the attitude: 2 q⁻¹ q̇.
    fn numeric_rate(tr: &Trajectory, t: f64) -> Vector3<f64> {
        let h = 1e-4;
        let (a, _) = tr.at(t - h);
        let (b, _) = tr.at(t + h);
        (a.inertial_from_sensor().inverse() * b.inertial_from_sensor()).scaled_axis() / (2.0 * h)
    }

    #[test]
    fn reported_rates_are_the_attitudes_derivative() {
        for s in [
            Scenario::default(),
            Scenario::Tumble {
                ra_deg: 10.0,
                dec_deg: 50.0,
                roll_deg: 5.0,
                rate_deg_s: [3.0, -1.0, 10.0],
                nutation_deg_s: 7.0,
            },
        ] {
            let tr = Trajectory::new(&s).unwrap();
            for t in [0.3, 2.0, 17.5] {
                let (_, rate) = tr.at(t);
                let n = numeric_rate(&tr, t);
                assert!((Vector3::from(rate) - n).norm() < 1e-6, "{s:?} t {t}: {rate:?} vs {n}");
            }
        }
        let (a, _) = Trajectory::new(&Scenario::default()).unwrap().at(0.0);
        let [ra, dec, _] = a.to_ra_dec_roll_deg();
        assert!((ra - 83.8).abs() < 1e-9 && (dec + 1.2).abs() < 1e-9);
    }

    #[test]
    fn series_interpolate_and_bad_files_are_refused() {
        let a = Attitude::from_ra_dec_roll_deg(0.0, 0.0, 0.0).unwrap();
        let b = Attitude::from_ra_dec_roll_deg(2.0, 0.0, 0.0).unwrap();
        let [ax, ay, az, aw] = a.to_xyzw();
        let [bx, by, bz, bw] = b.to_xyzw();
        let text = format!("t_s,qx,qy,qz,qw\n0,{ax},{ay},{az},{aw}\n2,{bx},{by},{bz},{bw}\n");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.csv");
        std::fs::write(&path, &text).unwrap();
        let tr = Trajectory::new(&Scenario::Csv { path }).unwrap();
        let (mid, rate) = tr.at(1.0);
        assert!((mid.to_ra_dec_roll_deg()[0] - 1.0).abs() < 1e-9);
        assert!((Vector3::from(rate).norm() - 1f64.to_radians()).abs() < 1e-12);
        assert_eq!(tr.at(5.0).1, [0.0; 3]);
        assert!(parse_series("t_s,qx,qy,qz,qw\n").unwrap_err().to_string().contains("no rows"));
        assert!(parse_series("0,0,0,0,2\n").unwrap_err().to_string().contains("line 1"));
        assert!(parse_series("0,0,0,0,1\n0,0,0,0,1\n").unwrap_err().to_string().contains("does not increase"));
        assert!(parse_series("0,0,0,x,1\n").unwrap_err().to_string().contains("'x' is not a number"));
        assert!(Trajectory::new(&Scenario::Slew {
            ra_deg: 0.0,
            dec_deg: 0.0,
            roll_deg: 0.0,
            rate_deg_s: [f64::NAN, 0.0, 0.0]
        })
        .is_err());
        assert!(Trajectory::new(&Scenario::InertialHold { ra_deg: 0.0, dec_deg: 91.0, roll_deg: 0.0 }).is_err());
    }
}
