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
//! With `--orbit` the loop flies one orbit of the sun-synchronous LEO preset (550 km, LTAN
//! 10:30, epoch 2026-03-20T12:00:00 UTC) that it propagates itself and publishes on
//! `orbit/odometry` (`nav_msgs/Odometry` in `gcrf`; the simulator and the estimator run with
//! `environment.orbit.kind = "external"`). A frame every 60 s (96 frames: 95.6 min); between
//! frames the controller runs at 10 Hz on the estimate propagated by the gyro, as an attitude
//! control system does between star-tracker updates. The spacecraft holds Orion's belt
//! (RA 83.8°, Dec −1.2°) for the first half of the orbit, where the Earth passes in front, and
//! slews to RA 25°, Dec 0° (25° from the equinox Sun) for the second, inside the Sun's
//! exclusion cone: the estimator answers `valid = false` with the reason, the loop flies on
//! the gyro. Writes `DIR/gnc_orbit.csv` (per frame: the target, the truth's and the estimate's
//! angles, validity and the estimator's reason) and `DIR/gnc_orbit.png`.
//!
//! ```text
//! launch-scripts/gnc-loop [--isolated] [--steps N] [--gyro] [--orbit] [--out DIR]
//! ```
//! (starts the nodes, then this program: `gnc_loop --steps N [--gyro] [--orbit] --out DIR`). Writes
//! `DIR/gnc_loop.csv` and `DIR/gnc_loop.png` (angle to target, true and estimated; body rate;
//! estimation error).

use anyhow::{bail, Context, Result};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use plotters::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use ros2_client::NodeOptions;
use sextant_core::attitude::Attitude;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::QuaternionStamped;
use sextant_msgs::nav_msgs::Odometry;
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
    // The reports' embedded font (plotters draws no text without one).
    sextant_report::register_font();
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
    let (mut steps, mut out, mut publish_gyro, mut orbit) = (None, PathBuf::from("runs/gnc_loop"), false, false);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => steps = Some(args.next().context("--steps N")?.parse::<u32>().context("--steps")?),
            "--out" => out = PathBuf::from(args.next().context("--out DIR")?),
            "--gyro" => publish_gyro = true,
            "--orbit" => orbit = true,
            other => bail!("unknown argument {other} (--steps N, --gyro, --orbit, --out DIR)"),
        }
    }
    let steps = steps.unwrap_or(if orbit { ORBIT_FRAMES } else { 300 });
    std::fs::create_dir_all(&out)?;
    let mut ros = RosNode::start(Names::new("/", "gnc_loop", vec![])?, NodeOptions::new())?;
    let command = ros.publisher_on::<QuaternionStamped>(&graph::ATTITUDE_COMMAND)?;
    let imu = ros.publisher_on::<Imu>(&graph::IMU)?;
    let attitude = ros.subscribe_to::<AttitudeSolution>(&graph::ATTITUDE)?;
    let odometry = if orbit { Some(ros.publisher_on::<Odometry>(&graph::ODOMETRY)?) } else { None };
    // Wait for the simulator's command reader (with --orbit, the simulator's and the estimator's
    // odometry readers too), then a moment for the rest of the graph.
    let t0 = Instant::now();
    while ros.node.subscription_count("/attitude/command") == 0
        || (orbit && ros.node.subscription_count("/orbit/odometry") < 2)
    {
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("no sky simulator (lockstep) on /attitude/command (or no simulator and estimator on /orbit/odometry with --orbit) after 20 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    if let Some(odometry) = odometry {
        return run_orbit(&odometry, &command, &imu, &attitude, steps, publish_gyro, &out);
    }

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
            imu.publish(gyro_sample(stamp, &w_meas)).map_err(|e| anyhow::anyhow!("publishing the gyro: {e}"))?;
        }
        command.publish(command_msg(stamp, s.q)).map_err(|e| anyhow::anyhow!("publishing the command: {e}"))?;
        let sol = answer_for(&attitude, stamp)?;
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

/// What the estimator said of one `--orbit` frame, for the plot.
#[derive(Clone, Copy, PartialEq)]
enum Status {
    Solved,
    Earth,
    Sun,
    /// Too few stars or no identification (the Earth's disc or the glare took them).
    NoStars,
}

impl Status {
    fn of(sol: &AttitudeSolution) -> Status {
        match () {
            _ if sol.valid => Status::Solved,
            _ if sol.invalid_reason.contains("Earth") => Status::Earth,
            _ if sol.invalid_reason.contains("Sun") => Status::Sun,
            _ => Status::NoStars,
        }
    }
}

/// `--orbit`'s plot: the pointing error (truth to target) and Sextant's estimation error over
/// the orbit, and a strip of what the estimator answered per frame.
fn plot_orbit(rows: &[(Row, Status)], path: &std::path::Path) -> Result<()> {
    sextant_report::register_font();
    let root = BitMapBackend::new(path, (1000, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(480);
    let t_max = rows.last().map(|r| r.0.t / 60.0).unwrap_or(1.0) + 1.0;
    let e_max = rows.iter().map(|(r, _)| (r.true_to_target_deg * 3600.0).max(r.error_arcsec)).fold(1.0, f64::max) * 1.1;
    let mut c = ChartBuilder::on(&top)
        .caption("One LEO orbit: pointing and estimation", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, 0.0..e_max)?;
    c.configure_mesh().x_desc("time, min").y_desc("arcsec").draw()?;
    let light_blue = RGBColor(120, 160, 255);
    c.draw_series(LineSeries::new(
        rows.iter().map(|(r, _)| (r.t / 60.0, r.true_to_target_deg * 3600.0)),
        light_blue.stroke_width(3),
    ))?
    .label("pointing error (truth to target; the gyro carries the estimate while blind)")
    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], light_blue.stroke_width(3)));
    c.draw_series(
        rows.iter().filter(|(r, _)| r.valid).map(|(r, _)| Circle::new((r.t / 60.0, r.error_arcsec), 3, RED.filled())),
    )?
    .label("Sextant's estimation error (solved frames)")
    .legend(|(x, y)| Circle::new((x + 10, y), 3, RED.filled()));
    c.configure_series_labels().border_style(BLACK).background_style(WHITE).draw()?;
    let mut s = ChartBuilder::on(&bottom)
        .caption("What the estimator answered", ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_max, 0.0..4.0)?;
    s.configure_mesh().x_desc("time, min").disable_y_mesh().y_labels(0).draw()?;
    let colour = |st: Status| match st {
        Status::Solved => RGBColor(40, 160, 60),
        Status::Earth => RGBColor(60, 90, 200),
        Status::Sun => RGBColor(230, 160, 0),
        Status::NoStars => RGBColor(150, 150, 150),
    };
    for (name, st, lane) in [
        ("solved", Status::Solved, 3.0),
        ("refused: Earth's cone", Status::Earth, 2.0),
        ("refused: Sun's cone", Status::Sun, 1.0),
        ("too few stars (Earth's disc, glare)", Status::NoStars, 0.0),
    ] {
        let c = colour(st);
        s.draw_series(
            rows.iter()
                .filter(|(_, x)| *x == st)
                .map(|(r, _)| Rectangle::new([(r.t / 60.0, lane + 0.15), (r.t / 60.0 + 1.0, lane + 0.85)], c.filled())),
        )?
        .label(name)
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
    }
    s.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Frames of one orbit of the preset (95.6 min at 60 s).
const ORBIT_FRAMES: u32 = 96;
/// Seconds between star-tracker frames in `--orbit`.
const ORBIT_FRAME_INTERVAL_S: f64 = 60.0;
/// The control step between frames, s.
const CONTROL_STEP_S: f64 = 0.1;

/// The gyro's sample at `stamp` (`sensor_msgs/Imu` in `base_link`, the rate's covariance for
/// 1e-5 rad/s of noise, orientation and acceleration marked unknown).
fn gyro_sample(stamp: Time, w_meas: &Vector3<f64>) -> Imu {
    Imu {
        header: Header { stamp, frame_id: "base_link".into() },
        angular_velocity: sextant_msgs::geometry_msgs::Vector3 { x: w_meas.x, y: w_meas.y, z: w_meas.z },
        angular_velocity_covariance: [1e-10, 0.0, 0.0, 0.0, 1e-10, 0.0, 0.0, 0.0, 1e-10],
        orientation_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        linear_acceleration_covariance: [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ..Default::default()
    }
}

/// The command to the lockstep simulator: the true attitude at `stamp`.
fn command_msg(stamp: Time, q: UnitQuaternion<f64>) -> QuaternionStamped {
    QuaternionStamped {
        header: Header { stamp, frame_id: "icrf".into() },
        quaternion: msg_from_attitude(&Attitude::from_unit_quaternion(q)),
    }
}

/// Wait for Sextant's attitude with `stamp` (older ones are skipped).
fn answer_for(attitude: &ros2_client::Subscription<AttitudeSolution>, stamp: Time) -> Result<AttitudeSolution> {
    let waited = Instant::now();
    while waited.elapsed() < Duration::from_secs(10) {
        match attitude.take() {
            Ok(Some((a, _))) if a.header.stamp == stamp => return Ok(a),
            Ok(Some(_)) => {}
            Ok(None) => std::thread::sleep(Duration::from_micros(200)),
            Err(e) => bail!("reading the attitude: {e:?}"),
        }
    }
    bail!("no attitude for t = {:.1} s within 10 s (is the graph running?)", stamp.as_secs_f64())
}

/// `--orbit` (module documentation).
fn run_orbit(
    odometry: &ros2_client::Publisher<Odometry>,
    command: &ros2_client::Publisher<QuaternionStamped>,
    imu: &ros2_client::Publisher<Imu>,
    attitude: &ros2_client::Subscription<AttitudeSolution>,
    frames: u32,
    publish_gyro: bool,
    out: &std::path::Path,
) -> Result<()> {
    use sextant_core::world::time::{parse_utc, ScenarioClock};
    use sextant_pipeline::odometry::odometry_from_state;
    // The orbit, propagated here: the simulator's and the estimator's preset, given to them as
    // odometry (they run with an external orbit).
    let epoch = parse_utc("2026-03-20T12:00:00")?;
    let clock = ScenarioClock::new(epoch);
    let orbit = sextant_core::world::orbit::sun_synchronous(epoch, 550.0, 10.5)?;
    let j = Matrix3::from_diagonal(&Vector3::new(10.0, 12.0, 8.0));
    let (kp, kd) = (20.0, 20.0);
    let max_rate_rad_s = 2f64.to_radians();
    let targets = [
        ("orion", Attitude::from_ra_dec_roll_deg(83.8, -1.2, 0.0)?.inertial_from_sensor()),
        ("near_sun", Attitude::from_ra_dec_roll_deg(25.0, 0.0, 0.0)?.inertial_from_sensor()),
    ];
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let gyro = Normal::new(0.0, 1e-5).context("gyro noise")?;
    let mut s = State { q: targets[0].1, w: Vector3::zeros() };
    let mut estimate = s.q;
    let mut csv = String::from(
        "t_s,target,true_to_target_deg,estimated_to_target_deg,estimation_error_arcsec,rate_deg_s,valid,invalid_reason\n",
    );
    let mut rows = Vec::new();
    let (mut wrong, mut refused_sun, mut refused_earth) = (0u32, 0u32, 0u32);
    for k in 0..frames {
        let t = f64::from(k) * ORBIT_FRAME_INTERVAL_S;
        let stamp = Time::from_secs_f64(t).context("time")?;
        let (target_name, target) = targets[usize::from(k >= frames / 2)];
        let w_meas = s.w + Vector3::from_fn(|_, _| gyro.sample(&mut rng));
        let state = orbit.state(clock.at(t));
        odometry.publish(odometry_from_state(stamp, &state, "gcrf")).map_err(|e| anyhow::anyhow!("odometry: {e}"))?;
        if publish_gyro {
            imu.publish(gyro_sample(stamp, &w_meas)).map_err(|e| anyhow::anyhow!("publishing the gyro: {e}"))?;
        }
        command.publish(command_msg(stamp, s.q)).map_err(|e| anyhow::anyhow!("publishing the command: {e}"))?;
        let sol = answer_for(attitude, stamp)?;
        let error_arcsec = if sol.valid {
            let e = attitude_from_msg(&sol.inertial_from_sensor)?.inertial_from_sensor();
            let err = (s.q.inverse() * e).angle() * ARCSEC;
            if err > 60.0 {
                wrong += 1;
            }
            estimate = e;
            err
        } else {
            refused_sun += u32::from(sol.invalid_reason.contains("Sun"));
            refused_earth += u32::from(sol.invalid_reason.contains("Earth"));
            (s.q.inverse() * estimate).angle() * ARCSEC
        };
        let row = Row {
            t,
            true_to_target_deg: (target.inverse() * s.q).angle().to_degrees(),
            est_to_target_deg: (target.inverse() * estimate).angle().to_degrees(),
            error_arcsec,
            rate_deg_s: s.w.norm().to_degrees(),
            valid: sol.valid,
        };
        csv.push_str(&format!(
            "{:.1},{target_name},{:.9},{:.9},{:.6},{:.6},{},\"{}\"\n",
            row.t,
            row.true_to_target_deg,
            row.est_to_target_deg,
            row.error_arcsec,
            row.rate_deg_s,
            row.valid,
            sol.invalid_reason.replace('"', "'")
        ));
        rows.push((row, Status::of(&sol)));
        // Between frames: the controller at 10 Hz on the estimate carried by the gyro.
        let next_target = targets[usize::from(k + 1 >= frames / 2)].1;
        let steps = (ORBIT_FRAME_INTERVAL_S / CONTROL_STEP_S).round() as u32;
        for _ in 0..steps {
            let w_meas = s.w + Vector3::from_fn(|_, _| gyro.sample(&mut rng));
            let err = (next_target.inverse() * estimate).scaled_axis();
            let w_cmd = (-kp / kd * err).cap_magnitude(max_rate_rad_s);
            let torque = kd * (w_cmd - w_meas);
            for _ in 0..10 {
                s = rk4(&s, &j, &torque, CONTROL_STEP_S / 10.0);
            }
            estimate *= UnitQuaternion::from_scaled_axis(w_meas * CONTROL_STEP_S);
        }
    }
    std::fs::write(out.join("gnc_orbit.csv"), csv)?;
    plot_orbit(&rows, &out.join("gnc_orbit.png"))?;
    let solved: Vec<&Row> = rows.iter().map(|(r, _)| r).filter(|r| r.valid).collect();
    let rms = (solved.iter().map(|r| r.error_arcsec.powi(2)).sum::<f64>() / solved.len().max(1) as f64).sqrt();
    println!(
        "one orbit, {frames} frames: {} solved (estimation error RMS {rms:.2}\"), {refused_earth} refused for the Earth, {refused_sun} for the Sun, {wrong} wrong; {}/gnc_orbit.{{csv,png}}",
        solved.len(),
        out.display()
    );
    Ok(())
}
