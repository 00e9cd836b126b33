//! A long run of incremental updates: the Cornell box's short block moves every frame for
//! many frames, and the run checks that the photon paths still equal a full retrace and
//! that memory stays flat: the live heap bytes (counted by this example's allocator) and
//! the resident set size (from `/proc/self/status` on Linux) at chosen frames, both read
//! before the check's own full retrace is allocated.
//!
//! ```text
//! cargo run --release --example long_run -- [PHOTONS] [FRAMES] [BUDGET_MIB]
//! ```
//!
//! Defaults: 20 000 photon paths, 1000 frames, the ray map's default budget (with a
//! smaller one, least recently used subtrees are collapsed to keep the map within it). The store is compared with a full retrace
//! at frames 1, 10, 100 and every 100th after; any difference ends the run with an error.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use raymap::engine::{Engine, EngineSettings};
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Affine3A, Vec3};
use raymap::photon::{PhotonSettings, trace_photons};
use raymap::shading::PreparedScene;

/// The system allocator, counting live heap bytes and their peak: the engine's own memory,
/// apart from what the allocator keeps mapped.
struct CountingAlloc;

static LIVE_BYTES: AtomicUsize = AtomicUsize::new(0);
static PEAK_BYTES: AtomicUsize = AtomicUsize::new(0);

fn count_alloc(bytes: usize) {
    let live = LIVE_BYTES.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK_BYTES.fetch_max(live, Ordering::Relaxed);
}

// SAFETY: every call is forwarded to `System` unchanged; only counters are updated.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            count_alloc(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            count_alloc(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE_BYTES.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            LIVE_BYTES.fetch_sub(layout.size(), Ordering::Relaxed);
            count_alloc(new_size);
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

/// Mebibytes.
fn mib(bytes: usize) -> f64 {
    bytes as f64 / f64::from(1u32 << 20)
}

/// Resident set size now and at its peak, KiB (`None` where /proc is not available).
fn rss_kib() -> Option<(u64, u64)> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let photons: u32 = match args.next() {
        Some(a) => a.parse().context("PHOTONS must be a whole number")?,
        None => 20_000,
    };
    let frames: u32 = match args.next() {
        Some(a) => a.parse().context("FRAMES must be a whole number")?,
        None => 1000,
    };
    let budget_mib: Option<usize> = match args.next() {
        Some(a) => Some(a.parse().context("BUDGET_MIB must be a whole number")?),
        None => None,
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.gltf");
    let scene = load_scene(&path, &LoadOptions::default())?;
    let mut settings = EngineSettings {
        photons: PhotonSettings {
            photons,
            ..PhotonSettings::default()
        },
        ..EngineSettings::default()
    };
    settings.ray_map.memory_budget_bytes = budget_mib.map(|m| m << 20);
    let mut engine = Engine::new(scene, settings)?;
    let block = engine.object_id("short_block")?;
    let rest = engine.scene().instances[engine.object_index(block)?].world_from_object;
    let start = Instant::now();
    let mut update_ms = Vec::with_capacity(frames as usize);
    for frame in 1..=frames {
        // Back and forth along x (±4 cm, period 40 frames) and a slow turn: the block
        // keeps crossing the same region, so the store keeps being cut and regrown there.
        let f = frame as f32;
        let pose = Affine3A::from_translation(Vec3::new(0.04 * (f * 0.157).sin(), 0.0, 0.0))
            * rest
            * Affine3A::from_rotation_y((0.5 * f).to_radians().sin() * 0.3);
        engine.set_transform(block, pose)?;
        let stats = engine.update()?;
        update_ms.push(stats.total_ms);
        let check = frame == 1 || frame == 10 || frame % 100 == 0;
        if check {
            // Memory first: the check below allocates a second store and scene.
            let (rss, peak) = rss_kib().unwrap_or((0, 0));
            let (live, live_peak) = (
                LIVE_BYTES.load(Ordering::Relaxed),
                PEAK_BYTES.load(Ordering::Relaxed),
            );
            let fresh = PreparedScene::new(engine.scene().clone());
            let store = trace_photons(&fresh, &engine.settings().photons);
            if let Some(d) = engine.store().first_difference(&store) {
                bail!("frame {frame}: the incremental store differs from a full retrace: {d:?}");
            }
            drop((fresh, store));
            let window = &update_ms[update_ms.len().saturating_sub(100)..];
            let mean = window.iter().sum::<f64>() / window.len() as f64;
            println!(
                "{}",
                serde_json::json!({
                    "frame": frame,
                    "equal_to_full_retrace": true,
                    "rss_mib": rss as f64 / 1024.0,
                    "peak_rss_mib": peak as f64 / 1024.0,
                    "heap_mib": mib(live),
                    "peak_heap_mib": mib(live_peak),
                    "rays": engine.store().ray_count(),
                    "map_references": engine.ray_map().reference_count(),
                    "map_nodes": engine.ray_map().node_count(),
                    "mean_update_ms_last_100": mean,
                    "elapsed_s": start.elapsed().as_secs_f64(),
                })
            );
        }
    }
    Ok(())
}
