//! A mutation fuzzer for the loader and the pipeline behind it.
//!
//! ```text
//! cargo run --release --example fuzz -- --cases 1000000 --seconds 3000 --out fuzz-out --json
//! ```
//!
//! Generates cases from the bundled scenes and animation files (and the glTF samples beside
//! the checkout, when present) by byte-level and structure-aware mutations, runs each in a
//! worker process (load, trace a few hundred photons, render 8 × 8 pixels; for animations
//! two frames through the engine) under a time limit (10 s) and a memory limit (2 GiB),
//! and counts panics, crashes, cases over time and over memory, and reads outside the case
//! folder. See docs/fuzzing.md.

mod alloc;
mod case;
mod formats;
mod mutate;
mod pipeline;
mod rng;
mod seeds;
mod supervisor;
mod worker;

use std::path::PathBuf;
use std::time::Duration;

use clap::Parser;

/// Mutation fuzzer for raymap's loader and pipeline (see docs/fuzzing.md).
#[derive(Debug, Parser)]
#[command(name = "fuzz")]
struct Args {
    /// Cases to run [default: 10000, or until --seconds].
    #[arg(long)]
    cases: Option<u64>,
    /// Stop starting cases after this many seconds.
    #[arg(long)]
    seconds: Option<f64>,
    /// Campaign seed: case K is generated from (seed, K) alone.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Index of the first case (with --cases 1, replays one case).
    #[arg(long, default_value_t = 0)]
    start: u64,
    /// Worker processes [default: one per core].
    #[arg(long)]
    workers: Option<usize>,
    /// Save failing cases (regenerated, each with a case.txt) in this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Per-case time limit, seconds.
    #[arg(long, default_value_t = 10.0)]
    time_limit: f64,
    /// Per-case memory limit (live heap), MiB.
    #[arg(long, default_value_t = 2048)]
    memory_limit_mib: u64,
    /// glTF samples used as extra seeds [default: ../shared/gltf-samples beside the
    /// checkout, if present].
    #[arg(long)]
    samples: Option<PathBuf>,
    /// Use the repository's scenes and animations only.
    #[arg(long)]
    no_samples: bool,
    /// Directory for the case files [default: a temporary directory, removed after].
    #[arg(long)]
    work: Option<PathBuf>,
    /// Write one JSON line per case (index, class, wall time, peak memory) to this file.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
}

fn main() {
    if worker::is_worker() {
        worker::main();
    }
    let a = Args::parse();
    if let Err(e) = formats::self_check() {
        eprintln!("error: harness self-check failed: {e}");
        std::process::exit(2);
    }
    let mut config = supervisor::Config::new(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    if !(a.time_limit.is_finite() && a.time_limit > 0.0) {
        eprintln!("error: --time-limit must be a positive number of seconds");
        std::process::exit(2);
    }
    config.seed = a.seed;
    config.start = a.start;
    config.cases = match (a.cases, a.seconds) {
        (None, None) => Some(10_000),
        (c, _) => c,
    };
    config.seconds = a.seconds;
    if let Some(w) = a.workers {
        config.workers = w.max(1);
    }
    config.out = a.out;
    config.time_limit = Duration::from_secs_f64(a.time_limit);
    config.memory_limit = (a.memory_limit_mib << 20) as usize;
    if a.no_samples {
        config.samples = None;
    } else if a.samples.is_some() {
        config.samples = a.samples;
    }
    config.work = a.work;
    config.log = a.log;
    config.progress = !a.quiet;
    let summary = supervisor::run(&config);
    for line in &summary.skipped {
        eprintln!("{line}");
    }
    eprintln!("fuzz: {}", summary.counts_line());
    for g in summary.groups.iter().take(40) {
        eprintln!(
            "  [{}] x{} {}\n      first: case {} ({})\n      {}",
            g.class.name(),
            g.count,
            g.signature,
            g.first_case,
            g.description,
            g.detail
        );
    }
    if a.json {
        println!("{:#}", summary.to_json(&config));
    }
    eprintln!(
        "fuzz: {} passed, {} failed",
        summary.passed(),
        summary.failed()
    );
    std::process::exit(i32::from(summary.failed() > 0));
}
