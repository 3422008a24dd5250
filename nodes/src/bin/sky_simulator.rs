//! `sky_simulator`: renders star-tracker frames for the commanded (or scenario) attitude and
//! publishes image, camera info, truth and `/clock` (and, with `publish_compressed`, the image as
//! PNG on `star_tracker/image/compressed`), with its health on `/diagnostics`. Configuration:
//! `SkySimulatorConfig` (docs/nodes.md).

use anyhow::Result;
use ros2_client::{Publisher, Subscription};
use sextant_core::attitude::Attitude;
use sextant_msgs::builtin_interfaces::Time;
use sextant_msgs::geometry_msgs::QuaternionStamped;
use sextant_msgs::nav_msgs::Odometry;
use sextant_msgs::rosgraph_msgs::Clock;
use sextant_msgs::sensor_msgs::{CameraInfo, CompressedImage, Image};
use sextant_msgs::sextant::SkyTruth;
use sextant_nodes::diagnostics::{self, Health, SharedHealth};
use sextant_nodes::graph;
use sextant_nodes::runtime::{
    drain_samples, init_logging, names_from_args, parse_args, publish_or_log, wall_stamp, RosNode,
};
use sextant_nodes::{config, params};
use sextant_pipeline::convert::{attitude_from_msg, compressed_from_frame, frame_from_image};
use sextant_pipeline::scenario::Trajectory;
use sextant_pipeline::sky_simulator::{ClockSource, Mode, SimFrame, SkySimulator, SkySimulatorConfig};
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

struct Outputs {
    image: Publisher<Image>,
    info: Publisher<CameraInfo>,
    truth: Publisher<SkyTruth>,
    clock: Option<Publisher<Clock>>,
    compressed: Option<Publisher<CompressedImage>>,
    health: SharedHealth,
}

impl Outputs {
    /// Publish a frame rendered in `render_ms`.
    fn publish(&self, f: SimFrame, render_ms: f64) {
        let stamp = f.image.header.stamp;
        let compressed = self.compressed.as_ref().map(|_| {
            frame_from_image(&f.image).and_then(|frame| compressed_from_frame(&frame, f.image.header.clone()))
        });
        // Truth first: the evaluator then usually has it before the star list.
        publish_or_log(&self.truth, f.truth, "truth");
        publish_or_log(&self.info, f.camera_info, "camera info");
        publish_or_log(&self.image, f.image, "image");
        match (&self.compressed, compressed) {
            (Some(p), Some(Ok(c))) => publish_or_log(p, c, "compressed image"),
            (_, Some(Err(e))) => log::warn!("compressing the frame failed: {e:#}"),
            _ => {}
        }
        if let Some(c) = &self.clock {
            publish_or_log(c, Clock { clock: stamp }, "clock");
        }
        if let Ok(mut h) = self.health.lock() {
            h.frame(render_ms, Instant::now());
        }
    }
}

/// The orbit from outside (`orbit/odometry`, with `environment.orbit.kind = "external"`).
struct OrbitInput {
    sub: Subscription<Odometry>,
    refused: u64,
    skipped: u64,
}

impl OrbitInput {
    /// Take the queued states; with an external orbit and none near `stamp`, wait up to `wait`
    /// for one. False (the frame is skipped, counted and logged) when none came.
    async fn ready(&mut self, ros: &RosNode, sim: &mut SkySimulator, stamp: Time, wait: Duration) -> bool {
        let deadline = Instant::now() + wait;
        loop {
            drain_samples(&self.sub, "orbit/odometry state", &mut self.refused, |o| sim.set_odometry(o));
            let why = match sim.orbit_ready(stamp) {
                Ok(()) => return true,
                Err(why) => why,
            };
            if Instant::now() >= deadline || !ros.shutdown.sleep(Duration::from_millis(5)).await {
                self.skipped += 1;
                if self.skipped.is_power_of_two() {
                    log::warn!("skipping the frame at {:.3} s ({} so far): {why}", stamp.as_secs_f64(), self.skipped);
                }
                return false;
            }
        }
    }
}

fn take_command(sub: &Subscription<QuaternionStamped>) -> Option<(Time, Attitude)> {
    let mut latest = None;
    for _ in 0..1000 {
        match sub.take() {
            Ok(Some((cmd, _))) => match attitude_from_msg(&cmd.quaternion) {
                Ok(a) => latest = Some((cmd.header.stamp, a)),
                Err(e) => log::warn!("ignoring /attitude/command: {e:#}"),
            },
            Ok(None) => break,
            Err(e) => log::warn!("ignoring an unreadable /attitude/command: {e:?}"),
        }
    }
    latest
}

async fn free_run(
    ros: &RosNode,
    sim: &mut SkySimulator,
    out: &Outputs,
    cmd: &Subscription<QuaternionStamped>,
    orbit: &mut OrbitInput,
) -> Result<()> {
    let cfg = sim.config().clone();
    let traj = Trajectory::new(&cfg.scenario)?;
    if cfg.wait_for_subscribers > 0 {
        let topic = ros.names.resolve(graph::IMAGE.name)?;
        let t0 = Instant::now();
        while ros.node.subscription_count(&topic) < cfg.wait_for_subscribers {
            if t0.elapsed().as_secs_f64() > cfg.wait_timeout_s {
                log::warn!(
                    "{topic}: fewer than {} subscribers after {} s; starting anyway",
                    cfg.wait_for_subscribers,
                    cfg.wait_timeout_s
                );
                break;
            }
            if !ros.shutdown.sleep(Duration::from_millis(50)).await {
                return Ok(());
            }
        }
        // Discovery of a reader precedes its readiness by a little; give it that.
        ros.shutdown.sleep(Duration::from_millis(300)).await;
    }
    let period = 1.0 / cfg.rate_hz;
    let wall0 = Instant::now();
    let mut command: Option<Attitude> = None;
    let mut late = 0u64;
    let mut k = 0u64;
    while cfg.frames == 0 || k < cfg.frames {
        if ros.shutdown.requested() {
            break;
        }
        if let Some((_, a)) = take_command(cmd) {
            if command.is_none() {
                log::info!("following /attitude/command from now on (the scenario stops)");
            }
            command = Some(a);
        }
        let t_rel = k as f64 * period;
        let stamp = Time::from_secs_f64(cfg.start_time_s + t_rel).unwrap_or_default();
        let (att, rate) = match command {
            Some(a) => (a, [0.0; 3]),
            None => traj.at(t_rel),
        };
        // Without an orbit state (external orbit) the frame is skipped; the pace holds.
        if orbit.ready(ros, sim, stamp, Duration::ZERO).await {
            let t_render = Instant::now();
            let mut frame = sim.render(stamp, &att, rate)?;
            let render_ms = t_render.elapsed().as_secs_f64() * 1e3;
            if cfg.clock == ClockSource::Wall {
                // Stamped when it leaves, so a latency measured from the stamp is the pipeline's.
                let now = wall_stamp();
                frame.image.header.stamp = now;
                frame.camera_info.header.stamp = now;
                frame.truth.header.stamp = now;
            }
            out.publish(frame, render_ms);
        }
        k += 1;
        let next = wall0 + Duration::from_secs_f64(k as f64 * period);
        let now = Instant::now();
        if now < next {
            if !ros.shutdown.sleep(next - now).await {
                break;
            }
        } else if now - next > Duration::from_secs_f64(period) {
            late += 1;
            if let Ok(mut h) = out.health.lock() {
                h.set("frames more than a period late", late);
            }
            if late.is_power_of_two() {
                log::warn!("rendering cannot keep up with {} Hz ({late} frames late so far)", cfg.rate_hz);
            }
        }
    }
    log::info!("published {k} frames ({late} more than a period late)");
    Ok(())
}

async fn lockstep(
    ros: &RosNode,
    sim: &mut SkySimulator,
    out: &Outputs,
    cmd: &Subscription<QuaternionStamped>,
    orbit: &mut OrbitInput,
) -> Result<()> {
    let frames = sim.config().frames;
    let mut prev: Option<(Time, Attitude)> = None;
    log::info!("lockstep: one frame per /attitude/command");
    while frames == 0 || sim.frames_rendered() < frames {
        let Some(r) = ros.shutdown.race(cmd.async_take()).await else { break };
        let msg = match r {
            Ok((m, _)) => m,
            Err(e) => {
                log::warn!("ignoring an unreadable /attitude/command: {e:?}");
                continue;
            }
        };
        let att = match attitude_from_msg(&msg.quaternion) {
            Ok(a) => a,
            Err(e) => {
                log::warn!("ignoring /attitude/command at {:.3} s: {e:#}", msg.header.stamp.as_secs_f64());
                continue;
            }
        };
        let stamp = msg.header.stamp;
        // The rate (for smear) from the previous command, when it is recent.
        let rate = match prev {
            Some((t, a)) => {
                let dt = (stamp.as_nanos() - t.as_nanos()) as f64 * 1e-9;
                if dt > 0.0 && dt <= 1.0 {
                    ((a.inertial_from_sensor().inverse() * att.inertial_from_sensor()).scaled_axis() / dt).into()
                } else {
                    [0.0; 3]
                }
            }
            None => [0.0; 3],
        };
        prev = Some((stamp, att));
        // A GNC loop sends the orbit state with (or just before) the command: wait a little for it.
        if !orbit.ready(ros, sim, stamp, Duration::from_secs(1)).await {
            continue;
        }
        let t_render = Instant::now();
        let frame = sim.render(stamp, &att, rate)?;
        out.publish(frame, t_render.elapsed().as_secs_f64() * 1e3);
    }
    log::info!("published {} frames", sim.frames_rendered());
    Ok(())
}

fn run() -> Result<()> {
    let args = parse_args("sky_simulator", "renders star-tracker frames for a commanded attitude")?;
    init_logging(args.ros.log_level.as_deref());
    let names = names_from_args(&args.ros, "sky_simulator")?;
    let loaded: config::Loaded<SkySimulatorConfig> = config::load_node(&args, &names.fully_qualified())?;
    if args.print_config {
        print!("{}", loaded.to_toml()?);
        return Ok(());
    }
    let options = params::options(&params::for_node(&loaded, &[])?);
    let cfg = loaded.node.clone();
    cfg.validate()?;
    Trajectory::new(&cfg.scenario)?;
    let catalog = cfg.catalog.load()?;
    log::info!("catalog: {} stars", catalog.len());
    let publish_clock = cfg.publish_clock;
    let publish_compressed = cfg.publish_compressed;
    let mode = cfg.mode;
    let mut sim = SkySimulator::new(cfg, catalog)?;
    let mut ros = RosNode::start_with(names, options, &loaded.dds)?;
    let out = Outputs {
        image: ros.publisher_on(&graph::IMAGE)?,
        info: ros.publisher_on(&graph::CAMERA_INFO)?,
        truth: ros.publisher_on(&graph::TRUTH)?,
        clock: if publish_clock { Some(ros.publisher_on(&graph::CLOCK)?) } else { None },
        compressed: if publish_compressed { Some(ros.publisher_on(&graph::IMAGE_COMPRESSED)?) } else { None },
        health: Arc::new(Mutex::new(Health::new("frames rendered", Instant::now()))),
    };
    diagnostics::spawn(&mut ros, out.health.clone())?;
    let cmd = ros.subscribe_to::<QuaternionStamped>(&graph::ATTITUDE_COMMAND)?;
    let mut orbit = OrbitInput { sub: ros.subscribe_to::<Odometry>(&graph::ODOMETRY)?, refused: 0, skipped: 0 };
    smol::block_on(async {
        match mode {
            Mode::FreeRun => free_run(&ros, &mut sim, &out, &cmd, &mut orbit).await,
            Mode::Lockstep => lockstep(&ros, &mut sim, &out, &cmd, &mut orbit).await,
        }
    })?;
    if orbit.skipped > 0 || orbit.refused > 0 {
        log::info!(
            "{} frames skipped without an orbit state, {} odometry states refused",
            orbit.skipped,
            orbit.refused
        );
    }
    // Let reliable writers deliver the last frames before the participant goes.
    std::thread::sleep(Duration::from_millis(200));
    Ok(())
}

fn main() -> ExitCode {
    sextant_nodes::runtime::exit_code("sky_simulator", run())
}
