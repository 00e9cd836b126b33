//! A short fuzz campaign (a fixed seed and case count, about 5 s on two cores): the mutation fuzzer of
//! `examples/fuzz` run through its supervisor and worker processes (this test binary
//! re-executes itself as the workers). Fails when any case panics, crashes, runs over
//! 10 s or 2 GiB, or reads outside its folder; the last line is
//! `fuzz: N passed, M failed`. See docs/fuzzing.md.

#[path = "../examples/fuzz/alloc.rs"]
mod alloc;
#[path = "../examples/fuzz/case.rs"]
mod case;
#[path = "../examples/fuzz/formats.rs"]
mod formats;
#[path = "../examples/fuzz/mutate.rs"]
mod mutate;
#[path = "../examples/fuzz/pipeline.rs"]
mod pipeline;
#[path = "../examples/fuzz/rng.rs"]
mod rng;
#[path = "../examples/fuzz/seeds.rs"]
mod seeds;
#[path = "../examples/fuzz/supervisor.rs"]
mod supervisor;
#[path = "../examples/fuzz/worker.rs"]
mod worker;

use std::path::PathBuf;

/// The campaign's seed.
const SEED: u64 = 0x5eed;
/// Cases run: a fixed count, so that the campaign is the same on every machine however
/// fast (about 5 s on two cores).
const CASES: u64 = 6_000;

fn main() {
    if worker::is_worker() {
        worker::main();
    }
    // A harness-less test: answer test listings, and run only when no filter excludes it.
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list") {
        if !args.iter().any(|a| a == "--ignored") {
            println!("fuzz: test");
        }
        return;
    }
    // libtest's filter rules, for the one test here: `--skip X` skips it when X is part of
    // its name, a filter selects it when the filter is part of its name (all of it with
    // `--exact`).
    let exact = args.iter().any(|a| a == "--exact");
    let matches = |f: &str| {
        if exact {
            f == "fuzz"
        } else {
            "fuzz".contains(f)
        }
    };
    let mut filters = Vec::new();
    let mut skipped = false;
    let mut rest = args.iter();
    while let Some(a) = rest.next() {
        if a == "--skip" {
            skipped |= rest.next().is_some_and(|f| matches(f));
        } else if [
            "--test-threads",
            "--color",
            "--format",
            "--logfile",
            "--shuffle-seed",
        ]
        .contains(&a.as_str())
        {
            rest.next();
        } else if !a.starts_with('-') {
            filters.push(a.as_str());
        }
    }
    if skipped || (!filters.is_empty() && !filters.iter().any(|f| matches(f))) {
        println!("fuzz: 0 passed, 0 failed (filtered out)");
        return;
    }
    if let Err(e) = formats::self_check() {
        println!("fuzz: harness self-check failed: {e}");
        println!("fuzz: 0 passed, 1 failed");
        std::process::exit(1);
    }
    let mut config = supervisor::Config::new(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    config.seed = SEED;
    config.seconds = None;
    config.cases = Some(CASES);
    config.workers = 2;
    let summary = supervisor::run(&config);
    for line in &summary.skipped {
        println!("{line}");
    }
    // The whole summary, failure groups included, for CI artifacts.
    let report = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-summary.json");
    if std::fs::write(&report, format!("{:#}\n", summary.to_json(&config))).is_ok() {
        println!(
            "fuzz: {} seeds; summary in {}",
            summary.seeds,
            report.display()
        );
    }
    println!("fuzz: {}", summary.counts_line());
    for g in &summary.groups {
        println!(
            "  [{}] x{} {}\n      first: case {} ({})\n      {}",
            g.class.name(),
            g.count,
            g.signature,
            g.first_case,
            g.description,
            g.detail
        );
    }
    if !summary.groups.is_empty() {
        println!(
            "replay one case (with debug assertions, as here): cargo run --profile fuzz --example fuzz -- --seed {SEED} --start K --cases 1 --workers 1 --out DIR"
        );
    }
    println!(
        "fuzz: {} passed, {} failed",
        summary.passed(),
        summary.failed()
    );
    std::process::exit(i32::from(summary.failed() > 0));
}
