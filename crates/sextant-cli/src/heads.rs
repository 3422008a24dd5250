//! `sextant heads`: a star-tracker system of several heads over one orbit. The spacecraft flies
//! the sun-synchronous LEO preset (550 km, LTAN 10:30; DE421 where installed) with its body in the
//! local vertical frame (x along track, y along the orbit normal r × v, z to the zenith); each
//! head, tilted `--elevation-deg` above the local horizontal at its `--azimuth-deg` (from +x
//! towards +y), is rendered by its own sky simulator (the Earth, the Sun's and the Moon's cones,
//! aberration), and solved by its own chain with the orbit known; the heads are fused by
//! `sextant_pipeline::heads`. Availability and errors of every head alone and of the first 2..N
//! together: a table on stdout and in `heads.md`, `heads_summary.csv`, `heads_orbit.csv` (per tick
//! and configuration) and `heads_orbit.png`.

use crate::args::HeadsArgs;
use anyhow::{bail, Context, Result};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use sextant_core::attitude::Attitude;
use sextant_core::measure::detect::DetectionConfig;
use sextant_core::measure::identify::{Database, IdentifyConfig};
use sextant_core::units::ARCSEC_PER_RAD;
use sextant_msgs::builtin_interfaces::Time;
use sextant_pipeline::chain::Chain;
use sextant_pipeline::convert::frame_from_image;
use sextant_pipeline::environment::EnvironmentConfig;
use sextant_pipeline::estimator::EstimatorConfig;
use sextant_pipeline::heads::{Head, HeadSystem};
use sextant_pipeline::score::{attitude_nees, error_axes_rad};
use sextant_pipeline::sky_simulator::{SkySimulator, SkySimulatorConfig};
use sextant_report::Table;
use std::fmt::Write as _;
use std::sync::Arc;

/// A fused attitude this far from the truth is wrong, arcseconds.
const WRONG_ARCSEC: f64 = 60.0;

/// A head's mounting: boresight `elevation_deg` above the body's x-y plane (the local
/// horizontal) at `azimuth_deg` from +x towards +y; the sensor's x axis horizontal.
pub fn mount(azimuth_deg: f64, elevation_deg: f64) -> UnitQuaternion<f64> {
    let (az, el) = (azimuth_deg.to_radians(), elevation_deg.to_radians());
    let z = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let x = Vector3::new(-az.sin(), az.cos(), 0.0);
    let y = z.cross(&x);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

/// One configuration's figures over the orbit.
#[derive(Default)]
struct Tally {
    /// Ticks with a fused attitude.
    solved: u32,
    /// Of those, more than [`WRONG_ARCSEC`] off.
    wrong: u32,
    /// Of those, using a head the truth puts inside an exclusion cone.
    from_a_blind_head: u32,
    /// Ticks where every head of the configuration contributed (the accuracy figures are over
    /// these).
    all_heads: u32,
    sq: [f64; 3],
    var: [f64; 3],
    nees: Vec<f64>,
}

/// Entry point of `sextant heads`.
pub fn run(a: &HeadsArgs) -> Result<()> {
    let azimuths = crate::montecarlo::parse_values(&a.azimuth_deg, "azimuth", "0:360:120").context("--azimuth-deg")?;
    if azimuths.is_empty() || azimuths.len() > 8 {
        bail!("--azimuth-deg: 1 to 8 heads, got {}", azimuths.len());
    }
    if !(a.elevation_deg.is_finite() && (-90.0..=90.0).contains(&a.elevation_deg)) {
        bail!("--elevation-deg {}: need -90 to 90", a.elevation_deg);
    }
    if a.ticks == 0 {
        bail!("--ticks 0: need at least one");
    }
    let catalog = Arc::new(sextant_pipeline::CatalogConfig::default().load()?);
    let environment = EnvironmentConfig { enabled: true, ..Default::default() };
    let env = environment.build()?.context("the environment")?;
    if let Some(note) = env.ephemeris_note() {
        eprintln!("{note}");
    }
    let period_s = match env.orbit() {
        sextant_core::world::orbit::Orbit::Kepler(k) => k.period_s(),
        _ => bail!("the environment's orbit is not Keplerian"),
    };
    let sim_cfg = SkySimulatorConfig { environment: environment.clone(), ..Default::default() };
    let model = sim_cfg.model;
    let db = Arc::new(Database::build(
        &catalog,
        IdentifyConfig::for_camera(model.camera.half_diagonal_fov_rad(), model.camera.focal_length_px()),
    ));
    let mounts: Vec<_> = azimuths.iter().map(|&az| mount(az, a.elevation_deg)).collect();
    let names: Vec<String> = (0..mounts.len()).map(|h| format!("head {}", (b'A' + h as u8) as char)).collect();
    let mut sims = Vec::new();
    let mut heads = Vec::new();
    for (h, (name, m)) in names.iter().zip(&mounts).enumerate() {
        sims.push(SkySimulator::new(
            SkySimulatorConfig { seed: a.seed.wrapping_add(h as u64), ..sim_cfg.clone() },
            (*catalog).clone(),
        )?);
        heads.push(Head {
            name: name.clone(),
            body_from_sensor: *m,
            chain: Chain::for_instrument(
                &model.instrument(),
                &DetectionConfig::default(),
                EstimatorConfig { environment: environment.clone(), max_track_gap_s: 0.0, ..Default::default() },
                catalog.clone(),
                Some(db.clone()),
            )?,
        });
    }
    let mut system = HeadSystem::new(heads, &catalog)?;
    // Every head alone, then the first 2..N together.
    let mut configurations: Vec<Vec<usize>> = (0..mounts.len()).map(|h| vec![h]).collect();
    configurations.extend((2..=mounts.len()).map(|n| (0..n).collect()));
    let label = |c: &[usize]| c.iter().map(|&h| names[h].trim_start_matches("head ")).collect::<Vec<_>>().join("+");
    let mut tallies: Vec<Tally> = configurations.iter().map(|_| Tally::default()).collect();
    let mut per_tick = String::from("t_s,configuration,attitude,heads_used,error_arcsec,blind_heads\n");
    let mut errors: Vec<Vec<(f64, f64)>> = configurations.iter().map(|_| Vec::new()).collect();
    let bar = indicatif::ProgressBar::new(u64::from(a.ticks));
    for k in 0..a.ticks {
        let t = f64::from(k) * period_s / f64::from(a.ticks);
        let stamp = Time::from_secs_f64(t).context("stamp")?;
        let body = local_vertical(&env, t)?;
        // The local vertical frame turns once per orbit about its +y axis.
        let rate_body = Vector3::new(0.0, std::f64::consts::TAU / period_s, 0.0);
        let mut frames = Vec::new();
        let mut blind = Vec::new();
        for (sim, m) in sims.iter_mut().zip(&mounts) {
            let sensor = Attitude::from_unit_quaternion(body.inertial_from_sensor() * m);
            let f = sim.render(stamp, &sensor, (m.inverse() * rate_body).into())?;
            blind.push(!f.truth.excluded_by.is_empty());
            frames.push(frame_from_image(&f.image)?);
        }
        let results = system.solve_each(&frames, stamp)?;
        let blind_names: Vec<&str> =
            blind.iter().zip(&names).filter(|(b, _)| **b).map(|(_, n)| n.trim_start_matches("head ")).collect();
        for (c, which) in configurations.iter().enumerate() {
            let fused = system.fuse(results.clone(), which);
            let tally = &mut tallies[c];
            let error = fused.inertial_from_body.map(|est| error_axes_rad(&body, &est) * ARCSEC_PER_RAD);
            let _ = writeln!(
                per_tick,
                "{t:.1},{},{},{},{},{}",
                label(which),
                u8::from(error.is_some()),
                fused.heads_used.len(),
                error.map_or(String::new(), |e| format!("{:.4}", e.norm())),
                blind_names.join("+")
            );
            let (Some(est), Some(e)) = (fused.inertial_from_body, error) else { continue };
            tally.solved += 1;
            tally.from_a_blind_head += u32::from(fused.heads_used.iter().any(|&h| blind[h]));
            errors[c].push((t / 60.0, e.norm().max(1e-3)));
            if e.norm() > WRONG_ARCSEC {
                tally.wrong += 1;
                continue;
            }
            if fused.heads_used.len() < which.len() {
                continue;
            }
            tally.all_heads += 1;
            for i in 0..3 {
                tally.sq[i] += e[i] * e[i];
                tally.var[i] += fused.covariance_body_rad2[(i, i)];
            }
            tally.nees.extend(attitude_nees(&body, &est, &fused.covariance_body_rad2));
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut table = Table::new([
        "heads",
        "attitude",
        "wrong",
        "from a blind head",
        "every head used",
        "RMS error x / y / z (body)",
        "1-sigma x / y / z",
        "mean NEES",
    ]);
    let mut summary = String::from(
        "configuration,ticks,attitude,wrong,from_a_blind_head,every_head_used,rms_x_arcsec,rms_y_arcsec,rms_z_arcsec,sigma_x_arcsec,sigma_y_arcsec,sigma_z_arcsec,mean_nees\n",
    );
    for (which, t) in configurations.iter().zip(&tallies) {
        let n = f64::from(t.all_heads);
        let rms = t.sq.map(|s| (s / n).sqrt());
        let sigma = t.var.map(|v| (v / n).sqrt() * ARCSEC_PER_RAD);
        let mean_nees = sextant_report::stats::mean(&t.nees);
        let three = |v: [f64; 3]| format!("{:.2}″ / {:.2}″ / {:.2}″", v[0], v[1], v[2]);
        table.row([
            label(which),
            format!("{} of {} ({:.1} %)", t.solved, a.ticks, 100.0 * f64::from(t.solved) / f64::from(a.ticks)),
            t.wrong.to_string(),
            t.from_a_blind_head.to_string(),
            t.all_heads.to_string(),
            three(rms),
            three(sigma),
            format!("{mean_nees:.2}"),
        ]);
        let _ = writeln!(
            summary,
            "{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{mean_nees:.4}",
            label(which),
            a.ticks,
            t.solved,
            t.wrong,
            t.from_a_blind_head,
            t.all_heads,
            rms[0],
            rms[1],
            rms[2],
            sigma[0],
            sigma[1],
            sigma[2]
        );
    }
    let head_list: Vec<String> = names.iter().zip(&azimuths).map(|(n, az)| format!("{n} at azimuth {az}°")).collect();
    let intro = format!(
        "{} ticks over one orbit of the sun-synchronous LEO preset ({:.1} min), the body in the local vertical frame; \
         heads {} above the local horizontal: {}; ephemeris: {}. Errors over the ticks where every head of a configuration contributed.",
        a.ticks,
        period_s / 60.0,
        format_args!("{}°", a.elevation_deg),
        head_list.join(", "),
        env.ephemeris().name()
    );
    println!("{intro}\n\n{table}");
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    std::fs::write(
        a.out.join("heads.md"),
        format!("# Heads over one orbit\n\n{intro}\n\n{table}\n![availability and errors](heads_orbit.png)\n"),
    )?;
    std::fs::write(a.out.join("heads_summary.csv"), summary)?;
    std::fs::write(a.out.join("heads_orbit.csv"), per_tick)?;
    let labels: Vec<String> = configurations.iter().map(|c| label(c)).collect();
    let series: Vec<crate::plot::Named> = labels.iter().map(String::as_str).zip(errors).collect::<Vec<_>>();
    crate::plot::heads_orbit(
        &format!("{} heads over one LEO orbit, each alone and fused", mounts.len()),
        &series,
        &a.out.join("heads_orbit.png"),
    )?;
    println!("{}: heads.md, heads_summary.csv, heads_orbit.csv, heads_orbit.png", a.out.display());
    Ok(())
}

/// The body in the local vertical frame at `t_s`: z to the zenith, x along track (the
/// position's change over 1 s, made horizontal), y = z × x along the orbit normal.
fn local_vertical(env: &sextant_pipeline::environment::Environment, t_s: f64) -> Result<Attitude> {
    let at = |t: f64| -> Result<Vector3<f64>> { Ok(-env.at(Time::from_secs_f64(t).context("stamp")?)?.bodies.earth_m) };
    let (r, r_next) = (at(t_s)?, at(t_s + 1.0)?);
    let z = r.normalize();
    let v = r_next - r;
    let x = (v - z * v.dot(&z)).normalize();
    let y = z.cross(&x);
    Ok(Attitude::from_unit_quaternion(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[x, y, z]),
    ))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mount_points_its_boresight_where_asked() {
        let m = mount(90.0, 45.0);
        let b = m * Vector3::z();
        let s = std::f64::consts::FRAC_1_SQRT_2;
        assert!((b - Vector3::new(0.0, s, s)).norm() < 1e-12, "{b}");
        // The sensor's x axis stays horizontal.
        assert!((m * Vector3::x()).z.abs() < 1e-12);
    }
}
