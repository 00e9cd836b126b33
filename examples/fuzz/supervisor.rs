//! The supervisor: runs worker processes (this binary again, in worker mode), hands them
//! case indices, enforces the time limit, restarts workers that die, classifies every
//! case and sums up the campaign.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::alloc::{OVER_MEMORY_EXIT, OVER_MEMORY_MARKER};
use crate::case;
use crate::seeds::{self, Corpus};
use crate::worker::{WORKER_ENV, WorkerConfig};

/// A campaign's settings.
#[derive(Clone, Debug)]
pub struct Config {
    /// Campaign seed.
    pub seed: u64,
    /// First case index.
    pub start: u64,
    /// Number of cases (`None`: until `seconds`).
    pub cases: Option<u64>,
    /// Stop handing out cases after this many seconds.
    pub seconds: Option<f64>,
    /// Worker processes.
    pub workers: usize,
    /// Save every failing case here (regenerated, with a `case.txt`).
    pub out: Option<PathBuf>,
    /// Per-case time limit.
    pub time_limit: Duration,
    /// Per-worker live-heap limit, bytes.
    pub memory_limit: usize,
    /// The repository (scenes/, animations/).
    pub repo: PathBuf,
    /// The glTF samples directory (optional seeds).
    pub samples: Option<PathBuf>,
    /// Where case files are written (default: a fresh directory in /dev/shm, else in the
    /// temporary directory, removed after).
    pub work: Option<PathBuf>,
    /// Print progress to stderr every few seconds.
    pub progress: bool,
    /// Write one JSON line per case (index, class, time, peak memory) to this file.
    pub log: Option<PathBuf>,
}

impl Config {
    /// Defaults: seed 0, 10 s and 2 GiB per case, one worker per core, the seeds of the
    /// repository at `repo` and the glTF samples beside it (`../shared/gltf-samples`).
    #[must_use]
    pub fn new(repo: PathBuf) -> Config {
        let samples = repo.parent().map(|p| p.join("shared/gltf-samples"));
        Config {
            seed: 0,
            start: 0,
            cases: None,
            seconds: None,
            workers: std::thread::available_parallelism().map_or(2, |n| n.get()),
            out: None,
            time_limit: Duration::from_secs(10),
            memory_limit: 2 << 30,
            repo,
            samples,
            work: None,
            progress: true,
            log: None,
        }
    }
}

/// How a case ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Class {
    /// The scene (and animation) loaded and rendered.
    LoadedOk,
    /// The library refused the input with an error.
    CleanError,
    /// A panic.
    Panic,
    /// The worker died without the memory marker (abort, signal, stack overflow).
    Crash,
    /// Over the time limit (the worker was killed).
    OverTime,
    /// Over the memory limit.
    OverMemory,
    /// A file outside the case folder was read (a canary opened, a FIFO opened, or a
    /// hostile URI accepted).
    ReadOutside,
    /// The harness itself failed (could not write a case or start a worker).
    Harness,
}

impl Class {
    /// snake_case name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Class::LoadedOk => "loaded_ok",
            Class::CleanError => "clean_error",
            Class::Panic => "panic",
            Class::Crash => "crash",
            Class::OverTime => "over_time",
            Class::OverMemory => "over_memory",
            Class::ReadOutside => "read_outside",
            Class::Harness => "harness_error",
        }
    }

    /// True for the classes that fail a campaign.
    #[must_use]
    pub fn is_failure(self) -> bool {
        !matches!(self, Class::LoadedOk | Class::CleanError)
    }
}

/// Failing cases with the same signature.
#[derive(Clone, Debug)]
pub struct Group {
    /// The class.
    pub class: Class,
    /// What the cases share (normalised message, location, mutation).
    pub signature: String,
    /// How many cases.
    pub count: u64,
    /// The first case's index.
    pub first_case: u64,
    /// The first case's seed and mutations.
    pub description: String,
    /// The first case's message.
    pub detail: String,
}

/// A campaign's results.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// Cases run.
    pub cases: u64,
    /// Cases per class.
    pub counts: HashMap<Class, u64>,
    /// Of `ReadOutside`: canary reads, hostile URIs accepted, FIFOs opened.
    pub canary_reads: u64,
    /// Hostile URIs that loaded without error.
    pub hostile_accepted: u64,
    /// FIFOs opened for reading.
    pub fifo_opened: u64,
    /// Highest live-heap peak of a case that finished, bytes.
    pub max_peak_bytes: u64,
    /// Longest case (wall time, as the supervisor saw it), ms.
    pub max_case_ms: f64,
    /// Workers started after a death.
    pub worker_restarts: u64,
    /// Wall time, seconds.
    pub elapsed_s: f64,
    /// Failure groups, largest first.
    pub groups: Vec<Group>,
    /// Seed sources not found.
    pub skipped: Vec<String>,
    /// Seeds in the corpus.
    pub seeds: usize,
}

impl Summary {
    /// Cases of class `c`.
    #[must_use]
    pub fn count(&self, c: Class) -> u64 {
        self.counts.get(&c).copied().unwrap_or(0)
    }

    /// Cases that failed.
    #[must_use]
    pub fn failed(&self) -> u64 {
        self.counts
            .iter()
            .filter(|(c, _)| c.is_failure())
            .map(|(_, n)| n)
            .sum()
    }

    /// Cases that passed (loaded or refused cleanly).
    #[must_use]
    pub fn passed(&self) -> u64 {
        self.cases - self.failed()
    }

    /// One line of counts.
    #[must_use]
    pub fn counts_line(&self) -> String {
        format!(
            "{} cases in {:.1} s ({:.0}/s): loaded ok {}, clean errors {}, panics {}, crashes {}, over time {}, over memory {}, reads outside {} (canary reads {}, hostile URIs accepted {}, FIFOs opened {}); max peak {:.1} MiB, max case {:.0} ms",
            self.cases,
            self.elapsed_s,
            self.cases as f64 / self.elapsed_s.max(1e-9),
            self.count(Class::LoadedOk),
            self.count(Class::CleanError),
            self.count(Class::Panic),
            self.count(Class::Crash),
            self.count(Class::OverTime),
            self.count(Class::OverMemory),
            self.count(Class::ReadOutside),
            self.canary_reads,
            self.hostile_accepted,
            self.fifo_opened,
            self.max_peak_bytes as f64 / f64::from(1 << 20),
            self.max_case_ms,
        )
    }

    /// The summary as JSON (`--json`).
    #[must_use]
    pub fn to_json(&self, config: &Config) -> Value {
        json!({
            "seed": config.seed,
            "start": config.start,
            "cases": self.cases,
            "seeds": self.seeds,
            "skipped_seeds": self.skipped,
            "workers": config.workers,
            "time_limit_s": config.time_limit.as_secs_f64(),
            "memory_limit_bytes": config.memory_limit,
            "elapsed_s": self.elapsed_s,
            "cases_per_s": self.cases as f64 / self.elapsed_s.max(1e-9),
            "passed": self.passed(),
            "failed": self.failed(),
            "loaded_ok": self.count(Class::LoadedOk),
            "clean_errors": self.count(Class::CleanError),
            "panics": self.count(Class::Panic),
            "crashes": self.count(Class::Crash),
            "over_time": self.count(Class::OverTime),
            "over_memory": self.count(Class::OverMemory),
            "read_outside": self.count(Class::ReadOutside),
            "read_outside_canary_reads": self.canary_reads,
            "read_outside_hostile_uri_accepted": self.hostile_accepted,
            "read_outside_fifo_opened": self.fifo_opened,
            "harness_errors": self.count(Class::Harness),
            "max_peak_bytes": self.max_peak_bytes,
            "max_case_ms": self.max_case_ms,
            "worker_restarts": self.worker_restarts,
            "failure_groups": self.groups.iter().map(|g| json!({
                "class": g.class.name(),
                "signature": g.signature,
                "count": g.count,
                "first_case": g.first_case,
                "description": g.description,
                "detail": g.detail,
            })).collect::<Vec<_>>(),
        })
    }
}

/// A running worker process.
struct Worker {
    child: Child,
    stdin: ChildStdin,
    lines: Receiver<String>,
    stderr: Arc<Mutex<Vec<u8>>>,
    stderr_thread: Option<std::thread::JoinHandle<()>>,
}

/// Bytes of a worker's stderr kept for crash reports.
const STDERR_TAIL: usize = 8192;

impl Worker {
    fn spawn(config: &WorkerConfig) -> std::io::Result<Worker> {
        let exe = std::env::current_exe()?;
        let mut child = Command::new(exe)
            .env(WORKER_ENV, config.to_json())
            .env("RUST_BACKTRACE", "0")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let (Some(stdin), Some(stdout), Some(mut stderr)) =
            (child.stdin.take(), child.stdout.take(), child.stderr.take())
        else {
            return Err(std::io::Error::other("worker pipes missing"));
        };
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let tail = Arc::new(Mutex::new(Vec::new()));
        let keep = Arc::clone(&tail);
        let stderr_thread = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = stderr.read(&mut buf) {
                if n == 0 {
                    break;
                }
                let mut t = keep.lock().unwrap_or_else(|e| e.into_inner());
                t.extend_from_slice(&buf[..n]);
                if t.len() > 2 * STDERR_TAIL {
                    let cut = t.len() - STDERR_TAIL;
                    t.drain(..cut);
                }
            }
        });
        let mut w = Worker {
            child,
            stdin,
            lines,
            stderr: tail,
            stderr_thread: Some(stderr_thread),
        };
        match w.lines.recv_timeout(Duration::from_secs(120)) {
            Ok(l) if l == "ready" => Ok(w),
            _ => {
                let _ = w.child.kill();
                let _ = w.child.wait();
                Err(std::io::Error::other(format!(
                    "worker did not start: {}",
                    w.stderr_text()
                )))
            }
        }
    }

    fn stderr_text(&mut self) -> String {
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
        let t = self.stderr.lock().unwrap_or_else(|e| e.into_inner());
        let text = String::from_utf8_lossy(&t);
        let start = text.len().saturating_sub(STDERR_TAIL);
        let start = (start..text.len())
            .find(|&i| text.is_char_boundary(i))
            .unwrap_or(0);
        text[start..].trim().to_string()
    }
}

/// One classified case.
struct Outcome {
    class: Class,
    /// The case's seed and mutations, when the worker reported them.
    description: Option<String>,
    detail: String,
    peak_bytes: u64,
    wall_ms: f64,
    canary: bool,
    accepted: bool,
    fifo: bool,
}

/// Replaces digit runs, with their sign, by `N` (so messages that differ only in numbers
/// group).
fn normalise(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut in_digits = false;
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '-' && !in_digits && chars.peek().is_some_and(char::is_ascii_digit) {
            continue;
        }
        if c.is_ascii_digit() {
            if !in_digits {
                out.push('N');
            }
            in_digits = true;
        } else {
            in_digits = false;
            out.push(c);
        }
    }
    out
}

/// The kind of a mutation note: its text up to the first number or `=`, normalised.
fn mutation_kind(note: &str) -> String {
    let cut = note.find(['=', '"']).unwrap_or(note.len()).min(90);
    let cut = (0..=cut)
        .rev()
        .find(|&i| note.is_char_boundary(i))
        .unwrap_or(0);
    normalise(note[..cut].trim())
}

/// The grouping signature of a failing case.
fn signature(class: Class, detail: &str, c: &case::Case, root: &str) -> String {
    // The note most likely to explain a death: a bomb, a device, a hostile URI, growth.
    const LIKELY: &[&str] = &[
        "bomb",
        "/dev/zero",
        "hostile",
        "instances",
        "grow",
        "chain",
        "sparse",
    ];
    let first_note = LIKELY
        .iter()
        .find_map(|k| c.draft.notes.iter().find(|n| n.contains(k)))
        .or(c.draft.notes.first())
        .map_or("", String::as_str);
    match class {
        Class::Panic => {
            let (msg, at) = detail.rsplit_once(" (at ").unwrap_or((detail, ""));
            let msg: String = normalise(msg).chars().take(100).collect();
            format!("panic at {} {msg}", at.trim_end_matches(')'))
        }
        Class::Crash => {
            let line = detail.lines().next().unwrap_or("");
            format!(
                "crash: {}",
                normalise(line).chars().take(120).collect::<String>()
            )
        }
        Class::ReadOutside => {
            let uris: Vec<String> = c
                .draft
                .hostile
                .iter()
                .map(|u| u.replace(root, "<case root>"))
                .collect();
            let how = detail.split(':').next().unwrap_or("");
            format!("read outside ({how}) via {}", uris.join(", "))
        }
        Class::OverTime | Class::OverMemory => {
            format!("{}: {}", class.name(), mutation_kind(first_note))
        }
        _ => class.name().to_string(),
    }
}

/// Classifies a worker's result line.
fn classify_line(line: &str, wall_ms: f64) -> Outcome {
    let v: Value = serde_json::from_str(line).unwrap_or(Value::Null);
    let detail = v["detail"].as_str().unwrap_or("").to_string();
    let canaries: Vec<&str> = v["canary_reads"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    let fifo = v["fifo_opened"].as_bool().unwrap_or(false);
    let hostile = v["hostile"].as_array().is_some_and(|a| !a.is_empty());
    let outcome = v["outcome"].as_str().unwrap_or("");
    let accepted = outcome == "ok" && hostile;
    let (class, detail) = match outcome {
        "panic" => (Class::Panic, detail),
        _ if !canaries.is_empty() => (
            Class::ReadOutside,
            format!(
                "canary read: {} opened; the case ended: {outcome}: {detail}",
                canaries.join(", ")
            ),
        ),
        _ if fifo => (
            Class::ReadOutside,
            format!(
                "FIFO opened: the loader opened a FIFO for reading; the case ended: {outcome}: {detail}"
            ),
        ),
        "ok" if hostile => (
            Class::ReadOutside,
            format!("hostile URI accepted: loaded without error: {detail}"),
        ),
        "ok" => (Class::LoadedOk, detail),
        "error" => (Class::CleanError, detail),
        _ => (Class::Harness, format!("bad result line: {line}")),
    };
    Outcome {
        class,
        description: v["description"].as_str().map(str::to_owned),
        detail,
        peak_bytes: v["peak_bytes"].as_u64().unwrap_or(0),
        wall_ms,
        canary: !canaries.is_empty(),
        accepted,
        fifo,
    }
}

/// Shared campaign state.
struct Shared {
    log: Option<Mutex<std::io::BufWriter<std::fs::File>>>,
    summary: Mutex<Summary>,
    groups: Mutex<HashMap<String, Group>>,
    saved: Mutex<HashMap<String, u32>>,
}

/// Records one case's outcome (and saves it when it failed and `--out` is set); `root` is
/// the root of the worker that ran it.
fn record(shared: &Shared, config: &Config, corpus: &Corpus, root: &Path, index: u64, o: Outcome) {
    if let Some(log) = &shared.log {
        let line = json!({"index": index, "class": o.class.name(), "wall_ms": o.wall_ms,
            "peak_bytes": o.peak_bytes, "description": o.description, "detail": o.detail});
        let mut f = log.lock().unwrap_or_else(|e| e.into_inner());
        let _ = writeln!(f, "{line}");
    }
    {
        let mut s = shared.summary.lock().unwrap_or_else(|e| e.into_inner());
        s.cases += 1;
        *s.counts.entry(o.class).or_insert(0) += 1;
        if o.class == Class::ReadOutside {
            s.canary_reads += u64::from(o.canary);
            s.fifo_opened += u64::from(o.fifo && !o.canary);
            s.hostile_accepted += u64::from(o.accepted && !o.canary && !o.fifo);
        }
        s.max_peak_bytes = s.max_peak_bytes.max(o.peak_bytes);
        s.max_case_ms = s.max_case_ms.max(o.wall_ms);
    }
    if !o.class.is_failure() {
        return;
    }
    let c = case::generate(corpus, config.seed, index, root);
    let sig = signature(o.class, &o.detail, &c, &root.display().to_string());
    let first = {
        let mut groups = shared.groups.lock().unwrap_or_else(|e| e.into_inner());
        let g = groups.entry(sig.clone()).or_insert_with(|| Group {
            class: o.class,
            signature: sig.clone(),
            count: 0,
            first_case: index,
            description: c.describe(),
            detail: o.detail.clone(),
        });
        g.count += 1;
        if index < g.first_case {
            g.first_case = index;
            g.description = c.describe();
            g.detail = o.detail.clone();
        }
        g.count == 1
    };
    if config.progress && first {
        eprintln!("fuzz: new failure [{}] case {index}: {sig}", o.class.name());
    }
    if let Some(out) = &config.out {
        let mut saved = shared.saved.lock().unwrap_or_else(|e| e.into_inner());
        let total: u32 = saved.values().sum();
        let n = saved.entry(sig.clone()).or_insert(0);
        if *n >= 10 || total >= 2000 {
            return;
        }
        *n += 1;
        drop(saved);
        let dir = out.join(format!("{index}-{}", o.class.name()));
        let _ = std::fs::remove_dir_all(&dir);
        let c = case::generate(corpus, config.seed, index, &dir);
        if c.write(&dir).is_ok() {
            let text = format!(
                "case {index} of seed {seed}\nclass: {class}\nsignature: {sig}\nmutations: {desc}\ndetail: {detail}\nfiles: {folder}\nreplay: cargo run --profile fuzz --example fuzz -- --seed {seed} --start {index} --cases 1 --workers 1 (--profile fuzz keeps debug assertions; --release works for every other class)\n",
                seed = config.seed,
                class = o.class.name(),
                desc = c.describe(),
                detail = o.detail,
                folder = case::Case::folder(&dir).display(),
            );
            let _ = std::fs::write(dir.join("case.txt"), text);
        }
    }
}

/// Runs a campaign.
#[must_use]
pub fn run(config: &Config) -> Summary {
    let start = Instant::now();
    // Regenerating a case may catch a mutation's panic: keep those quiet.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !crate::mutate::generating() {
            default_hook(info);
        }
    }));
    let corpus = seeds::load(&config.repo, config.samples.as_deref());
    let (work, temporary) = match &config.work {
        Some(w) => (w.clone(), false),
        None => {
            // Memory-backed when there is one: cases write and remove files all the time.
            let shm = Path::new("/dev/shm");
            let base = if shm.is_dir() {
                shm.to_path_buf()
            } else {
                std::env::temp_dir()
            };
            (
                base.join(format!("raymap-fuzz-{}", std::process::id())),
                true,
            )
        }
    };
    let _ = std::fs::create_dir_all(&work);
    let work = work.canonicalize().unwrap_or(work);
    if let Some(out) = &config.out {
        let _ = std::fs::create_dir_all(out);
    }
    let shared = Shared {
        log: config
            .log
            .as_ref()
            .and_then(|p| std::fs::File::create(p).ok())
            .map(|f| Mutex::new(std::io::BufWriter::new(f))),
        summary: Mutex::new(Summary {
            skipped: corpus.skipped.clone(),
            seeds: corpus.seeds.len(),
            ..Summary::default()
        }),
        groups: Mutex::new(HashMap::new()),
        saved: Mutex::new(HashMap::new()),
    };
    let next = AtomicU64::new(config.start);
    let end = config
        .cases
        .map_or(u64::MAX, |n| config.start.saturating_add(n));
    let deadline = config.seconds.map(|s| start + Duration::from_secs_f64(s));
    let finished = std::sync::atomic::AtomicBool::new(false);
    std::thread::scope(|s| {
        // Progress.
        if config.progress {
            s.spawn(|| {
                let mut last = Instant::now();
                while !finished.load(Ordering::Relaxed) {
                    std::thread::sleep(Duration::from_millis(100));
                    if last.elapsed() >= Duration::from_secs(5) {
                        last = Instant::now();
                        let mut sum = shared
                            .summary
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .clone();
                        sum.elapsed_s = start.elapsed().as_secs_f64();
                        eprintln!("fuzz: {}", sum.counts_line());
                    }
                }
            });
        }
        let slots: Vec<_> = (0..config.workers.max(1))
            .map(|slot| {
                let worker_config = WorkerConfig {
                    seed: config.seed,
                    root: case::root(&work, slot),
                    repo: config.repo.clone(),
                    samples: config.samples.clone(),
                    memory_limit: config.memory_limit,
                };
                let (shared, corpus, next) = (&shared, &corpus, &next);
                s.spawn(move || {
                    let root = worker_config.root.clone();
                    let mut worker: Option<Worker> = None;
                    let mut started = 0u64;
                    loop {
                        if deadline.is_some_and(|d| Instant::now() >= d) {
                            break;
                        }
                        let index = next.fetch_add(1, Ordering::Relaxed);
                        if index >= end {
                            break;
                        }
                        if worker.is_none() {
                            match Worker::spawn(&worker_config) {
                                Ok(w) => {
                                    started += 1;
                                    worker = Some(w);
                                }
                                Err(e) => {
                                    let o = Outcome {
                                        class: Class::Harness,
                                        description: None,
                                        detail: e.to_string(),
                                        peak_bytes: 0,
                                        wall_ms: 0.0,
                                        canary: false,
                                        accepted: false,
                                        fifo: false,
                                    };
                                    record(shared, config, corpus, &root, index, o);
                                    break;
                                }
                            }
                        }
                        let Some(w) = worker.as_mut() else { break };
                        let t = Instant::now();
                        let sent = writeln!(w.stdin, "{index}").and_then(|()| w.stdin.flush());
                        let reply = if sent.is_ok() {
                            w.lines.recv_timeout(config.time_limit)
                        } else {
                            Err(RecvTimeoutError::Disconnected)
                        };
                        let wall_ms = t.elapsed().as_secs_f64() * 1e3;
                        let outcome = match reply {
                            Ok(line) => classify_line(&line, wall_ms),
                            Err(RecvTimeoutError::Timeout) => {
                                let _ = w.child.kill();
                                let _ = w.child.wait();
                                worker = None;
                                Outcome {
                                    class: Class::OverTime,
                                    description: None,
                                    detail: format!(
                                        "over the {:.0} s time limit: killed",
                                        config.time_limit.as_secs_f64()
                                    ),
                                    peak_bytes: 0,
                                    wall_ms,
                                    canary: false,
                                    accepted: false,
                                    fifo: false,
                                }
                            }
                            Err(RecvTimeoutError::Disconnected) => {
                                let status = w.child.wait();
                                let text = w.stderr_text();
                                worker = None;
                                let code = status.as_ref().ok().and_then(|s| s.code());
                                let signal = status.as_ref().ok().and_then(|s| s.signal());
                                let (class, detail) = if code == Some(OVER_MEMORY_EXIT)
                                    || text.contains(OVER_MEMORY_MARKER)
                                {
                                    let line = text
                                        .lines()
                                        .rfind(|l| l.contains(OVER_MEMORY_MARKER))
                                        .unwrap_or("");
                                    (Class::OverMemory, line.to_string())
                                } else {
                                    let last: Vec<&str> = text.lines().rev().take(3).collect();
                                    let last: Vec<&str> = last.into_iter().rev().collect();
                                    let how = match (signal, code) {
                                        (Some(sig), _) => format!("killed by signal {sig}"),
                                        (None, Some(c)) => format!("exit status {c}"),
                                        _ => "died".into(),
                                    };
                                    (Class::Crash, format!("{how}: {}", last.join(" | ")))
                                };
                                Outcome {
                                    class,
                                    description: None,
                                    detail,
                                    peak_bytes: 0,
                                    wall_ms,
                                    canary: false,
                                    accepted: false,
                                    fifo: false,
                                }
                            }
                        };
                        record(shared, config, corpus, &root, index, outcome);
                    }
                    if let Some(mut w) = worker.take() {
                        drop(w.stdin);
                        if w.child.wait().is_err() {
                            let _ = w.child.kill();
                        }
                    }
                    started.saturating_sub(1)
                })
            })
            .collect();
        let restarts: u64 = slots.into_iter().map(|h| h.join().unwrap_or(0)).sum();
        finished.store(true, Ordering::Relaxed);
        shared
            .summary
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .worker_restarts = restarts;
    });
    if temporary {
        let _ = std::fs::remove_dir_all(&work);
    }
    let mut summary = shared
        .summary
        .into_inner()
        .unwrap_or_else(|e| e.into_inner());
    summary.elapsed_s = start.elapsed().as_secs_f64();
    let mut groups: Vec<Group> = shared
        .groups
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_values()
        .collect();
    groups.sort_by(|a, b| (a.class, b.count, a.first_case).cmp(&(b.class, a.count, b.first_case)));
    summary.groups = groups;
    summary
}
