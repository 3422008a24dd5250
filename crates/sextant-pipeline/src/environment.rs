//! The spacecraft's world, shared by the sky simulator and the attitude estimator: a scenario
//! epoch, an orbit, an ephemeris, and what a frame's stamp means in them.
//!
//! A stamp `t` (the ROS `builtin_interfaces/Time` of a frame, simulation time) is the instant
//! `epoch_utc + t` seconds (SI seconds, leap seconds counted: `sextant_core::world::time`). Off by
//! default: without `[environment] enabled = true` the frames are those of a star tracker at
//! rest at the catalog's places, as before issue 15.
//!
//! ```toml
//! [environment]
//! enabled = true
//! epoch_utc = "2026-03-20T12:00:00"
//! orbit = { kind = "sun_synchronous", altitude_km = 550.0, ltan_hours = 10.5 }
//! # ephemeris_spk = "data/de421.bsp"   # default: DE421 where installed, else analytic
//! ```
//!
//! The ephemeris: `ephemeris_spk` unset finds JPL's DE421 where the test command or
//! `python3 data/fetch_de421.py` put it ([`default_ephemeris_path`]: `$SEXTANT_EPHEMERIS`,
//! then the source tree's `data/de421.bsp`, then `$XDG_DATA_HOME/sextant/de421.bsp`); when none
//! is there the analytic ephemeris is the stated fallback ([`Environment::ephemeris_note`] says
//! so, and the nodes log it). `ephemeris_spk = "analytic"` asks for it by name.

use anyhow::{ensure, Context, Result};
use serde::{Deserialize, Serialize};
use sextant_core::sim::sky::Vantage;
use sextant_core::world::orbit::{Orbit, OrbitConfig, OrbitState};
use sextant_core::world::planets::PlanetPlace;
use sextant_core::world::solar_system::{BodyAngles, Ephemeris, Exclusion, ExclusionConfig, SkyBodies};
use sextant_core::world::spk::Spk;
use sextant_core::world::time::{parse_utc, Epoch, ScenarioClock};
use sextant_msgs::builtin_interfaces::Time;
use std::path::PathBuf;
use std::sync::Arc;

/// The `[environment]` table of the simulator's and the estimator's configurations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields, default)]
pub struct EnvironmentConfig {
    /// Simulate the orbit, the time scale and the bodies. Default false: frames as at rest.
    pub enabled: bool,
    /// The instant of stamp 0, ISO 8601 UTC (`2026-03-20T12:00:00`).
    pub epoch_utc: String,
    /// The orbit (a table with `kind`: `sun_synchronous`, `geostationary`, `kepler`, `tle`).
    pub orbit: OrbitConfig,
    /// A JPL ephemeris in SPK format (DE421: `python3 data/fetch_de421.py` writes
    /// `data/de421.bsp`). Unset (default): DE421 where installed (module documentation), else
    /// the analytic ephemeris (Sun ~30″, Moon ~0.3°, planets to arcminutes); `"analytic"` (or
    /// empty): the analytic one.
    pub ephemeris_spk: Option<PathBuf>,
    /// Draw the planets (Mercury to Neptune, `sextant_core::world::planets`) into the frames,
    /// name them in the truth, and let the estimator set aside detections at their places.
    /// Default true.
    pub planets: bool,
    /// Stellar aberration: the simulator draws apparent places, the estimator corrects for
    /// them. Default true.
    pub aberration: bool,
    /// Height above the Earth's equatorial radius below which stars are hidden and that the
    /// limb angle counts from, km. Default 100.
    pub atmosphere_margin_km: f64,
    /// The tracker's exclusion cones (Sun 30°, Moon 10°, Earth's limb 15°): the estimator
    /// answers `valid = false` with the reason for a boresight inside one; the simulator names
    /// the body in the truth's `excluded_by` and scales its stray light to them.
    pub exclusion: ExclusionConfig,
    /// With `orbit.kind = "external"`: the frame `nav_msgs/Odometry` on `orbit/odometry` must be
    /// in (`header.frame_id`): geocentric, ICRF axes (`crate::odometry`). Default `gcrf`.
    pub odometry_frame_id: String,
}

impl Default for EnvironmentConfig {
    fn default() -> Self {
        EnvironmentConfig {
            enabled: false,
            epoch_utc: "2026-03-20T12:00:00".into(),
            orbit: OrbitConfig::SunSynchronous { altitude_km: 550.0, ltan_hours: 10.5 },
            ephemeris_spk: None,
            planets: true,
            aberration: true,
            atmosphere_margin_km: 100.0,
            exclusion: ExclusionConfig::default(),
            odometry_frame_id: "gcrf".into(),
        }
    }
}

impl EnvironmentConfig {
    /// The environment, or `None` when it is off. Errors name the field (and the file).
    pub fn build(&self) -> Result<Option<Environment>> {
        if !self.enabled {
            return Ok(None);
        }
        ensure!(
            self.atmosphere_margin_km.is_finite() && (0.0..=1000.0).contains(&self.atmosphere_margin_km),
            "environment.atmosphere_margin_km {} must be in 0..=1000",
            self.atmosphere_margin_km
        );
        self.exclusion.validate().context("environment.exclusion")?;
        let epoch = parse_utc(&self.epoch_utc).context("environment.epoch_utc")?;
        let orbit = self.orbit.build(epoch).context("environment.orbit")?;
        let (path, ephemeris_note) = match &self.ephemeris_spk {
            Some(p) if p.as_os_str().is_empty() || p.as_os_str() == "analytic" => (None, None),
            Some(p) => (Some(p.clone()), None),
            None => match default_ephemeris_path() {
                Some(p) => (Some(p), None),
                None => (
                    None,
                    Some(
                        "no JPL ephemeris found (python3 data/fetch_de421.py installs DE421, or set \
                         environment.ephemeris_spk): the analytic ephemeris is used (Sun ~30\", Moon ~0.3°)"
                            .to_string(),
                    ),
                ),
            },
        };
        match (&ephemeris_note, &path) {
            (Some(note), _) => log::warn!("environment: {note}"),
            (None, Some(p)) => log::info!("environment: ephemeris {}", p.display()),
            (None, None) => {
                log::info!("environment: the analytic ephemeris (environment.ephemeris_spk = \"analytic\")")
            }
        }
        let ephemeris = match path {
            None => Ephemeris::Analytic,
            Some(path) => {
                let bytes = std::fs::read(&path)
                    .with_context(|| format!("reading the ephemeris {} (environment.ephemeris_spk)", path.display()))?;
                let spk = Spk::parse(bytes).with_context(|| format!("parsing the ephemeris {}", path.display()))?;
                Ephemeris::Jpl(Arc::new(spk))
            }
        };
        let env = Environment {
            clock: ScenarioClock::new(epoch),
            orbit,
            ephemeris,
            ephemeris_note,
            planets: self.planets,
            aberration: self.aberration,
            atmosphere_m: self.atmosphere_margin_km * 1e3,
            exclusion: self.exclusion,
            odometry_frame_id: self.odometry_frame_id.clone(),
        };
        // Fail at start, not at the first frame: the epoch must be inside the ephemeris (an
        // external orbit has no state yet: checked from a stand-in one).
        if env.is_external() {
            let stand_in = OrbitState {
                position_m: nalgebra::Vector3::new(7.0e6, 0.0, 0.0),
                velocity_m_s: nalgebra::Vector3::new(0.0, 7.5e3, 0.0),
            };
            env.ephemeris.seen_from(epoch, &stand_in).context("environment at the epoch")?;
        } else {
            env.at(Time::default()).context("environment at the epoch")?;
        }
        Ok(Some(env))
    }
}

/// Where DE421 is found when `environment.ephemeris_spk` is unset: `$SEXTANT_EPHEMERIS` (a file;
/// empty: none), else `data/de421.bsp` of the source tree this was built from (where
/// `python3 data/fetch_de421.py` and the test command put it), else
/// `$XDG_DATA_HOME/sextant/de421.bsp` (`~/.local/share/sextant/de421.bsp`). `None` when the
/// first that applies does not exist.
pub fn default_ephemeris_path() -> Option<PathBuf> {
    default_ephemeris_path_from(|k| std::env::var_os(k))
}

/// [`default_ephemeris_path`] with the environment variables from `var` (tested without the
/// process environment).
pub fn default_ephemeris_path_from(var: impl Fn(&str) -> Option<std::ffi::OsString>) -> Option<PathBuf> {
    if let Some(p) = var("SEXTANT_EPHEMERIS") {
        let p = PathBuf::from(p);
        return (!p.as_os_str().is_empty() && p.is_file()).then_some(p);
    }
    let source_tree = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/de421.bsp");
    if source_tree.is_file() {
        return Some(source_tree);
    }
    let data_home = var("XDG_DATA_HOME")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".local/share")))?;
    let p = data_home.join("sextant/de421.bsp");
    p.is_file().then_some(p)
}

/// Give `odometry` to a node's environment ([`Environment::set_odometry`]); an error when the
/// node has none (`environment.enabled` false). The simulator's and the estimator's `set_odometry`.
pub fn set_odometry(environment: &mut Option<Environment>, odometry: &sextant_msgs::nav_msgs::Odometry) -> Result<()> {
    match environment {
        Some(env) => env.set_odometry(odometry),
        None => anyhow::bail!("an odometry state arrived but environment.enabled is false"),
    }
}

/// A built environment (see [`EnvironmentConfig`]).
#[derive(Clone, Debug)]
pub struct Environment {
    clock: ScenarioClock,
    orbit: Orbit,
    ephemeris: Ephemeris,
    ephemeris_note: Option<String>,
    planets: bool,
    aberration: bool,
    atmosphere_m: f64,
    exclusion: ExclusionConfig,
    odometry_frame_id: String,
}

/// The environment at one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Moment {
    /// The instant (UTC).
    pub epoch: Epoch,
    /// The spacecraft's geocentric state, GCRF.
    pub state: OrbitState,
    /// The Sun, the Moon and the Earth from the spacecraft, and the aberration velocity.
    pub bodies: SkyBodies,
    /// The planets from the spacecraft (astrometric places, magnitudes).
    pub planets: [PlanetPlace; 7],
}

impl Environment {
    /// The instant a stamp stands for.
    pub fn epoch_at(&self, stamp: Time) -> Epoch {
        self.clock.at(stamp.as_nanos() as f64 * 1e-9)
    }

    /// The environment at `stamp`.
    pub fn at(&self, stamp: Time) -> Result<Moment> {
        let epoch = self.epoch_at(stamp);
        let state = self.orbit.state(epoch)?;
        let bodies = self.ephemeris.seen_from(epoch, &state)?;
        let planets = self.ephemeris.planets(epoch, &state)?;
        Ok(Moment { epoch, state, bodies, planets })
    }

    /// The orbit.
    pub fn orbit(&self) -> &Orbit {
        &self.orbit
    }

    /// Whether the orbit comes from outside (`orbit.kind = "external"`).
    pub fn is_external(&self) -> bool {
        matches!(self.orbit, Orbit::External(_))
    }

    /// Take an external orbit state (`nav_msgs/Odometry`, read by [`crate::odometry`]). Errors
    /// when the orbit is not external, or for a message in another frame or unphysical.
    pub fn set_odometry(&mut self, odometry: &sextant_msgs::nav_msgs::Odometry) -> Result<()> {
        anyhow::ensure!(self.is_external(), "an odometry state arrived but environment.orbit.kind is not \"external\"");
        let (stamp, state) = crate::odometry::orbit_state(odometry, &self.odometry_frame_id)?;
        let at = self.epoch_at(stamp);
        if let Orbit::External(ext) = &mut self.orbit {
            ext.set(at, state)?;
        }
        Ok(())
    }

    /// Whether stellar aberration is on.
    pub fn aberration(&self) -> bool {
        self.aberration
    }

    /// The atmosphere margin, m.
    pub fn atmosphere_m(&self) -> f64 {
        self.atmosphere_m
    }

    /// The ephemeris in use.
    pub fn ephemeris(&self) -> &Ephemeris {
        &self.ephemeris
    }

    /// Why the ephemeris is the analytic one although none was asked for (no DE421 found), for
    /// the nodes' logs; `None` otherwise.
    pub fn ephemeris_note(&self) -> Option<&str> {
        self.ephemeris_note.as_deref()
    }

    /// The planets in the sky at `moment` (none when `planets` is off).
    pub fn planets<'m>(&self, moment: &'m Moment) -> &'m [PlanetPlace] {
        if self.planets {
            &moment.planets
        } else {
            &[]
        }
    }

    /// What the camera sees from at `moment`: aberrated by its velocity (if on), hidden by the
    /// Earth, with the planets (if on).
    pub fn vantage<'m>(&self, moment: &'m Moment) -> Vantage<'m> {
        Vantage {
            planets: self.planets(moment),
            observer_velocity_m_s: self.aberration.then_some(moment.bodies.observer_velocity_m_s),
            earth_disc: Some((
                moment.bodies.earth_m.normalize(),
                moment.bodies.earth_angular_radius_rad(self.atmosphere_m),
            )),
        }
    }

    /// The exclusion cones.
    pub fn exclusion(&self) -> &ExclusionConfig {
        &self.exclusion
    }

    /// The cone `boresight_icrf` is inside at `moment`, if any.
    pub fn excluded_by(&self, moment: &Moment, boresight_icrf: &nalgebra::Vector3<f64>) -> Option<Exclusion> {
        self.exclusion.excluded_by(&self.angles(moment, boresight_icrf))
    }

    /// The angles from `boresight_icrf` to the bodies at `moment`.
    pub fn angles(&self, moment: &Moment, boresight_icrf: &nalgebra::Vector3<f64>) -> BodyAngles {
        moment.bodies.angles(boresight_icrf, self.atmosphere_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_by_default_and_errors_name_the_field() {
        assert!(EnvironmentConfig::default().build().unwrap().is_none());
        let bad_epoch = EnvironmentConfig { enabled: true, epoch_utc: "yesterday".into(), ..Default::default() };
        let e = format!("{:#}", bad_epoch.build().unwrap_err());
        assert!(e.contains("environment.epoch_utc"), "{e}");
        let missing = EnvironmentConfig {
            enabled: true,
            ephemeris_spk: Some("/nonexistent/de421.bsp".into()),
            ..Default::default()
        };
        let e = format!("{:#}", missing.build().unwrap_err());
        assert!(e.contains("environment.ephemeris_spk") && e.contains("/nonexistent/de421.bsp"), "{e}");
        let junk = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(junk.path(), vec![7u8; 2048]).unwrap();
        let not_spk =
            EnvironmentConfig { enabled: true, ephemeris_spk: Some(junk.path().into()), ..Default::default() };
        let e = format!("{:#}", not_spk.build().unwrap_err());
        assert!(e.contains("not an SPK file"), "{e}");
        let late = EnvironmentConfig {
            enabled: true,
            epoch_utc: "2075-01-01T00:00:00".into(),
            ephemeris_spk: Some("analytic".into()),
            ..Default::default()
        };
        let e = format!("{:#}", late.build().unwrap_err());
        assert!(e.contains("1800-2050"), "{e}");
        // DE421 (the default where installed) begins in 1899 (the orbit's analytic mean Sun,
        // 1800-2050, holds there).
        let early = EnvironmentConfig { enabled: true, epoch_utc: "1890-01-01T00:00:00".into(), ..Default::default() };
        let e = format!("{:#}", early.build().unwrap_err());
        assert!(e.contains("outside the file's span"), "{e}");
    }

    /// DE421 by default where the test command installed it (`python3 data/fetch_de421.py`), the
    /// analytic ephemeris by name or as the stated fallback.
    #[test]
    fn de421_is_the_default_where_installed_and_analytic_the_stated_fallback() {
        let installed = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/de421.bsp");
        assert!(installed.is_file(), "{} is missing: run python3 data/fetch_de421.py", installed.display());
        let on = |spk: Option<&str>| {
            EnvironmentConfig { enabled: true, ephemeris_spk: spk.map(Into::into), ..Default::default() }
                .build()
                .unwrap()
                .unwrap()
        };
        if std::env::var_os("SEXTANT_EPHEMERIS").is_none() {
            let env = on(None);
            assert_eq!(env.ephemeris().name(), "jpl");
            assert_eq!(env.ephemeris_note(), None);
        }
        for by_name in ["analytic", ""] {
            let env = on(Some(by_name));
            assert_eq!(env.ephemeris().name(), "analytic");
            assert_eq!(env.ephemeris_note(), None, "asked for by name: no note");
        }
        // The search order, through a map instead of the process environment.
        let vars = |pairs: Vec<(&'static str, std::ffi::OsString)>| {
            move |k: &str| pairs.iter().find(|(name, _)| *name == k).map(|(_, v)| v.clone())
        };
        assert_eq!(default_ephemeris_path_from(vars(vec![("SEXTANT_EPHEMERIS", "".into())])), None, "empty: none");
        assert_eq!(
            default_ephemeris_path_from(vars(vec![("SEXTANT_EPHEMERIS", "/nonexistent.bsp".into())])),
            None,
            "a missing file is not found"
        );
        assert_eq!(
            default_ephemeris_path_from(vars(vec![("SEXTANT_EPHEMERIS", installed.clone().into_os_string())])),
            Some(installed.clone())
        );
        assert_eq!(default_ephemeris_path_from(vars(vec![])), Some(installed), "the source tree's data/");
    }

    #[test]
    fn a_stamp_is_seconds_after_the_epoch_on_the_orbit() {
        let env = EnvironmentConfig { enabled: true, ..Default::default() }.build().unwrap().unwrap();
        let a = env.at(Time::default()).unwrap();
        let b = env.at(Time::from_secs_f64(60.0).unwrap()).unwrap();
        assert!((sextant_core::world::time::seconds_between(a.epoch, b.epoch) - 60.0).abs() < 1e-9);
        // 550 km: 7.59 km/s, so a minute is ~455 km along the orbit.
        let moved_km = (b.state.position_m - a.state.position_m).norm() / 1e3;
        assert!((moved_km - 455.0).abs() < 5.0, "{moved_km}");
        assert!(env.vantage(&a).observer_velocity_m_s.is_some());
    }

    /// The fraction of one orbit each preset's tracker spends inside an exclusion cone (the
    /// figures of docs/conventions.md, "Bright bodies"), sampled every 30 s (GEO: 2 min), with
    /// the analytic check the GEO case allows: a boresight in the equator is within
    /// asin((R + 100 km) / r) + 15° of the Earth's centre for 2 x 23.8° of the 360° a sidereal day
    /// turns, 13.2 %.
    #[test]
    fn the_presets_spend_the_documented_fractions_of_an_orbit_blinded() {
        use nalgebra::Vector3;
        use sextant_core::world::orbit::OrbitConfig;
        let ra_dec = |ra: f64, dec: f64| {
            let (a, d) = (ra.to_radians(), dec.to_radians());
            Vector3::new(d.cos() * a.cos(), d.cos() * a.sin(), d.sin())
        };
        let sso = OrbitConfig::SunSynchronous { altitude_km: 550.0, ltan_hours: 10.5 };
        let geo = OrbitConfig::Geostationary { longitude_deg: -75.0 };
        // (name, orbit, pointing: None = zenith, Some = inertial)
        let cases = [
            ("SSO 550 km, inertial RA 83.8 Dec -1.2", sso.clone(), Some(ra_dec(83.8, -1.2))),
            ("SSO 550 km, zenith", sso, None),
            ("GEO, inertial RA 83.8 Dec -1.2", geo, Some(ra_dec(83.8, -1.2))),
        ];
        let mut fractions = Vec::new();
        for (name, orbit, pointing) in cases {
            let env = EnvironmentConfig { enabled: true, orbit, ..Default::default() }.build().unwrap().unwrap();
            let period_s = match env.orbit() {
                Orbit::Kepler(k) => k.period_s(),
                Orbit::Sgp4(_) | Orbit::External(_) => unreachable!("presets are Keplerian"),
            };
            let step_s = if period_s > 20_000.0 { 120.0 } else { 30.0 };
            let n = (period_s / step_s).round() as u32;
            let (mut sun, mut earth, mut moon, mut eclipsed) = (0u32, 0u32, 0u32, 0u32);
            for k in 0..n {
                let m = env.at(Time::from_secs_f64(f64::from(k) * step_s).unwrap()).unwrap();
                let boresight = pointing.unwrap_or_else(|| m.state.position_m.normalize());
                let angles = env.angles(&m, &boresight);
                eclipsed += u32::from(angles.sun_eclipsed);
                match env.excluded_by(&m, &boresight).map(|e| e.body) {
                    Some(sextant_core::world::solar_system::Body::Sun) => sun += 1,
                    Some(sextant_core::world::solar_system::Body::Earth) => earth += 1,
                    Some(sextant_core::world::solar_system::Body::Moon) => moon += 1,
                    None => {}
                }
            }
            let pct = |c: u32| 100.0 * f64::from(c) / f64::from(n);
            eprintln!(
                "{name}: blinded {:.1} % of the orbit (Sun {:.1} %, Earth {:.1} %, Moon {:.1} %), in the Earth's shadow {:.1} %",
                pct(sun + earth + moon),
                pct(sun),
                pct(earth),
                pct(moon),
                pct(eclipsed)
            );
            fractions.push((pct(sun), pct(earth), pct(moon), pct(eclipsed)));
        }
        // Zenith from LEO never sees the Earth's limb within 15°.
        assert_eq!(fractions[1].1, 0.0);
        // GEO: the analytic 13.2 % for the Earth, within the 2-minute sampling (0.14 % a step).
        let expected = 2.0 * ((6_478.137f64 / 42_164.17).asin().to_degrees() + 15.0) / 360.0 * 100.0;
        assert!((fractions[2].1 - expected).abs() < 0.5, "GEO Earth {} % vs {expected} %", fractions[2].1);
        // An inertial boresight from LEO passes behind the Earth's limb cone for a large part of the orbit.
        assert!(fractions[0].1 > 20.0, "{:?}", fractions[0]);
    }
}
