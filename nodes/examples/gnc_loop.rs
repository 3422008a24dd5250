//! A closed GNC loop around Sextant: where your own simulation plugs in.
//!
//! A rigid spacecraft (inertia `J`) carries the star tracker. Each 0.1 s step this program
//!  1. sends the true attitude at `t` to the sky simulator on `/attitude/command` (the simulator
//!     runs in lockstep mode: one frame per command, stamped `t`);
//!  2. waits for Sextant's `star_tracker/attitude` with stamp `t` (centroider → estimator);
//!  3. runs a rate-limited PD controller on the estimated attitude error to the target: the
//!     commanded rate is the error times 1/s, capped at 2°/s, and the torque drives the body
//!     rate (true rate plus gyro noise) to it. The target is 20° away, so the spacecraft slews at
//!     2°/s for about 8 s — 10 px of smear per 0.1 s frame, which the centroider measures as
//!     streaks — then settles and holds;
//!  4. integrates the rigid-body dynamics to `t + 0.1 s` (RK4).
//!
//! Because every frame is rendered from the command's stamp and the nodes use stamps only, the
//! loop is deterministic: the same seed gives the same CSV, run after run.
//!
//! With `--gyro` the loop also publishes its gyro (the true rate plus noise, `sensor_msgs/Imu` in
//! `base_link`, stamped `t`) on `imu` before each command: the centroider then predicts the
//! streaks from it and the estimator tracks by it. Without, both estimate the rate themselves
//! (from the frame's streaks, from consecutive solutions).
//!
//! ```text
//! launch-scripts/gnc-loop [--isolated] [--steps N] [--gyro] [--out DIR]
//! ```
//! (starts the nodes, then this program: `gnc_loop --steps N [--gyro] --out DIR`). Writes `DIR/gnc_loop.csv`
//! and `DIR/gnc_loop.png` (angle to target, true and estimated; body rate; estimation error).

use anyhow::{bail, Context, Result};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use plotters::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use ros2_client::NodeOptions;
use sextant_core::attitude::Attitude;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::QuaternionStamped;
use sextant_msgs::sensor_msgs::Imu;
use sextant_msgs::sextant::AttitudeSolution;
use sextant_msgs::std_msgs::Header;
use sextant_nodes::graph;
use sextant_nodes::names::Names;
use sextant_nodes::runtime::{init_logging, RosNode};
use sextant_pipeline::convert::{attitude_from_msg, msg_from_attitude};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use sextant_core::units::ARCSEC_PER_RAD as ARCSEC;

/// Rigid-body state: attitude (inertial_from_body) and body rate.
#[derive(Clone, Copy)]
struct State {
    q: UnitQuaternion<f64>,
    w: Vector3<f64>,
}

fn derivative(
    s: &State,
    j: &Matrix3<f64>,
    j_inv: &Matrix3<f64>,
    torque: &Vector3<f64>,
) -> (nalgebra::Quaternion<f64>, Vector3<f64>) {
    let omega = nalgebra::Quaternion::new(0.0, s.w.x, s.w.y, s.w.z);
    let q_dot = s.q.into_inner() * omega * 0.5;
    let w_dot = j_inv * (torque - s.w.cross(&(j * s.w)));
    (q_dot, w_dot)
}

/// One RK4 step of the Euler equations and quaternion kinematics, torque held.
fn rk4(s: &State, j: &Matrix3<f64>, torque: &Vector3<f64>, dt: f64) -> State {
    let j_inv = j.try_inverse().unwrap_or_else(Matrix3::identity);
    let add = |s: &State, (dq, dw): &(nalgebra::Quaternion<f64>, Vector3<f64>), h: f64| State {
        q: UnitQuaternion::new_normalize(s.q.into_inner() + dq * h),
        w: s.w + dw * h,
    };
    let k1 = derivative(s, j, &j_inv, torque);
    let k2 = derivative(&add(s, &k1, dt / 2.0), j, &j_inv, torque);
    let k3 = derivative(&add(s, &k2, dt / 2.0), j, &j_inv, torque);
    let k4 = derivative(&add(s, &k3, dt), j, &j_inv, torque);
    let dq = (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) / 6.0;
    let dw = (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) / 6.0;
    State { q: UnitQuaternion::new_normalize(s.q.into_inner() + dq * dt), w: s.w + dw * dt }
}

struct Row {
    t: f64,
    true_to_target_deg: f64,
    est_to_target_deg: f64,
    error_arcsec: f64,
    rate_deg_s: f64,
    valid: bool,
}

fn plot(rows: &[Row], path: &std::path::Path) -> Result<()> {
    // The CLI's embedded font (plotters draws no text without one).
    let font = include_bytes!("../../crates/sextant-cli/assets/DejaVuSans.ttf");
    plotters::style::register_font("sans-serif", FontStyle::Normal, font).map_err(|_| anyhow::anyhow!("font"))?;
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, rest) = root.split_vertically(380);
    let (middle, bottom) = rest.split_vertically(240);
    let t_max = rows.last().map(|r| r.t).unwrap_or(1.0);
    let a_max = rows.iter().map(|r| r.true_to_target_deg).fold(0.1, f64::max) * 1.1;
    let mut c = ChartBuilder::on(&top)
        .caption("Closed loop: angle to target", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, 0.0..a_max)?;
    c.configure_mesh().x_desc("time, s").y_desc("degrees").draw()?;
    let light_blue = RGBColor(120, 160, 255);
    c.draw_series(LineSeries::new(rows.iter().map(|r| (r.t, r.true_to_target_deg)), light_blue.stroke_width(5)))?
        .label("truth")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], light_blue.stroke_width(5)));
    c.draw_series(rows.iter().filter(|r| r.valid).map(|r| Circle::new((r.t, r.est_to_target_deg), 1, RED.filled())))?
        .label("Sextant's estimate")
        .legend(|(x, y)| Circle::new((x + 10, y), 2, RED.filled()));
    c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
    let w_max = rows.iter().map(|r| r.rate_deg_s).fold(0.1, f64::max) * 1.15;
    let mut c = ChartBuilder::on(&middle)
        .caption("Body rate (true)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, 0.0..w_max)?;
    c.configure_mesh().x_desc("time, s").y_desc("deg/s").draw()?;
    c.draw_series(LineSeries::new(rows.iter().map(|r| (r.t, r.rate_deg_s)), light_blue.stroke_width(3)))?;
    let e_max = rows.iter().filter(|r| r.valid).map(|r| r.error_arcsec).fold(1.0, f64::max) * 1.1;
    let mut c = ChartBuilder::on(&bottom)
        .caption("Estimation error (truth vs Sextant)", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, 0.0..e_max)?;
    c.configure_mesh().x_desc("time, s").y_desc("arcsec").draw()?;
    c.draw_series(LineSeries::new(rows.iter().filter(|r| r.valid).map(|r| (r.t, r.error_arcsec)), BLACK))?;
    root.present()?;
    Ok(())
}

fn main() -> Result<()> {
    init_logging(Some("warn"));
    let mut args = std::env::args().skip(1);
    let (mut steps, mut out, mut publish_gyro) = (300u32, PathBuf::from("runs/gnc_loop"), false);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => steps = args.next().context("--steps N")?.parse().context("--steps")?,
            "--out" => out = PathBuf::from(args.next().context("--out DIR")?),
            "--gyro" => publish_gyro = true,
            other => bail!("unknown argument {other} (--steps N, --gyro, --out DIR)"),
        }
    }
    std::fs::create_dir_all(&out)?;
    let mut ros = RosNode::start(Names::new("/", "gnc_loop", vec![])?, NodeOptions::new())?;
    let command = ros.publisher_on::<QuaternionStamped>(&graph::ATTITUDE_COMMAND)?;
    let imu = ros.publisher_on::<Imu>(&graph::IMU)?;
    let attitude = ros.subscribe_to::<AttitudeSolution>(&graph::ATTITUDE)?;
    // Wait for the simulator's command reader, then a moment for the rest of the graph.
    let t0 = Instant::now();
    while ros.node.subscription_count("/attitude/command") == 0 {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("no sky simulator (lockstep) on /attitude/command after 20 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));

    let dt = 0.1;
    let j = Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0)); // kg m²
    let start = Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0)?.inertial_from_sensor();
    // Target: 16° about sensor x and 12° about y from the start, 20° away: a cross-boresight slew.
    let target = start * UnitQuaternion::from_scaled_axis(Vector3::new(16f64.to_radians(), 12f64.to_radians(), 0.0));
    // Commanded rate: the error times 1/s (kp / kd), at most 2°/s; the torque kd (ω_cmd − ω)
    // closes the rate loop in J / kd ≈ 0.5 s. Outer and inner loop: ζ ≈ 0.7.
    let (kp, kd) = (20.0, 20.0); // N m / rad, N m s / rad
    let max_rate_rad_s = 2f64.to_radians();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let gyro = Normal::new(0.0, 1e-5).context("gyro noise")?; // rad/s
    let mut s = State { q: start, w: Vector3::zeros() };
    let mut rows = Vec::new();
    let mut estimate = s.q;
    for k in 0..steps {
        let t = f64::from(k) * dt;
        let stamp = Time::from_secs_f64(t).context("time")?;
        // The gyro: the true body rate plus noise (body frame = sensor frame here).
        let w_meas = s.w + Vector3::from_fn(|_, _| gyro.sample(&mut rng));
        if publish_gyro {
            let sample = Imu {
                header: Header { stamp, frame_id: "base_link".into() },
                angular_velocity: sextant_msgs::geometry_msgs::Vector3 { x: w_meas.x, y: w_meas.y, z: w_meas.z },
                angular_velocity_covariance: [1e-10, 0.0, 0.0, 0.0, 1e-10, 0.0, 0.0, 0.0, 1e-10],
                orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                linear_acceleration_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            imu.publish(sample).map_err(|e| anyhow::anyhow!("publishing the gyro: {e}"))?;
        }
        let msg = QuaternionStamped {
            header: Header { stamp, frame_id: "icrf".into() },
            quaternion: msg_from_attitude(&Attitude::from_unit_quaternion(s.q)),
        };
        command.publish(msg).map_err(|e| anyhow::anyhow!("publishing the command: {e}"))?;
        // Sextant's answer for this stamp (older ones, if any, are skipped).
        let waited = Instant::now();
        let mut sol = None;
        while sol.is_none() && waited.elapsed() < Duration::from_secs(5) {
            match attitude.take() {
                Ok(Some((a, _))) if a.header.stamp == stamp => sol = Some(a),
                Ok(Some(_)) => {}
                Ok(None) => std::thread::sleep(Duration::from_micros(200)),
                Err(e) => bail!("reading the attitude: {e:?}"),
            }
        }
        let sol = sol.with_context(|| format!("no attitude for t = {t:.1} s within 5 s (is the graph running?)"))?;
        let valid = sol.valid;
        if valid {
            estimate = attitude_from_msg(&sol.inertial_from_sensor)?.inertial_from_sensor();
        } else {
            // No solution: propagate the last estimate with the gyro.
            estimate *= UnitQuaternion::from_scaled_axis(s.w * dt);
        }
        // Rate-limited PD on the estimated error; the gyro gives the rate.
        let err = (target.inverse() * estimate).scaled_axis();
        let w_cmd = (-kp / kd * err).cap_magnitude(max_rate_rad_s);
        let torque = kd * (w_cmd - w_meas);
        rows.push(Row {
            t,
            true_to_target_deg: (target.inverse() * s.q).angle().to_degrees(),
            est_to_target_deg: (target.inverse() * estimate).angle().to_degrees(),
            error_arcsec: (s.q.inverse() * estimate).angle() * ARCSEC,
            rate_deg_s: s.w.norm().to_degrees(),
            valid,
        });
        for _ in 0..10 {
            s = rk4(&s, &j, &torque, dt / 10.0);
        }
    }
    let mut csv =
        String::from("t_s,true_to_target_deg,estimated_to_target_deg,estimation_error_arcsec,rate_deg_s,valid\n");
    for r in &rows {
        csv.push_str(&format!(
            "{:.1},{:.9},{:.9},{:.6},{:.6},{}\n",
            r.t, r.true_to_target_deg, r.est_to_target_deg, r.error_arcsec, r.rate_deg_s, r.valid
        ));
    }
    std::fs::write(out.join("gnc_loop.csv"), csv)?;
    plot(&rows, &out.join("gnc_loop.png"))?;
    let last = rows.last().context("no steps")?;
    let solved = rows.iter().filter(|r| r.valid).count();
    let rms = |slewing: bool| {
        let e: Vec<f64> = rows
            .iter()
            .filter(|r| r.valid && (r.rate_deg_s > 1.0) == slewing)
            .map(|r| r.error_arcsec.powi(2))
            .collect();
        (e.iter().sum::<f64>() / e.len().max(1) as f64).sqrt()
    };
    let peak = rows.iter().map(|r| r.rate_deg_s).fold(0.0, f64::max);
    println!(
        "{steps} steps: {solved} solved, peak rate {peak:.2}°/s, estimation error RMS {:.2}\" above 1°/s and {:.2}\" below; angle to target {:.3}° -> {:.4}°; {}/gnc_loop.{{csv,png}}",
        rms(true),
        rms(false),
        rows[0].true_to_target_deg,
        last.true_to_target_deg,
        out.display()
    );
    Ok(())
}
