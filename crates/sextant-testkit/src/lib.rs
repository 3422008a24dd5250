//! Multi-process test support, shared by the DDS tests of `nodes/` and `sextant-cli`: run a test
//! inside a private network namespace, start node processes on a domain of their own, and listen
//! to their topics.

#![allow(missing_docs, clippy::unwrap_used)]

use ros2_client::{NodeOptions, Subscription};
use sextant_msgs::RosMessage;
use sextant_nodes::names::Names;
use sextant_nodes::runtime::RosNode;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// One graph at a time: every test here starts several processes that share two cores, and two
/// graphs at once overload them into skipped frames (which the tests count as failures).
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The checkout's root (the directory holding `launch-scripts/`), from the test's package.
pub fn workspace_root() -> PathBuf {
    let mut dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    while !dir.join("launch-scripts/isolated").exists() {
        assert!(dir.pop(), "no launch-scripts/isolated above {}", env!("CARGO_MANIFEST_DIR"));
    }
    dir
}

/// True when this process may open DDS participants (inside `launch-scripts/isolated`). Outside,
/// it re-runs `test` of this test binary through `launch-scripts/isolated`, asserts it passed,
/// and returns false (the caller returns: the work was done in the namespace).
pub fn isolated(test: &str) -> bool {
    if std::env::var_os("SEXTANT_ISOLATED").is_some() {
        return true;
    }
    let script = workspace_root().join("launch-scripts/isolated");
    let exe = std::env::current_exe().expect("test binary path");
    let status = Command::new(script)
        .arg(exe)
        .args(["--exact", test, "--nocapture", "--test-threads", "1"])
        .status()
        .expect("running launch-scripts/isolated");
    assert!(status.success(), "{test} failed inside launch-scripts/isolated");
    false
}

/// A binary of the workspace: the file beside this test binary's directory (`target/release/`:
/// Cargo builds a package's binaries before its integration tests, and `cargo build
/// --workspace`, as launch-scripts/test runs it, builds every other one).
pub fn bin_path(bin: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let p = exe.parent().and_then(|d| d.parent()).expect("target dir").join(bin);
    assert!(p.exists(), "{} is missing: cargo build --release -p sextant-nodes", p.display());
    p
}

/// A node process; SIGINT and reaped on drop.
pub struct NodeProcess {
    pub name: String,
    pub child: Child,
    pub log: PathBuf,
}

impl NodeProcess {
    /// Start `bin` (a binary of this package) with `args` on `domain`, logging to `dir/name.log`.
    pub fn start(bin: &str, name: &str, args: &[String], domain: u16, dir: &Path) -> NodeProcess {
        Self::start_wrapped(&[], bin, name, args, domain, dir)
    }

    /// [`NodeProcess::start`] under a wrapper command (`taskset -c 0 nice -n 19`, say); the
    /// process is then the wrapper's, which execs the node.
    pub fn start_wrapped(
        wrapper: &[&str],
        bin: &str,
        name: &str,
        args: &[String],
        domain: u16,
        dir: &Path,
    ) -> NodeProcess {
        let log = dir.join(format!("{name}.log"));
        let file = std::fs::File::create(&log).expect("log file");
        let exe = bin_path(bin);
        let mut cmd = match wrapper.split_first() {
            Some((first, rest)) => {
                let mut c = Command::new(first);
                c.args(rest).arg(exe);
                c
            }
            None => Command::new(exe),
        };
        let child = cmd
            .args(args)
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("RUST_LOG", "info")
            .current_dir(workspace_root())
            .stdout(Stdio::from(file.try_clone().expect("log")))
            .stderr(Stdio::from(file))
            .spawn()
            .unwrap_or_else(|e| panic!("starting {bin}: {e}"));
        NodeProcess { name: name.to_string(), child, log }
    }

    /// Send SIGINT.
    pub fn interrupt(&self) {
        self.signal("INT");
    }

    /// Send the signal named `sig` (`STOP`, `CONT`, `TERM`, ...).
    pub fn signal(&self, sig: &str) {
        let _ = Command::new("kill").args([&format!("-{sig}"), &self.child.id().to_string()]).status();
    }

    /// Interrupt and wait (up to 10 s) for a clean exit; returns the exit status success.
    pub fn stop(&mut self) -> bool {
        self.interrupt();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(status)) = self.child.try_wait() {
                return status.success();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        false
    }

    /// The log so far.
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for NodeProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.stop();
        }
    }
}

/// Every node's log, for a failure message.
pub fn logs(nodes: &[NodeProcess]) -> String {
    nodes.iter().map(|n| format!("---- {} ----\n{}", n.name, n.log_text())).collect::<Vec<_>>().join("\n")
}

/// The test's own participant on `domain`.
pub fn listener(name: &str, domain: u16) -> RosNode {
    RosNode::start_in_domain(Names::new("/", name, vec![]).expect("names"), NodeOptions::new(), domain)
        .expect("test node")
}

/// Drain a subscription into `out`.
pub fn drain<M: RosMessage + ros2_client::Message>(sub: &Subscription<M>, out: &mut Vec<M>) {
    while let Ok(Some((m, _))) = sub.take() {
        out.push(m);
    }
}

/// Poll `f` every 10 ms until it returns true or `timeout` passes; returns the last result.
pub fn wait_until(timeout: Duration, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    loop {
        if f() {
            return true;
        }
        if t0.elapsed() > timeout {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `s` as owned strings.
pub fn strings(s: &[&str]) -> Vec<String> {
    s.iter().map(|x| x.to_string()).collect()
}

/// The CPU to keep a process on while CPU 0 is starved by [`starve_cpu0`] (the last one).
pub fn cpu_beside_cpu0() -> String {
    let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    assert!(cpus >= 2, "a starvation test starves CPU 0 and needs a second CPU");
    (cpus - 1).to_string()
}

/// 80 busy loops on CPU 0 for `seconds`: what runs there gets ~1/81 of it, as in a stall of the
/// machine. Returns when they have ended.
pub fn starve_cpu0(seconds: u32) {
    let hog = Command::new("taskset")
        .args(["-c", "0", "timeout", &seconds.to_string(), "sh", "-c"])
        .arg("for i in $(seq 80); do (while :; do :; done) & done; wait")
        .status()
        .expect("taskset and timeout (util-linux, coreutils)");
    assert_eq!(hog.code(), Some(124), "the busy loops end by their timeout");
}
