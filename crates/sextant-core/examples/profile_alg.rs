//! Run one algorithm in a loop for profiling (callgrind, perf) and report its mean iterations:
//! `cargo run --release --example profile_alg -- ALGORITHM|generate [CALLS] [MAGNITUDE]`.
use sextant_core::image::Window;
use sextant_core::measure::centroid::{centroid, AlgorithmId, CentroidConfig};
use sextant_core::montecarlo::simulate_window;
use sextant_core::window::WindowModel;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "iwcog".into());
    let n: usize = args.next().unwrap_or_else(|| "1000000".into()).parse()?;
    let mag: f64 = args.next().unwrap_or_else(|| "5".into()).parse()?;
    let model = WindowModel::default();
    let cfg = CentroidConfig::for_model(&model);
    if name == "generate" {
        // Window generation alone (the paper's "dummy").
        let mut w = Window::zeros(7);
        let t = std::time::Instant::now();
        let mut acc = 0.0;
        for i in 0..n as u64 {
            acc += simulate_window(&model, 7, mag, i, &mut w).x_px + w.pixels()[24];
        }
        println!("generate: {:.1} ns/window (checksum {acc:.3})", t.elapsed().as_nanos() as f64 / n as f64);
        return Ok(());
    }
    let alg: AlgorithmId = name.parse()?;
    let ws: Vec<Window> = (0..256)
        .map(|i| {
            let mut w = Window::zeros(7);
            simulate_window(&model, 7, mag, i, &mut w);
            w
        })
        .collect();
    let t = std::time::Instant::now();
    let (mut acc, mut iterations) = (0.0, 0u64);
    for i in 0..n {
        if let Ok(c) = centroid(alg, &ws[i & 255], &cfg) {
            acc += c.x_px;
            iterations += u64::from(c.iterations);
        }
    }
    println!(
        "{alg}: {:.1} ns/call, {:.2} iterations/call (checksum {acc:.3})",
        t.elapsed().as_nanos() as f64 / n as f64,
        iterations as f64 / n as f64
    );
    Ok(())
}
