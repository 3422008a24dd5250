//! The node graph as separate processes on DDS, inside a private network namespace (each test
//! re-runs itself through launch-scripts/isolated when it is not already in one), each test on its
//! own ROS_DOMAIN_ID.

#![allow(clippy::unwrap_used)] // test helpers outside #[test] functions

use sextant_msgs::sextant::{AttitudeError, AttitudeSolution, CentroidError, SkyTruth, StarObservations};
use sextant_nodes::graph::QosClass;
use sextant_testkit::*;
use std::time::Duration;

/// χ²(3) 99.9 % quantile: a per-frame NEES above it is a 1-in-1000 event for honest covariances.
const CHI2_3_999: f64 = 16.27;

fn chain(domain: u16, dir: &std::path::Path, ns: Option<&str>, algorithm: &str) -> Vec<NodeProcess> {
    // Every frame, in order: these tests count frames, and a stall of the (shared, two-core)
    // machine must not make a centroider skip to the newest one as it does live.
    let mut base = strings(&["--ros-args", "-p", &format!("algorithm:={algorithm}"), "-p", "when_behind:=process_all"]);
    let mut common = strings(&["--ros-args"]);
    if let Some(ns) = ns {
        for v in [&mut base, &mut common] {
            v.extend(strings(&[
                "-r",
                &format!("__ns:={ns}"),
                "-r",
                "star_tracker/image:=/star_tracker/image",
                "-r",
                "star_tracker/camera_info:=/star_tracker/camera_info",
                "-r",
                "star_tracker/truth:=/star_tracker/truth",
            ]));
        }
    }
    let tag = ns.map(|n| n.replace('/', "_")).unwrap_or_default();
    vec![
        NodeProcess::start("centroider", &format!("centroider{tag}"), &base, domain, dir),
        NodeProcess::start("attitude_estimator", &format!("attitude_estimator{tag}"), &common, domain, dir),
        NodeProcess::start("evaluator", &format!("evaluator{tag}"), &common, domain, dir),
    ]
}

fn simulator(domain: u16, dir: &std::path::Path, frames: u32, subscribers: usize, extra: &[&str]) -> NodeProcess {
    simulator_wrapped(&[], domain, dir, frames, subscribers, extra)
}

fn simulator_wrapped(
    wrapper: &[&str],
    domain: u16,
    dir: &std::path::Path,
    frames: u32,
    subscribers: usize,
    extra: &[&str],
) -> NodeProcess {
    let mut args = strings(&[
        "--ros-args",
        "-p",
        &format!("frames:={frames}"),
        "-p",
        "rate_hz:=10",
        "-p",
        &format!("wait_for_subscribers:={subscribers}"),
    ]);
    args.extend(strings(extra));
    NodeProcess::start_wrapped(wrapper, "sky_simulator", "sky_simulator", &args, domain, dir)
}

#[test]
fn slew_attitudes_agree_with_truth_within_their_covariance() {
    let _one_graph_at_a_time = serial();
    if !isolated("slew_attitudes_agree_with_truth_within_their_covariance") {
        return;
    }
    let domain = 11;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("slew_test", domain);
    let att_sub = me.subscription::<AttitudeSolution>("/star_tracker/attitude", QosClass::Results.profile()).unwrap();
    let err_sub =
        me.subscription::<AttitudeError>("/star_tracker/attitude_error", QosClass::Results.profile()).unwrap();
    let truth_sub = me.subscription::<SkyTruth>("/star_tracker/truth", QosClass::Results.profile()).unwrap();
    let mut nodes = chain(domain, dir.path(), None, "gauss_fit");
    // Image readers: the centroider and (to be sure the chain is up) wait for it.
    nodes.push(simulator(domain, dir.path(), 40, 1, &[]));
    let (mut atts, mut errs, mut truths) = (Vec::new(), Vec::new(), Vec::new());
    let done = wait_until(Duration::from_secs(60), || {
        drain(&att_sub, &mut atts);
        drain(&err_sub, &mut errs);
        drain(&truth_sub, &mut truths);
        errs.len() >= 40
    });
    let logs = logs(&nodes);
    assert!(done, "{} attitudes, {} errors of 40 frames\n{logs}", atts.len(), errs.len());
    for n in &mut nodes {
        assert!(n.stop(), "{} did not exit cleanly\n{}", n.name, n.log_text());
    }
    assert_eq!(truths.len(), 40);
    assert_eq!(atts.len(), 40, "one attitude per frame");
    // Stamps 0.0, 0.1, ... 3.9 s, in order: no frame lost on the way.
    for (k, e) in errs.iter().enumerate() {
        assert_eq!(e.header.stamp.as_nanos(), k as i64 * 100_000_000, "frame {k}");
        assert!(e.valid, "frame {k} unsolved");
        assert!(!e.wrong_identification, "frame {k}");
        assert!(
            e.nees < CHI2_3_999,
            "frame {k}: NEES {} ({:.2}\", roll {:.2}\")",
            e.nees,
            e.cross_boresight_arcsec,
            e.roll_arcsec
        );
    }
    // Mean NEES of 40 frames: 3 ± sqrt(6/40) = ± 0.39 for honest covariances; allow 4 SE, plus
    // the 8 % the centroid covariances are known to be optimistic by (docs/nodes.md).
    let mean = errs.iter().map(|e| e.nees).sum::<f64>() / 40.0;
    assert!(mean < 3.0 * 1.08 + 4.0 * (6.0f64 / 40.0).sqrt(), "mean NEES {mean}");
    assert!(mean > 3.0 - 4.0 * (6.0f64 / 40.0).sqrt(), "mean NEES {mean}: covariances too pessimistic");
    assert_eq!(atts[0].mode, AttitudeSolution::MODE_LOST_IN_SPACE);
    assert!(atts[1..].iter().all(|a| a.mode == AttitudeSolution::MODE_TRACKING));
}

#[test]
fn algorithm_switch_through_the_parameter_service_loses_no_frame() {
    let _one_graph_at_a_time = serial();
    if !isolated("algorithm_switch_through_the_parameter_service_loses_no_frame") {
        return;
    }
    let domain = 12;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("switch_test", domain);
    let stars_sub = me.subscription::<StarObservations>("/star_tracker/stars", QosClass::Results.profile()).unwrap();
    let mut nodes = chain(domain, dir.path(), None, "gauss_fit");
    // 150 frames (15 s): room for a parameter call made again after a lost answer.
    nodes.push(simulator(domain, dir.path(), 150, 1, &[]));
    let mut lists = Vec::new();
    let ok = wait_until(Duration::from_secs(30), || {
        drain(&stars_sub, &mut lists);
        lists.len() >= 10
    });
    assert!(ok, "no star lists\n{}", logs(&nodes));
    // Refused: an unknown name, with the valid ones listed.
    let param = env!("CARGO_BIN_EXE_sextant_param");
    // One DDS participant per call: discovery of the service and of the reply path starts anew
    // each time. About 1 call in 20 here got no answer within its 10 s (exit status 3, "no
    // answer"; rustdds 0.15 service discovery); such a call is made again, at most three times,
    // and every answer that does come is checked.
    // The star lists keep coming while a call runs: they are drained meanwhile (the reader's
    // queue is bounded), so a slow call cannot lose lists.
    let mut run = |args: &[&str]| {
        let mut out = None;
        for _ in 0..3 {
            let child = std::process::Command::new(param)
                .args(args)
                .env("ROS_DOMAIN_ID", domain.to_string())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            let pid = child.id();
            let waiter = std::thread::spawn(move || child.wait_with_output().unwrap());
            while !waiter.is_finished() {
                drain(&stars_sub, &mut lists);
                std::thread::sleep(Duration::from_millis(10));
            }
            let o = waiter.join().unwrap_or_else(|_| panic!("sextant_param {pid}"));
            let no_answer = o.status.code() == Some(3);
            out = Some(o);
            if !no_answer {
                break;
            }
        }
        out.unwrap()
    };
    let bad = run(&["/centroider", "set", "algorithm", "nope"]);
    let text = String::from_utf8_lossy(&bad.stdout);
    assert!(
        !bad.status.success() && text.contains("unknown algorithm 'nope'") && text.contains("iwcog"),
        "{:?}: {text}{}\n{}",
        bad.status,
        String::from_utf8_lossy(&bad.stderr),
        logs(&nodes)
    );
    let good = run(&["/centroider", "set", "algorithm", "iwcog"]);
    assert!(
        good.status.success(),
        "{}{}",
        String::from_utf8_lossy(&good.stdout),
        String::from_utf8_lossy(&good.stderr)
    );
    let get = run(&["/centroider", "get", "algorithm"]);
    assert!(
        String::from_utf8_lossy(&get.stdout).contains("iwcog"),
        "{:?}: {}{}",
        get.status,
        String::from_utf8_lossy(&get.stdout),
        String::from_utf8_lossy(&get.stderr)
    );
    // A read-only setting: described, and a change refused with the reason.
    let described = run(&["/centroider", "describe", "detection.detect_k_sigma"]);
    let text = String::from_utf8_lossy(&described.stdout);
    assert!(described.status.success(), "{text}{}", String::from_utf8_lossy(&described.stderr));
    assert!(
        text.contains("Type: double") && text.contains("Read only: true") && text.contains("Description: "),
        "{text}"
    );
    let refused = run(&["/centroider", "set", "detection.detect_k_sigma", "4.0"]);
    let text = String::from_utf8_lossy(&refused.stdout);
    assert!(!refused.status.success() && text.contains("read-only"), "{text}");
    let done = wait_until(Duration::from_secs(30), || {
        drain(&stars_sub, &mut lists);
        lists.len() >= 150
    });
    assert!(done, "{} of 150 star lists\n{}", lists.len(), logs(&nodes));
    let stamps: Vec<i64> = lists.iter().map(|l| l.header.stamp.as_nanos()).collect();
    assert_eq!(stamps, (0..150).map(|k| k * 100_000_000).collect::<Vec<_>>(), "every frame, in order");
    let first_new = lists.iter().position(|l| l.algorithm == "iwcog").expect("switch took effect");
    assert!(lists[..first_new].iter().all(|l| l.algorithm == "gauss_fit"));
    assert!(lists[first_new..].iter().all(|l| l.algorithm == "iwcog"), "the switch sticks");
    let log = nodes[0].log_text();
    assert!(log.contains("algorithm gauss_fit -> iwcog"), "{log}");
}

#[test]
fn a_starved_centroider_skips_to_the_newest_frame_and_counts_every_frame_it_missed() {
    let _one_graph_at_a_time = serial();
    if !isolated("a_starved_centroider_skips_to_the_newest_frame_and_counts_every_frame_it_missed") {
        return;
    }
    let domain = 17;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("overload_test", domain);
    let stars_sub = me.subscription::<StarObservations>("/star_tracker/stars", QosClass::Results.profile()).unwrap();
    // The live default (skip to the newest frame when behind) on CPU 0, the simulator on another.
    let other_cpu = cpu_beside_cpu0();
    let cen = NodeProcess::start_wrapped(
        &["taskset", "-c", "0"],
        "centroider",
        "centroider",
        &strings(&["--ros-args"]),
        domain,
        dir.path(),
    );
    let sim = simulator_wrapped(&["taskset", "-c", &other_cpu], domain, dir.path(), 60, 1, &[]);
    let mut lists = Vec::new();
    let ok = wait_until(Duration::from_secs(30), || {
        drain(&stars_sub, &mut lists);
        lists.len() >= 5
    });
    assert!(ok, "no star lists\n{}", logs(&[cen, sim]));
    // CPU 0 starved for 2 s (20 frame periods, more than the image QoS depth of 4).
    let stall_from = lists.last().unwrap().header.stamp.as_nanos();
    starve_cpu0(2);
    let stall_to = stall_from + 2_500_000_000;
    // Until the last frame, or two quiet seconds after the simulator has finished.
    let mut sim = sim;
    let (mut count, mut quiet) = (0, std::time::Instant::now());
    let last_stamp_ns = 59 * 100_000_000;
    wait_until(Duration::from_secs(40), || {
        drain(&stars_sub, &mut lists);
        if lists.len() != count {
            (count, quiet) = (lists.len(), std::time::Instant::now());
        }
        let sim_done = matches!(sim.child.try_wait(), Ok(Some(_)));
        lists.last().is_some_and(|l| l.header.stamp.as_nanos() == last_stamp_ns)
            || (sim_done && quiet.elapsed() > Duration::from_secs(2))
    });
    let nodes = [cen, sim];
    let stamps: Vec<i64> = lists.iter().map(|l| l.header.stamp.as_nanos()).collect();
    assert!(stamps.windows(2).all(|w| w[0] < w[1]), "in order: {stamps:?}");
    // It recovers: frames after the stall are processed again.
    let after = stamps.iter().filter(|&&t| t > stall_to).count();
    assert!(after >= 10, "only {after} star lists after the stall: {stamps:?}\n{}", logs(&nodes));
    // Every frame up to the last one processed is accounted for: processed, or counted as
    // skipped or lost (a loss after the last frame received shows in no sequence gap).
    let last = lists.last().unwrap();
    eprintln!("{} star lists ({after} after the stall), {} frames missed", lists.len(), last.frames_dropped);
    let frames_up_to_last = (last.header.stamp.as_nanos() / 100_000_000 + 1) as u64;
    assert_eq!(lists.len() as u64 + last.frames_dropped, frames_up_to_last, "{stamps:?}\n{}", logs(&nodes));
    assert!(last.frames_dropped >= 5, "2 s without CPU at 10 Hz misses frames: {}", last.frames_dropped);
    let log = nodes[0].log_text();
    assert!(log.contains("behind:"), "{log}");
}

#[test]
fn a_node_stopped_and_continued_exits_with_the_reason_instead_of_going_deaf() {
    let _one_graph_at_a_time = serial();
    if !isolated("a_node_stopped_and_continued_exits_with_the_reason_instead_of_going_deaf") {
        return;
    }
    let domain = 18;
    let dir = tempfile::tempdir().unwrap();
    // First SIGTERM, for contrast: a clean stop, exit 0.
    let mut cen = NodeProcess::start("centroider", "centroider_term", &strings(&["--ros-args"]), domain, dir.path());
    assert!(wait_until(Duration::from_secs(20), || cen.log_text().contains("up on DDS domain")));
    cen.signal("TERM");
    assert!(wait_until(Duration::from_secs(10), || matches!(cen.child.try_wait(), Ok(Some(_)))));
    let log = cen.log_text();
    assert_eq!(cen.child.try_wait().unwrap().and_then(|s| s.code()), Some(0), "{log}");
    assert!(log.contains("signal received: shutting down") && log.contains("frames centroided"), "{log}");
    let mut cen = NodeProcess::start("centroider", "centroider", &strings(&["--ros-args"]), domain, dir.path());
    assert!(wait_until(Duration::from_secs(20), || cen.log_text().contains("up on DDS domain")));
    std::thread::sleep(Duration::from_millis(300));
    // Ctrl-Z then fg: Linux returns EINTR from the event loops' epoll_wait, and rustdds ends them.
    // A thread that was not in epoll_wait at that instant is not interrupted: try a few times.
    let mut status = None;
    for _ in 0..5 {
        cen.signal("STOP");
        std::thread::sleep(Duration::from_millis(200));
        cen.signal("CONT");
        if wait_until(Duration::from_secs(3), || matches!(cen.child.try_wait(), Ok(Some(_)))) {
            status = cen.child.try_wait().unwrap();
            break;
        }
    }
    let log = cen.log_text();
    let status = status.unwrap_or_else(|| panic!("still running after 5 stops\n{log}"));
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("centroider: error: a DDS event loop stopped") && log.contains("restart it"), "{log}");
}

#[test]
fn side_by_side_chains_give_one_error_stream_per_algorithm() {
    let _one_graph_at_a_time = serial();
    if !isolated("side_by_side_chains_give_one_error_stream_per_algorithm") {
        return;
    }
    let domain = 13;
    let dir = tempfile::tempdir().unwrap();
    let algorithms = ["cog", "iwc", "gauss_fit"];
    let mut me = listener("side_by_side_test", domain);
    let mut subs = Vec::new();
    for a in algorithms {
        let att = me
            .subscription::<AttitudeError>(
                &format!("/alg/{a}/star_tracker/attitude_error"),
                QosClass::Results.profile(),
            )
            .unwrap();
        let cen = me
            .subscription::<CentroidError>(
                &format!("/alg/{a}/star_tracker/centroid_error"),
                QosClass::Results.profile(),
            )
            .unwrap();
        subs.push((a, att, cen, Vec::new(), Vec::new()));
    }
    let mut nodes = Vec::new();
    for a in algorithms {
        nodes.extend(chain(domain, dir.path(), Some(&format!("/alg/{a}")), a));
    }
    // Twenty frames take 2 s; under load a chain's endpoints can take longer than that to be
    // discovered, and a volatile topic loses what was sent before. So the simulator starts
    // once every chain's readers and writers are seen (estimator and evaluator reading the star
    // list, evaluator and centroider the attitude, the evaluator's two outputs, three truth
    // readers), then one more second for the matching that follows discovery.
    let ready = wait_until(Duration::from_secs(60), || {
        algorithms.iter().all(|a| {
            let n = &me.node;
            n.subscription_count(&format!("/alg/{a}/star_tracker/stars")) >= 2
                && n.subscription_count(&format!("/alg/{a}/star_tracker/attitude")) >= 2
                && n.publisher_count(&format!("/alg/{a}/star_tracker/attitude_error")) >= 1
                && n.publisher_count(&format!("/alg/{a}/star_tracker/centroid_error")) >= 1
        }) && me.node.subscription_count("/star_tracker/truth") >= algorithms.len()
    });
    assert!(ready, "the chains' endpoints were not all discovered in 60 s\n{}", logs(&nodes));
    std::thread::sleep(Duration::from_secs(1));
    nodes.push(simulator(domain, dir.path(), 20, algorithms.len(), &[]));
    let done = wait_until(Duration::from_secs(60), || {
        for (_, att, cen, atts, cens) in subs.iter_mut() {
            drain(att, atts);
            drain(cen, cens);
        }
        subs.iter().all(|s| s.3.len() >= 20 && s.4.len() >= 20)
    });
    let counts: Vec<_> = subs.iter().map(|s| (s.0, s.3.len(), s.4.len())).collect();
    assert!(done, "{counts:?}\n{}", logs(&nodes));
    for (a, _, _, atts, cens) in &subs {
        assert!(atts.iter().all(|e| e.algorithm == *a && e.valid), "{a}");
        assert!(cens.iter().all(|e| e.algorithm == *a && e.stars_matched > 20), "{a}");
    }
    // The chains really differ: plain CoG over the whole window is the least accurate of the three.
    let rms = |cens: &Vec<CentroidError>| {
        (cens.iter().map(|c| c.rms_error_px.powi(2)).sum::<f64>() / cens.len() as f64).sqrt()
    };
    let (cog, fit) = (rms(&subs[0].4), rms(&subs[2].4));
    assert!(cog > fit, "cog {cog} px vs gauss_fit {fit} px");
}

#[test]
fn bad_messages_are_logged_and_skipped_and_lockstep_follows_commands() {
    use sextant_msgs::builtin_interfaces::Time;
    use sextant_msgs::geometry_msgs::{Quaternion, QuaternionStamped};
    use sextant_msgs::sensor_msgs::Image;
    use sextant_msgs::std_msgs::Header;
    let _one_graph_at_a_time = serial();
    if !isolated("bad_messages_are_logged_and_skipped_and_lockstep_follows_commands") {
        return;
    }
    let domain = 14;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("bad_input_test", domain);
    let images = me.publisher::<Image>("/star_tracker/image", QosClass::Image.profile()).unwrap();
    let commands = me.publisher::<QuaternionStamped>("/attitude/command", QosClass::Results.profile()).unwrap();
    let stars_sub = me.subscription::<StarObservations>("/star_tracker/stars", QosClass::Results.profile()).unwrap();
    let truth_sub = me.subscription::<SkyTruth>("/star_tracker/truth", QosClass::Results.profile()).unwrap();
    let mut nodes = chain(domain, dir.path(), None, "gauss_fit");
    nodes.push(NodeProcess::start(
        "sky_simulator",
        "sky_simulator",
        &strings(&["--ros-args", "-p", "mode:=lockstep"]),
        domain,
        dir.path(),
    ));
    // Wait until every reader of ours is matched (the centroider's image reader, the simulator's
    // command reader).
    let img_topic = "/star_tracker/image";
    assert!(wait_until(Duration::from_secs(20), || me.node.subscription_count(img_topic) >= 1
        && me.node.subscription_count("/attitude/command") >= 1));
    std::thread::sleep(Duration::from_millis(500));
    let stamp = |s: i32| Header { stamp: Time { sec: s, nanosec: 0 }, frame_id: "star_tracker".into() };
    let good = Image {
        header: stamp(0),
        height: 1024,
        width: 1024,
        encoding: "mono16".into(),
        is_bigendian: 0,
        step: 2048,
        data: vec![0; 2048 * 1024],
    };
    let bad = [
        Image { encoding: "rgb8".into(), header: stamp(1), ..good.clone() },
        Image { data: vec![0; 100], header: stamp(2), ..good.clone() },
        Image { width: 0, height: 0, step: 0, data: vec![], header: stamp(3), ..good.clone() },
        Image { width: 512, step: 1024, data: vec![0; 1024 * 1024], header: stamp(4), ..good.clone() },
    ];
    for b in bad {
        images.publish(b).unwrap();
        std::thread::sleep(Duration::from_millis(150));
    }
    // An empty (all-zero) frame is valid: a star list with no stars.
    images.publish(Image { header: stamp(5), ..good.clone() }).unwrap();
    let nan = QuaternionStamped { header: stamp(6), quaternion: Quaternion { x: f64::NAN, y: 0.0, z: 0.0, w: 1.0 } };
    commands.publish(nan).unwrap();
    let zero = QuaternionStamped { header: stamp(7), quaternion: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 } };
    commands.publish(zero).unwrap();
    let q = sextant_core::attitude::Attitude::from_ra_dec_roll_deg(200.0, -60.0, 0.0).unwrap().to_xyzw();
    commands.publish(QuaternionStamped { header: stamp(8), quaternion: Quaternion::from(q) }).unwrap();
    let (mut lists, mut truths) = (Vec::new(), Vec::new());
    let ok = wait_until(Duration::from_secs(20), || {
        drain(&stars_sub, &mut lists);
        drain(&truth_sub, &mut truths);
        lists.iter().any(|l| l.header.stamp.sec == 8)
    });
    let logs_text = logs(&nodes);
    assert!(ok, "no star list for the lockstep frame\n{logs_text}");
    // Only the empty frame (5) and the rendered one (8) made it through.
    let stamps: Vec<i32> = lists.iter().map(|l| l.header.stamp.sec).collect();
    assert_eq!(stamps, vec![5, 8], "{logs_text}");
    assert!(lists[0].stars.is_empty());
    assert!(lists[1].stars.len() > 20);
    assert_eq!(truths.len(), 1, "one frame per valid command");
    assert_eq!(truths[0].header.stamp.sec, 8, "stamped with the command's time");
    let cen = nodes[0].log_text();
    for expected in [
        "'rgb8' is not supported",
        "expected step 2048 x height 1024",
        "empty image",
        "image is 512x1024, the camera 1024x1024",
    ] {
        assert!(cen.contains(expected), "centroider log lacks {expected:?}\n{cen}");
    }
    let sim = nodes[3].log_text();
    assert!(sim.contains("is not finite") && sim.contains("has norm 0"), "{sim}");
    for n in &mut nodes {
        assert!(n.stop(), "{} did not survive the bad input\n{}", n.name, n.log_text());
    }
}

/// Runs examples/gnc_loop.rs (built by `cargo build --all-targets`, as launch-scripts/test does)
/// with `extra` arguments against a lockstep graph on `domain`; returns its CSV and the nodes'
/// logs (after they stopped, so their closing lines are in).
fn gnc_loop(domain: u16, steps: u32, extra: &[&str]) -> (String, String) {
    let dir = tempfile::tempdir().unwrap();
    let bin_dir = std::path::Path::new(env!("CARGO_BIN_EXE_centroider")).parent().unwrap().to_path_buf();
    let example = bin_dir.join("examples/gnc_loop");
    assert!(example.exists(), "{} is missing: cargo build --release -p sextant-nodes --examples", example.display());
    let ros_args = strings(&["--ros-args"]);
    // Lockstep: a lost frame would leave a command unanswered, so every frame, read reliably.
    let cen_args = strings(&["--ros-args", "-p", "when_behind:=process_all"]);
    let mut nodes = vec![
        NodeProcess::start("centroider", "centroider", &cen_args, domain, dir.path()),
        NodeProcess::start("attitude_estimator", "attitude_estimator", &ros_args, domain, dir.path()),
        NodeProcess::start(
            "sky_simulator",
            "sky_simulator",
            &strings(&["--ros-args", "-p", "mode:=lockstep"]),
            domain,
            dir.path(),
        ),
    ];
    let out = std::process::Command::new(&example)
        .args(["--steps", &steps.to_string()])
        .args(extra)
        .arg("--out")
        .arg(dir.path())
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stderr), logs(&nodes));
    assert!(dir.path().join("gnc_loop.png").exists());
    for n in &mut nodes {
        assert!(n.stop(), "{} did not stop\n{}", n.name, n.log_text());
    }
    (std::fs::read_to_string(dir.path().join("gnc_loop.csv")).unwrap(), logs(&nodes))
}

#[test]
fn the_closed_gnc_loop_converges_and_is_deterministic() {
    let _one_graph_at_a_time = serial();
    if !isolated("the_closed_gnc_loop_converges_and_is_deterministic") {
        return;
    }
    let (a, logs_a) = gnc_loop(15, 150, &[]);
    let (b, _) = gnc_loop(16, 150, &[]);
    assert_eq!(a, b, "same seed, same loop, same bytes");
    // Without a gyro the centroider took the rate of the last two solutions while slewing.
    assert!(logs_a.contains("from the last two solutions"), "{logs_a}");
    assert_eq!(a.lines().count(), 151);
    assert!(a.lines().skip(1).all(|l| l.ends_with(",true")), "every step solved");
    let rows: Vec<Vec<f64>> =
        a.lines().skip(1).map(|l| l.split(',').take(5).map(|c| c.parse().unwrap()).collect()).collect();
    // The loop closes on Sextant's estimates: 20° to the target at the start, slewing at the
    // 2°/s cap (10 px of smear per frame) for several seconds, near the target after 15 s.
    assert!((rows[0][1] - 20.0).abs() < 0.01, "{:?}", rows[0]);
    let slewing: Vec<&Vec<f64>> = rows.iter().filter(|r| r[4] > 1.9).collect();
    assert!(slewing.len() >= 50, "{} steps above 1.9°/s", slewing.len());
    assert!(rows.iter().all(|r| r[4] < 2.1), "the rate cap holds");
    assert!(rows[149][1] < 0.05, "{:?}", rows[149]);
    let rms = |r: &[&Vec<f64>]| (r.iter().map(|r| r[3] * r[3]).sum::<f64>() / r.len() as f64).sqrt();
    // Estimation error while slewing: the streak centroids' errors, bounded by what the rate
    // sweep measures at 2°/s (docs/streaks.md); at rest the point-star figure.
    assert!(rms(&slewing) < 10.0, "estimation error RMS while slewing {}\"", rms(&slewing));
    let resting: Vec<&Vec<f64>> = rows.iter().filter(|r| r[4] < 0.05).collect();
    assert!(rms(&resting) < 3.0, "estimation error RMS at rest {}\"", rms(&resting));
}

/// With `--gyro` the loop publishes `sensor_msgs/Imu` on `imu`: the centroider detects every
/// frame with the gyro's rate and the estimator tracks by it.
#[test]
fn the_gnc_loop_with_a_gyro_detects_and_tracks_by_it() {
    let _one_graph_at_a_time = serial();
    if !isolated("the_gnc_loop_with_a_gyro_detects_and_tracks_by_it") {
        return;
    }
    let steps = 120;
    let (csv, logs) = gnc_loop(19, steps, &["--gyro"]);
    assert!(csv.lines().skip(1).all(|l| l.ends_with(",true")), "every step solved\n{csv}");
    let count = |what: &str| -> u64 {
        let line = logs.lines().find(|l| l.contains(what)).unwrap_or_else(|| panic!("no '{what}' in\n{logs}"));
        let head = line.split(what).next().unwrap_or("");
        head.split([' ', ',', ':']).filter_map(|w| w.parse().ok()).next_back().unwrap_or(0)
    };
    // The first frame may come before the first sample; every later one is the gyro's.
    assert!(count(" from gyro (imu)") >= u64::from(steps) - 1, "{logs}");
    assert!(count(" tracked by the gyro") >= u64::from(steps) - 2, "{logs}");
}

/// The documented scenario change (`-- -p scenario.kind:=inertial_hold`, docs/nodes.md), with a
/// pointing given before the kind: the simulator runs and holds that attitude on every frame.
#[test]
fn a_scenario_kind_given_as_a_parameter_replaces_the_default_slew() {
    let _one_graph_at_a_time = serial();
    if !isolated("a_scenario_kind_given_as_a_parameter_replaces_the_default_slew") {
        return;
    }
    let domain = 41;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("scenario_test", domain);
    let truth_sub = me.subscription::<SkyTruth>("/star_tracker/truth", QosClass::Results.profile()).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let mut sim =
        simulator(domain, dir.path(), 20, 0, &["-p", "scenario.ra_deg:=120.0", "-p", "scenario.kind:=inertial_hold"]);
    let mut truths = Vec::new();
    let mut status = None;
    wait_until(Duration::from_secs(30), || {
        drain(&truth_sub, &mut truths);
        status = sim.child.try_wait().ok().flatten();
        status.is_some()
    });
    std::thread::sleep(Duration::from_millis(300));
    drain(&truth_sub, &mut truths);
    assert!(status.is_some_and(|s| s.success()), "{status:?}\n{}", sim.log_text());
    assert!(sim.log_text().contains("published 20 frames"), "{}", sim.log_text());
    assert!(truths.len() >= 10, "{} truths", truths.len());
    for t in &truths {
        let q = &t.inertial_from_sensor;
        let a = sextant_core::attitude::Attitude::from_xyzw(q.x, q.y, q.z, q.w).unwrap();
        let [ra, dec, _] = a.to_ra_dec_roll_deg();
        assert!((ra - 120.0).abs() < 1e-9 && (dec + 1.2).abs() < 1e-9, "frame {}: RA {ra} Dec {dec}", t.frame_index);
        let w = &t.angular_rate_sensor_rad_s;
        assert!(w.x == 0.0 && w.y == 0.0 && w.z == 0.0, "a hold has no rate: {w:?}");
    }
}

/// The documented environment (`-p environment.enabled:=true -p environment.orbit.kind:=geostationary
/// -p environment.orbit.longitude_deg:=-75.0`, docs/nodes.md) given to the simulator and the
/// estimator, a hold at right angles to the Earth's motion: the truth carries the orbit and the
/// aberration velocity, the estimator corrects by the velocity the frames were drawn with, and the
/// evaluator scores the true attitude to the noise level instead of the ~20" bias.
#[test]
fn a_geostationary_tracker_sees_the_aberrated_sky_and_the_estimator_corrects_it() {
    let _one_graph_at_a_time = serial();
    if !isolated("a_geostationary_tracker_sees_the_aberrated_sky_and_the_estimator_corrects_it") {
        return;
    }
    let domain = 43;
    let dir = tempfile::tempdir().unwrap();
    let mut me = listener("environment_test", domain);
    let att_sub = me.subscription::<AttitudeSolution>("/star_tracker/attitude", QosClass::Results.profile()).unwrap();
    let err_sub =
        me.subscription::<AttitudeError>("/star_tracker/attitude_error", QosClass::Results.profile()).unwrap();
    let truth_sub = me.subscription::<SkyTruth>("/star_tracker/truth", QosClass::Results.profile()).unwrap();
    let env = [
        "-p",
        "environment.enabled:=true",
        "-p",
        "environment.orbit.kind:=geostationary",
        "-p",
        "environment.orbit.longitude_deg:=-75.0",
    ];
    let mut estimator_args = strings(&["--ros-args"]);
    estimator_args.extend(strings(&env));
    let cen_args = strings(&["--ros-args", "-p", "when_behind:=process_all"]);
    let common = strings(&["--ros-args"]);
    let mut nodes = vec![
        NodeProcess::start("centroider", "centroider", &cen_args, domain, dir.path()),
        NodeProcess::start("attitude_estimator", "attitude_estimator", &estimator_args, domain, dir.path()),
        NodeProcess::start("evaluator", "evaluator", &common, domain, dir.path()),
    ];
    let mut sim_extra = env.to_vec();
    sim_extra.extend([
        "-p",
        "scenario.kind:=inertial_hold",
        "-p",
        "scenario.ra_deg:=180.0",
        "-p",
        "scenario.dec_deg:=0.0",
    ]);
    nodes.push(simulator(domain, dir.path(), 20, 1, &sim_extra));
    let (mut atts, mut errs, mut truths) = (Vec::new(), Vec::new(), Vec::new());
    let done = wait_until(Duration::from_secs(60), || {
        drain(&att_sub, &mut atts);
        drain(&err_sub, &mut errs);
        drain(&truth_sub, &mut truths);
        errs.len() >= 20
    });
    let logs = logs(&nodes);
    assert!(done, "{} attitudes, {} errors of 20 frames\n{logs}", atts.len(), errs.len());
    for n in &mut nodes {
        assert!(n.stop(), "{} did not exit cleanly\n{}", n.name, n.log_text());
    }
    assert_eq!(truths.len(), 20);
    let norm = |v: &sextant_msgs::geometry_msgs::Vector3| (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
    let mut expected_bias = 0.0;
    for t in &truths {
        assert!(t.environment && t.epoch_utc.starts_with("2026-03-20T12:00:0"), "{}", t.epoch_utc);
        assert!((norm(&t.position_gcrf_m) / 1e3 - 42_164.2).abs() < 0.5, "GEO radius");
        let v = norm(&t.aberration_velocity_icrf_m_s);
        assert!((27_000.0..33_000.0).contains(&v), "{v} m/s");
        assert!(t.earth_limb_angle_deg > 20.0 && t.stars_occulted == 0, "looking away from the Earth");
        let q = &t.inertial_from_sensor;
        let a = sextant_core::attitude::Attitude::from_xyzw(q.x, q.y, q.z, q.w).unwrap();
        let v_icrf = nalgebra::Vector3::new(
            t.aberration_velocity_icrf_m_s.x,
            t.aberration_velocity_icrf_m_s.y,
            t.aberration_velocity_icrf_m_s.z,
        );
        let beta = v / sextant_core::world::aberration::SPEED_OF_LIGHT_M_S;
        expected_bias += (beta * a.boresight_icrf().angle(&v_icrf).sin()).asin() * sextant_core::units::ARCSEC_PER_RAD;
    }
    expected_bias /= truths.len() as f64;
    for a in &atts {
        assert!(a.valid, "{a:?}");
        assert_eq!(a.aberration_correction, AttitudeSolution::ABERRATION_ORBIT);
        let t = truths.iter().find(|t| t.header.stamp == a.header.stamp).expect("truth of the frame");
        let dv = nalgebra::Vector3::new(
            a.aberration_velocity_icrf_m_s.x - t.aberration_velocity_icrf_m_s.x,
            a.aberration_velocity_icrf_m_s.y - t.aberration_velocity_icrf_m_s.y,
            a.aberration_velocity_icrf_m_s.z - t.aberration_velocity_icrf_m_s.z,
        );
        assert!(dv.norm() < 1e-6, "the estimator's velocity is the simulator's: {} m/s apart", dv.norm());
    }
    let mean_error = errs.iter().map(|e| e.cross_boresight_arcsec).sum::<f64>() / errs.len() as f64;
    eprintln!("GEO hold: uncorrected bias would be {expected_bias:.1}\", corrected mean error {mean_error:.2}\"");
    assert!(expected_bias > 15.0, "the hold is at right angles to the motion: {expected_bias}\"");
    assert!(mean_error < 2.0, "corrected mean cross-boresight error {mean_error}\"");
}

/// One orbit of the LEO preset through the node graph (issue 15), recorded and evaluated:
/// `gnc_loop --orbit` propagates the orbit itself and publishes it on `orbit/odometry`; the
/// simulator (glare on) and the estimator take it (`environment.orbit.kind:=external`); the
/// recorder records the run; `sextant eval --environment` (external orbit: the bag's odometry)
/// reports the blind intervals and the attitude error outside them. No attitude is wrong, none is
/// answered inside a cone, and the Earth and the Sun both blind the tracker.
#[test]
fn one_leo_orbit_runs_through_the_graph_and_its_bag_is_evaluated() {
    let _one_graph_at_a_time = serial();
    if !isolated("one_leo_orbit_runs_through_the_graph_and_its_bag_is_evaluated") {
        return;
    }
    let domain = 44;
    let dir = tempfile::tempdir().unwrap();
    let bin_dir = std::path::Path::new(env!("CARGO_BIN_EXE_centroider")).parent().unwrap().to_path_buf();
    let example = bin_dir.join("examples/gnc_loop");
    let sextant = bin_dir.join("sextant");
    for b in [&example, &sextant] {
        assert!(b.exists(), "{} is missing: cargo build --release --workspace --all-targets", b.display());
    }
    let env = ["-p", "environment.enabled:=true", "-p", "environment.orbit.kind:=external"];
    let with_env = |first: &[&str]| {
        let mut a = strings(&["--ros-args"]);
        a.extend(strings(first));
        a.extend(strings(&env));
        a
    };
    let bag = dir.path().join("orbit.mcap");
    let rec_args = strings(&["--ros-args", "-p", &format!("output:={}", bag.display())]);
    let mut nodes = vec![
        NodeProcess::start("recorder", "recorder", &rec_args, domain, dir.path()),
        NodeProcess::start(
            "centroider",
            "centroider",
            &strings(&["--ros-args", "-p", "when_behind:=process_all"]),
            domain,
            dir.path(),
        ),
        NodeProcess::start("attitude_estimator", "attitude_estimator", &with_env(&[]), domain, dir.path()),
        NodeProcess::start(
            "sky_simulator",
            "sky_simulator",
            &with_env(&["-p", "mode:=lockstep", "-p", "glare.enabled:=true"]),
            domain,
            dir.path(),
        ),
    ];
    let up = wait_until(Duration::from_secs(30), || nodes.iter().all(|n| n.log_text().contains("up on DDS domain")));
    assert!(up, "{}", logs(&nodes));
    std::thread::sleep(Duration::from_secs(1));
    let out = std::process::Command::new(&example)
        .args(["--orbit", "--out"])
        .arg(dir.path())
        .env("ROS_DOMAIN_ID", domain.to_string())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stderr), logs(&nodes));
    std::thread::sleep(Duration::from_millis(500));
    for n in &mut nodes {
        assert!(n.stop(), "{} did not stop\n{}", n.name, n.log_text());
    }
    eprintln!("{stdout}");
    // The loop's own account, frame by frame.
    let csv = std::fs::read_to_string(dir.path().join("gnc_orbit.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.splitn(8, ',').collect()).collect();
    assert_eq!(rows.len(), 96, "one orbit at a frame a minute");
    let valid: Vec<&Vec<&str>> = rows.iter().filter(|r| r[6] == "true").collect();
    let refused = |body: &str| rows.iter().filter(|r| r[6] == "false" && r[7].contains(body)).count();
    assert!(refused("Earth") >= 5 && refused("Sun") >= 20, "Earth {} Sun {}\n{csv}", refused("Earth"), refused("Sun"));
    assert!(valid.len() >= 20, "{} solved\n{csv}", valid.len());
    let worst = valid.iter().map(|r| r[4].parse::<f64>().unwrap()).fold(0.0, f64::max);
    assert!(worst < 30.0, "worst solved attitude {worst}\" off\n{csv}");
    assert!(dir.path().join("gnc_orbit.png").exists());
    // The bag, evaluated offline with the same external orbit (the recorded odometry).
    let env_file = dir.path().join("environment.toml");
    std::fs::write(&env_file, "[environment]\nenabled = true\norbit = { kind = \"external\" }\n").unwrap();
    let o = std::process::Command::new(&sextant)
        .arg("eval")
        .arg(&bag)
        .args(["--algorithms", "gauss_fit", "--environment"])
        .arg(&env_file)
        .arg("--out")
        .arg(dir.path().join("eval"))
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success(), "{}\n{report}", String::from_utf8_lossy(&o.stderr));
    eprintln!("{report}");
    assert!(report.lines().any(|l| l.contains(" s: ") && l.contains("earth")), "an Earth interval: {report}");
    assert!(report.lines().any(|l| l.contains(" s: ") && l.contains("sun")), "a Sun interval: {report}");
    let line = report.lines().find(|l| l.starts_with("gauss_fit: inside the blind intervals")).expect(&report);
    let numbers: Vec<f64> =
        line.split(|c: char| !(c.is_ascii_digit() || c == '.')).filter_map(|t| t.parse().ok()).collect();
    let (inside, solved, outside, wrong) = (numbers[0], numbers[1], numbers[2], numbers[3]);
    assert_eq!(inside, 0.0, "{line}");
    assert_eq!(wrong, 0.0, "{line}");
    assert!(outside >= 20.0 && solved >= 0.9 * outside, "{line}");
}
