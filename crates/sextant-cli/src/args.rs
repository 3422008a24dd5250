//! Command-line arguments.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// A number flag: any finite `f64` (`nan` and `inf` are refused with the value named).
fn finite_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("{v} is not a finite number")),
        Err(_) => Err(format!("'{s}' is not a number")),
    }
}

/// Sextant: a star-tracker simulator and centroiding workbench.
#[derive(Debug, Parser)]
#[command(name = "sextant", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Sub-commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Reproduce the AST-INPE centroiding Monte Carlo (paper figures 3 and 4, table 1), with the
    /// Cramér–Rao bound beside every algorithm.
    #[command(allow_negative_numbers = true)]
    Montecarlo(MonteCarloArgs),
    /// Render a star-tracker frame for an attitude, detect and centroid its stars: 16-bit PNG,
    /// a marked 8-bit preview, truth and detections as CSV.
    #[command(allow_negative_numbers = true)]
    Render(RenderArgs),
    /// Identify the stars of an image (PNG, JPEG, TIFF, FITS; any camera: give --fov-deg or
    /// nothing) or a star list and solve the attitude; or `--benchmark N` seeded attitudes
    /// through render, detect, identify and attitude.
    #[command(allow_negative_numbers = true)]
    Solve(SolveArgs),
    /// Detect and centroid the stars of images (PNG, JPEG, TIFF, FITS): one CSV per image.
    Detect(DetectArgs),
    /// Fit a camera (focal length, principal point, Brown–Conrady distortion) to the identified
    /// stars of one or more images of it, and write the camera file.
    Calibrate(CalibrateArgs),
    /// Run a bag's frames through every selected algorithm (detection, centroiding,
    /// identification, attitude) without DDS and score them against the recorded truth: report.md,
    /// CSV files and plots.
    Eval(EvalArgs),
    /// Record Sextant's topics from the running graph to a ROS 2 MCAP bag, until Ctrl-C.
    Record(RecordArgs),
    /// Republish a bag with its recorded timing (like `ros2 bag play`).
    Play(PlayArgs),
    /// Run a trade-study campaign (a grid or random sample over any run configuration field,
    /// every run rendered, detected, identified and solved) to Parquet, whole or as shard I/N
    /// of a job array; or `campaign merge DIR` to merge the shards' parts.
    Campaign(CampaignArgs),
    /// Fly several star-tracker heads over one LEO orbit (the body in the local vertical frame)
    /// and report the availability and errors of every head alone and of the heads fused:
    /// table, CSV files and a plot.
    Heads(HeadsArgs),
}

/// `sextant heads` (docs/identification.md, "Several heads").
#[derive(Debug, Args)]
pub struct HeadsArgs {
    /// The heads' azimuths, degrees from the along-track axis towards the orbit normal: one
    /// head per value (list `0,180,90` or range `start:stop:step`).
    #[arg(long, default_value = "0,180,90", value_name = "DEG,...")]
    pub azimuth_deg: String,
    /// Every head's elevation above the local horizontal, degrees.
    #[arg(long, value_parser = finite_f64, default_value_t = 45.0, value_name = "DEG")]
    pub elevation_deg: f64,
    /// Ticks over the orbit (frames per head).
    #[arg(long, default_value_t = 400)]
    pub ticks: u32,
    /// Seed of the first head's noise (head h: seed + h).
    #[arg(long, default_value_t = 900)]
    pub seed: u64,
    /// Output directory: heads.md, heads_summary.csv, heads_orbit.csv, heads_orbit.png.
    #[arg(long, default_value = "out/heads")]
    pub out: PathBuf,
}

/// `sextant campaign`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignArgs {
    /// `merge DIR`.
    #[command(subcommand)]
    pub command: Option<CampaignCommand>,
    /// The campaign file (docs/campaigns.md).
    #[arg(value_name = "CONFIG.toml", required = true)]
    pub config: Option<PathBuf>,
    /// Output directory: campaign.toml, parts/, and (merged) campaign.parquet, report.md, plots.
    #[arg(long, default_value = "out/campaign")]
    pub out: PathBuf,
    /// Run only the runs with index ≡ I (mod N) and write their part; merge later with
    /// `sextant campaign merge DIR`. Default: from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT
    /// (minus SLURM_ARRAY_TASK_MIN), or JOB_COMPLETION_INDEX with --shards N; without any, the
    /// whole campaign runs here and is merged.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// The number of shards N: with a Slurm job array, task id I runs shard I/N (so a retry of
    /// some task ids runs the same shards); with a Kubernetes Indexed Job, JOB_COMPLETION_INDEX
    /// gives I.
    #[arg(long, value_name = "N")]
    pub shards: Option<u64>,
    /// Worker threads (results do not depend on it) [default: SLURM_CPUS_PER_TASK, else all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Check the campaign and print its size and axes; run nothing.
    #[arg(long)]
    pub dry_run: bool,
}

/// `sextant campaign` sub-commands.
#[derive(Debug, Subcommand)]
pub enum CampaignCommand {
    /// Merge the parts in DIR (every run present exactly once) into DIR/campaign.parquet and
    /// write DIR/report.md with its plots.
    Merge {
        /// The campaign's output directory.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// Merge only when every shard's part is there; otherwise say which are missing and exit
        /// 0 (each task of a job array runs this after its shard: the last to finish merges).
        #[arg(long)]
        if_complete: bool,
    },
}

/// `sextant eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The bag (MCAP with sensor_msgs/Image frames; SkyTruth optional).
    #[arg(value_name = "BAG.mcap")]
    pub bag: PathBuf,
    /// Algorithms, comma-separated, or `all`.
    #[arg(long, default_value = "all")]
    pub algorithms: String,
    /// Output directory.
    #[arg(long, default_value = "out/eval")]
    pub out: PathBuf,
    /// The image topic (default: the first image topic in the bag).
    #[arg(long)]
    pub image_topic: Option<String>,
    /// Star catalog for identification (the simulator's).
    #[arg(long, default_value = "data/hipparcos.csv")]
    pub catalog: PathBuf,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also write the frames, detections, truth, attitudes and error series as a Rerun recording.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,
    /// In the Rerun recording, the raw mono16 frame on every Nth frame (1: all, 0: none; the
    /// stretched view is on every frame).
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub rerun_raw_every: u32,
    /// In the Rerun recording, how the stretched view is stored: raw, png (lossless) or jpeg:Q.
    #[arg(long, value_name = "ENCODING", default_value = "raw")]
    pub rerun_stretched: String,
    /// The spacecraft's environment for the estimator (a TOML file with an `[environment]`
    /// table, the nodes' format, or that table's fields at the top level): its aberration
    /// correction and exclusion cones, as the live estimator had them.
    #[arg(long, value_name = "FILE.toml")]
    pub environment: Option<PathBuf>,
}

/// `sextant record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// The bag to write.
    #[arg(short, long, default_value = "sextant.mcap")]
    pub output: PathBuf,
    /// Topics, comma-separated (default: the graph's topics plus every discovered Sextant topic).
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Chunk compression: none, lz4, zstd.
    #[arg(long, default_value = "zstd")]
    pub compression: String,
    /// Start a new file every N MB.
    #[arg(long, default_value_t = 0)]
    pub split_size_mb: u64,
    /// Start a new file every S seconds.
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0)]
    pub split_duration_s: f64,
    /// Stop after S seconds (default: at Ctrl-C).
    #[arg(long, value_parser = finite_f64)]
    pub duration: Option<f64>,
}

/// `sextant play`.
#[derive(Debug, Args)]
pub struct PlayArgs {
    /// The bag.
    #[arg(value_name = "BAG.mcap")]
    pub bag: PathBuf,
    /// Speed factor.
    #[arg(long, value_parser = finite_f64, default_value_t = 1.0)]
    pub rate: f64,
    /// Start over at the end, until Ctrl-C.
    #[arg(long = "loop")]
    pub looping: bool,
    /// Only these topics, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub topics: Vec<String>,
    /// Skip the first S seconds of the bag.
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0)]
    pub start: f64,
    /// Play D seconds of the bag.
    #[arg(long, value_parser = finite_f64)]
    pub duration: Option<f64>,
}

/// `sextant solve`.
#[derive(Debug, Args)]
pub struct SolveArgs {
    /// An image: PNG (8/16-bit), JPEG, TIFF or FITS, colour or grey. With `--camera` its model
    /// is used; otherwise the camera is unknown and its field of view is searched (`--fov-deg`
    /// narrows the search to ±10 % of a nominal value).
    #[arg(value_name = "IMAGE", conflicts_with_all = ["stars", "benchmark"])]
    pub frame: Option<PathBuf>,
    /// Horizontal field of view of an unknown camera, degrees, known to ±10 % (a lens's nominal
    /// value). Without it (and without --camera) 5..40° is searched.
    #[arg(long, value_parser = finite_f64, value_name = "DEG", conflicts_with = "camera")]
    pub fov_deg: Option<f64>,
    /// A CSV of pixel centroids with header `x_px,y_px` (optional third column `flux`).
    #[arg(long, value_name = "STARS.csv", conflicts_with = "benchmark")]
    pub stars: Option<PathBuf>,
    /// Centroid standard deviation assumed for `--stars`, pixels.
    #[arg(long, value_parser = finite_f64, default_value_t = 0.05)]
    pub sigma_px: f64,
    /// Run N seeded random attitudes through render, detect, identify, attitude.
    #[arg(long, value_name = "N")]
    pub benchmark: Option<u32>,
    /// With --benchmark: body rates to sweep, deg/s, a list `0,2,4` or a range `0:5:0.5`; each
    /// rate runs the N attitudes (lost in space and tracking) and prints a row; writes
    /// `rate_sweep.csv` and `rate_sweep.png` into --sweep-out.
    #[arg(long, value_name = "LIST|RANGE", requires = "benchmark")]
    pub rate_deg_s: Option<String>,
    /// With --rate-deg-s: `cross` (about a random axis perpendicular to the boresight, per
    /// frame) or `boresight` (roll).
    #[arg(long, default_value = "cross", value_parser = ["cross", "boresight"], requires = "rate_deg_s")]
    pub rate_axis: String,
    /// With --rate-deg-s: give the detector the true rate (a perfect gyro) instead of letting it
    /// estimate the smear from the frame's streaks.
    #[arg(long, requires = "rate_deg_s")]
    pub gyro: bool,
    /// With --rate-deg-s: the output directory.
    #[arg(long, value_name = "DIR", default_value = "out/rate_sweep")]
    pub sweep_out: PathBuf,
    /// Benchmark: false stars (bright, at random pixels) added to every frame's star list, at
    /// most 10000 (identification looks at the brightest 1000 detections).
    #[arg(long, default_value_t = 0, requires = "benchmark", value_parser = clap::value_parser!(u32).range(..=10_000))]
    pub false_stars: u32,
    /// TOML FrameModel (as for `sextant render`, which writes its `camera.toml`) [default for
    /// --stars and --benchmark: the AST-INPE-like camera].
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Star catalog CSV.
    #[arg(long, value_name = "FILE", conflicts_with = "synthetic_catalog")]
    pub catalog: Option<PathBuf>,
    /// Catalog epoch, Julian years.
    #[arg(long, value_parser = finite_f64, default_value_t = 1991.25)]
    pub catalog_epoch: f64,
    /// Use the synthetic sky of `sextant render --synthetic-catalog`.
    #[arg(long)]
    pub synthetic_catalog: bool,
    /// Observation epoch, Julian years.
    #[arg(long, value_parser = finite_f64, default_value_t = 2026.0)]
    pub epoch: f64,
    /// Identification database (known cameras; for an IMAGE: a directory that keeps one database
    /// per searched field and catalog, by default the user's cache directory
    /// $SEXTANT_DATABASE_DIR, $XDG_CACHE_HOME/sextant/databases or ~/.cache/sextant/databases):
    /// loaded when the file exists, else built and saved there.
    #[arg(long, value_name = "FILE")]
    pub database: Option<PathBuf>,
    /// Centroiding algorithm for frames.
    #[arg(long, default_value = "gauss_fit")]
    pub algorithm: String,
    /// Seed of the benchmark.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// `sextant detect`.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Images: PNG (8/16-bit), JPEG, TIFF or FITS.
    #[arg(value_name = "IMAGE", required = true)]
    pub images: Vec<PathBuf>,
    /// Output directory: one `<image stem>.csv` per image.
    #[arg(long, default_value = "out/detect")]
    pub out: PathBuf,
    /// TOML FrameModel of the camera (PSF, noise, saturation) [default: estimated from each
    /// image].
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Centroiding algorithm.
    #[arg(long, default_value = "gauss_fit")]
    pub algorithm: String,
}

/// `sextant calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Images of one camera (same size): PNG, JPEG, TIFF or FITS.
    #[arg(value_name = "IMAGE", required = true)]
    pub images: Vec<PathBuf>,
    /// The camera file to write (TOML, as `--camera` of render, detect and solve read it).
    #[arg(long, default_value = "camera.toml")]
    pub out: PathBuf,
    /// Horizontal field of view, degrees, known to ±10 % (default: 5..40° searched).
    #[arg(long, value_parser = finite_f64, value_name = "DEG")]
    pub fov_deg: Option<f64>,
    /// Directory keeping the identification databases [default: the user's cache directory, as
    /// for `solve --database`].
    #[arg(long, value_name = "DIR")]
    pub database: Option<PathBuf>,
    /// Star catalog CSV [default: the compiled-in Hipparcos].
    #[arg(long, value_name = "FILE")]
    pub catalog: Option<PathBuf>,
    /// Catalog epoch, Julian years.
    #[arg(long, value_parser = finite_f64, default_value_t = 1991.25)]
    pub catalog_epoch: f64,
    /// Observation epoch, Julian years.
    #[arg(long, value_parser = finite_f64, default_value_t = 2026.0)]
    pub epoch: f64,
    /// Centroiding algorithm.
    #[arg(long, default_value = "gauss_fit")]
    pub algorithm: String,
}

/// `sextant render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Boresight right ascension, degrees.
    #[arg(long, value_parser = finite_f64)]
    pub ra: f64,
    /// Boresight declination, degrees.
    #[arg(long, value_parser = finite_f64)]
    pub dec: f64,
    /// Roll about the boresight, degrees (0: image up is celestial north).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0)]
    pub roll: f64,
    /// TOML FrameModel: camera, PSF, sensor, effects, exposure (docs/frames.md) [default: the
    /// AST-INPE-like camera].
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Star catalog CSV (hip,ra_deg,dec_deg,pm_ra_cosdec_mas_yr,pm_dec_mas_yr,v_mag,b_v).
    #[arg(long, value_name = "FILE", conflicts_with = "synthetic_catalog")]
    pub catalog: Option<PathBuf>,
    /// Catalog epoch, Julian years (Hipparcos: 1991.25).
    #[arg(long, value_parser = finite_f64, default_value_t = 1991.25)]
    pub catalog_epoch: f64,
    /// Use a synthetic sky (uniform, real-sky magnitude counts; no real stars) instead of a
    /// catalog file.
    #[arg(long)]
    pub synthetic_catalog: bool,
    /// Observation epoch, Julian years (proper motion is propagated to it).
    #[arg(long, value_parser = finite_f64, default_value_t = 2026.0)]
    pub epoch: f64,
    /// Faintest magnitude rendered.
    #[arg(long, value_parser = finite_f64, default_value_t = 7.5)]
    pub mag_limit: f64,
    /// Angular rate of the sensor, rad/s in the sensor frame, `X,Y,Z` (motion smear).
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0")]
    pub rate: String,
    /// Centroiding algorithm for the detections.
    #[arg(long, default_value = "gauss_fit")]
    pub algorithm: String,
    /// Seed of the frame's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory.
    #[arg(long, value_name = "DIR", default_value = "out/render")]
    pub out: PathBuf,
}

/// `sextant montecarlo`: flags override the TOML file, which overrides the defaults.
#[derive(Debug, Args)]
pub struct MonteCarloArgs {
    /// TOML file with a MonteCarloConfig (see docs/montecarlo.md); flags override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Windows per magnitude [default: 10000].
    #[arg(long, value_name = "N")]
    pub runs: Option<u32>,
    /// Magnitudes: a list `1,2,3` or a range `START:STOP:STEP` [default: 0:7:0.2].
    #[arg(long, value_name = "LIST|RANGE", allow_hyphen_values = true)]
    pub mags: Option<String>,
    /// Algorithms: a list of names (or paper labels ALG-1..ALG-6), or `all` [default: all].
    #[arg(long, value_name = "LIST")]
    pub algorithms: Option<String>,
    /// Seed of every random stream, 0 to 2⁶³−1 (the effective config is written as TOML, whose
    /// integers are signed 64-bit) [default: 1].
    #[arg(long, value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64))]
    pub seed: Option<u64>,
    /// Worker threads (results do not depend on it) [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory for results.csv, failures.csv, config.toml and the figures.
    #[arg(long, value_name = "DIR", default_value = "out/montecarlo")]
    pub out: PathBuf,
    /// Reproduce Table 1 instead: time per run (image generation included) at magnitude 5.
    #[arg(long)]
    pub timing: bool,
    /// Calibrate the centroid error model instead (each algorithm's mean NEES against the
    /// Cramér–Rao bound, per magnitude) and write its table to FILE.csv, with `inflation.png` in
    /// --out (docs/error-model.md).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "timing")]
    pub error_model: Option<PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
    /// Also write the error curves and an example window per magnitude as a Rerun recording.
    #[arg(long, value_name = "FILE.rrd")]
    pub rerun: Option<PathBuf>,

    /// Window side, pixels (odd) [default: 7].
    #[arg(long, value_name = "PX", help_heading = "Model")]
    pub window_size: Option<usize>,
    /// PSF standard deviation, pixels [default: 0.663].
    #[arg(long, value_parser = finite_f64, value_name = "PX", help_heading = "Model")]
    pub psf_sigma: Option<f64>,
    /// Sub-grid per pixel for the synthetic PSF [default: 10].
    #[arg(long, value_name = "N", help_heading = "Model", conflicts_with = "exact_psf")]
    pub sub_grid: Option<u32>,
    /// Integrate the PSF over each pixel exactly (erf) instead of a sub-grid.
    #[arg(long, help_heading = "Model")]
    pub exact_psf: bool,
    /// Magnitude-0 star signal, DN [default: 10046.34].
    #[arg(long, value_parser = finite_f64, value_name = "DN", help_heading = "Model")]
    pub a_ref: Option<f64>,
    /// Electrons per DN [default: 100].
    #[arg(long, value_parser = finite_f64, value_name = "E", help_heading = "Model")]
    pub gain: Option<f64>,
    /// Background level, DN [default: 56.84].
    #[arg(long, value_parser = finite_f64, value_name = "DN", help_heading = "Model")]
    pub background: Option<f64>,
    /// Add shot noise to the background.
    #[arg(long, help_heading = "Model")]
    pub background_shot_noise: bool,
    /// Read noise, electrons rms [default: 108].
    #[arg(long, value_parser = finite_f64, value_name = "E", help_heading = "Model")]
    pub read_noise: Option<f64>,
    /// ADC resolution, bits [default: 10].
    #[arg(long, value_name = "BITS", help_heading = "Model")]
    pub bits: Option<u32>,

    /// Threshold T = b + k sigma of ALG-1/5 [default: 3.5].
    #[arg(long, value_parser = finite_f64, value_name = "K", help_heading = "Algorithms")]
    pub threshold_k: Option<f64>,
    /// ALG-3 weight width, pixels [default: 0.7].
    #[arg(long, value_parser = finite_f64, value_name = "PX", help_heading = "Algorithms")]
    pub iwcog_sigma: Option<f64>,
    /// ALG-3 iterations [default: 10].
    #[arg(long, value_name = "N", help_heading = "Algorithms")]
    pub iwcog_iterations: Option<u32>,
    /// ALG-4/5 exponent q [default: 2].
    #[arg(long, value_parser = finite_f64, value_name = "Q", help_heading = "Algorithms")]
    pub iwc_q: Option<f64>,
    /// ALG-4: weigh negative I' as zero instead of |I'|^q.
    #[arg(long, help_heading = "Algorithms")]
    pub iwc_clamp: bool,
    /// ALG-6 model sub-grid per pixel [default: 4].
    #[arg(long, value_name = "N", help_heading = "Algorithms")]
    pub fit_sub_grid: Option<u32>,
    /// ALG-6: fit the PSF width too.
    #[arg(long, help_heading = "Algorithms")]
    pub fit_sigma: bool,
}
