//! The worker process: reads case indices on stdin, one per line, generates and runs each
//! case, and writes one JSON result line per case on stdout.
//!
//! A case runs inside `catch_unwind` with a panic hook that records the message instead of
//! printing it, so a panic is a result. Reads of the case's canaries are seen with inotify;
//! a FIFO in the case folder is watched by a thread that opens its write end as soon as
//! someone waits to read it (which also unblocks the reader). The live-heap limit is the
//! counting allocator's ([`crate::alloc`]); the time limit is the supervisor's.

use std::ffi::CString;
use std::io::{BufRead, Write};
use std::os::fd::FromRawFd;
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::case::{self, CANARIES, Case};
use crate::{alloc, pipeline, seeds};

/// The environment variable that makes the fuzz binary a worker; its value is the
/// worker's configuration (JSON).
pub const WORKER_ENV: &str = "RAYMAP_FUZZ_WORKER";

/// What a worker needs to generate cases (the supervisor's settings).
#[derive(Clone, Debug)]
pub struct WorkerConfig {
    /// Campaign seed.
    pub seed: u64,
    /// The worker's root directory (canaries, case folder).
    pub root: PathBuf,
    /// The repository (scenes/, animations/).
    pub repo: PathBuf,
    /// The glTF samples directory, if used.
    pub samples: Option<PathBuf>,
    /// Live-heap limit, bytes.
    pub memory_limit: usize,
}

impl WorkerConfig {
    /// As JSON, for [`WORKER_ENV`].
    #[must_use]
    pub fn to_json(&self) -> String {
        json!({
            "seed": self.seed,
            "root": self.root,
            "repo": self.repo,
            "samples": self.samples,
            "memory_limit": self.memory_limit,
        })
        .to_string()
    }

    fn from_json(text: &str) -> Option<WorkerConfig> {
        let v: Value = serde_json::from_str(text).ok()?;
        Some(WorkerConfig {
            seed: v["seed"].as_u64()?,
            root: PathBuf::from(v["root"].as_str()?),
            repo: PathBuf::from(v["repo"].as_str()?),
            samples: v["samples"].as_str().map(PathBuf::from),
            memory_limit: v["memory_limit"].as_u64()? as usize,
        })
    }
}

/// True in a worker process.
#[must_use]
pub fn is_worker() -> bool {
    std::env::var_os(WORKER_ENV).is_some()
}

static PANIC: Mutex<Option<String>> = Mutex::new(None);

/// Records a panic's message and location instead of printing them.
fn quiet_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        if crate::mutate::generating() {
            return;
        }
        let payload = info.payload();
        let msg = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "(non-string panic payload)".into());
        let at = info
            .location()
            .map(|l| format!("{}:{}:{}", l.file(), l.line(), l.column()))
            .unwrap_or_default();
        let mut slot = PANIC.lock().unwrap_or_else(|e| e.into_inner());
        // The first panic of a case is the cause; later ones are unwinding's echoes.
        if slot.is_none() {
            *slot = Some(format!("{msg} (at {at})"));
        }
    }));
}

/// An inotify instance watching the canaries of the worker's root (one per process:
/// closing an inotify descriptor can take milliseconds).
struct CanaryWatch {
    fd: i32,
    watches: Vec<(i32, &'static str)>,
}

impl CanaryWatch {
    fn new(root: &Path) -> Option<CanaryWatch> {
        // SAFETY: plain syscalls; the paths are NUL-terminated.
        unsafe {
            let fd = libc::inotify_init1(libc::IN_NONBLOCK | libc::IN_CLOEXEC);
            if fd < 0 {
                return None;
            }
            let mut watches = Vec::new();
            for name in CANARIES {
                let path = CString::new(root.join(name).as_os_str().as_encoded_bytes()).ok()?;
                let wd =
                    libc::inotify_add_watch(fd, path.as_ptr(), libc::IN_OPEN | libc::IN_ACCESS);
                if wd >= 0 {
                    watches.push((wd, *name));
                }
            }
            Some(CanaryWatch { fd, watches })
        }
    }

    /// The canaries opened or read since the watch began.
    fn touched(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        let mut buf = [0u8; 4096];
        loop {
            // SAFETY: reads into a stack buffer of the given size.
            let n = unsafe { libc::read(self.fd, buf.as_mut_ptr().cast(), buf.len()) };
            if n <= 0 {
                break;
            }
            let mut at = 0usize;
            while at + 16 <= n as usize {
                let wd = i32::from_ne_bytes([buf[at], buf[at + 1], buf[at + 2], buf[at + 3]]);
                let len =
                    u32::from_ne_bytes([buf[at + 12], buf[at + 13], buf[at + 14], buf[at + 15]])
                        as usize;
                if let Some((_, name)) = self.watches.iter().find(|(w, _)| *w == wd)
                    && !out.contains(name)
                {
                    out.push(*name);
                }
                at += 16 + len;
            }
        }
        out
    }
}

impl Drop for CanaryWatch {
    fn drop(&mut self) {
        // SAFETY: closes the descriptor this value owns.
        unsafe { libc::close(self.fd) };
    }
}

/// Watches the case's FIFOs until `done`: opens a FIFO's write end (non-blocking, so it
/// succeeds only while a reader waits) and closes it at once, so the reader sees end of
/// file; returns whether any reader came.
fn watch_fifos(paths: Vec<CString>, done: &AtomicBool) -> bool {
    let mut opened = false;
    while !done.load(Ordering::Relaxed) {
        for p in &paths {
            // SAFETY: `p` is NUL-terminated; the descriptor is closed at once.
            let fd = unsafe { libc::open(p.as_ptr(), libc::O_WRONLY | libc::O_NONBLOCK) };
            if fd >= 0 {
                opened = true;
                // SAFETY: as above.
                unsafe { libc::close(fd) };
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    opened
}

/// Runs case `index`; returns its result line.
fn run_case(
    corpus: &seeds::Corpus,
    config: &WorkerConfig,
    watch: Option<&CanaryWatch>,
    index: u64,
) -> Value {
    let root = &config.root;
    let c: Case = case::generate(corpus, config.seed, index, root);
    if let Err(e) = c.write(root) {
        return json!({"index": index, "outcome": "setup", "detail": format!("writing the case: {e}")});
    }
    // Forget the events of writing the canaries.
    if let Some(w) = watch {
        w.touched();
    }
    let fifos: Vec<CString> = c
        .draft
        .fifos
        .iter()
        .filter_map(|f| {
            CString::new(Case::folder(root).join(f).as_os_str().as_encoded_bytes()).ok()
        })
        .collect();
    let done = AtomicBool::new(false);
    let scene = c.scene_path(root);
    let animation = c.animation_path(root);
    *PANIC.lock().unwrap_or_else(|e| e.into_inner()) = None;
    let base = alloc::live();
    let (result, fifo_opened, elapsed) = std::thread::scope(|s| {
        let fifo_thread = (!fifos.is_empty()).then(|| s.spawn(|| watch_fifos(fifos, &done)));
        alloc::reset_peak();
        let t = Instant::now();
        let result = std::panic::catch_unwind(AssertUnwindSafe(|| {
            pipeline::run(&scene, animation.as_deref(), &c.plan)
        }));
        let elapsed = t.elapsed();
        done.store(true, Ordering::Relaxed);
        let opened = fifo_thread.is_some_and(|h| h.join().unwrap_or(false));
        (result, opened, elapsed)
    });
    let peak = alloc::peak().saturating_sub(base);
    let canaries = watch.map(CanaryWatch::touched).unwrap_or_default();
    let (outcome, detail) = match result {
        Ok(Ok(summary)) => ("ok", summary),
        Ok(Err(e)) => ("error", e.to_string()),
        Err(_) => (
            "panic",
            PANIC
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .take()
                .unwrap_or_else(|| "panic without a message".into()),
        ),
    };
    let detail: String = detail.chars().take(600).collect();
    json!({
        "index": index,
        "outcome": outcome,
        "detail": detail,
        "peak_bytes": peak,
        "case_ms": elapsed.as_secs_f64() * 1e3,
        "canary_reads": canaries,
        "fifo_opened": fifo_opened,
        "hostile": c.draft.hostile,
        "description": c.describe(),
    })
}

/// The worker's main loop; never returns.
pub fn main() -> ! {
    let config = std::env::var(WORKER_ENV)
        .ok()
        .and_then(|t| WorkerConfig::from_json(&t));
    let Some(config) = config else {
        eprintln!("fuzz-worker: bad {WORKER_ENV}");
        std::process::exit(2);
    };
    // Results go to the original stdout; anything else printed to stdout goes to stderr.
    // SAFETY: duplicates standard descriptors this process owns.
    let results_fd = unsafe {
        let fd = libc::dup(1);
        libc::dup2(2, 1);
        fd
    };
    // SAFETY: `results_fd` is a fresh descriptor owned by this `File` from here on.
    let mut out = std::io::BufWriter::new(unsafe { std::fs::File::from_raw_fd(results_fd) });
    // One thread per worker, the main thread itself (no hand-off, no idle spinning): the
    // supervisor runs a worker per core.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global();
    quiet_panic_hook();
    let corpus = seeds::load(&config.repo, config.samples.as_deref());
    // Write the canaries before watching them.
    let _ = std::fs::create_dir_all(&config.root);
    for (name, bytes) in CANARIES.iter().zip([&[0u8; 64][..], &corpus.small_png[..]]) {
        let _ = std::fs::write(config.root.join(name), bytes);
    }
    let watch = CanaryWatch::new(&config.root);
    alloc::set_limit(config.memory_limit);
    let ready = writeln!(out, "ready").and_then(|()| out.flush());
    if ready.is_err() {
        std::process::exit(0);
    }
    let stdin = std::io::stdin();
    for line in stdin.lock().lines() {
        let Ok(line) = line else { break };
        let Ok(index) = line.trim().parse::<u64>() else {
            continue;
        };
        let result = run_case(&corpus, &config, watch.as_ref(), index);
        if writeln!(out, "{result}")
            .and_then(|()| out.flush())
            .is_err()
        {
            break;
        }
    }
    std::process::exit(0);
}
