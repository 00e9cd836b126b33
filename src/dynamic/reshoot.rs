//! Cutting affected paths and reshooting their suffixes with their own random streams.
//!
//! The suffixes are traced in batches, in parallel, while the store (which is not shared
//! between threads) takes the previous batch's rays: cutting overlaps the first batch and
//! appending overlaps the next one. The store sees the same operations in the same order
//! whatever the thread count, so its keys do not depend on it. The slots it touches are
//! loaded a few paths ahead: the rays about to be cut, and the freed slots the appends
//! reuse (found otherwise through a chain of cache misses, see
//! [`PathStore::prefetch_slot_at`]).

use rayon::prelude::*;

use crate::dynamic::cuts::Cuts;
use crate::paths::{PathStore, RayKey, StoredRay};
use crate::photon::{PathStart, PhotonSettings, trace_batch_into};
use crate::shading::PreparedScene;

/// Paths traced by one parallel task.
const PATHS_PER_TASK: usize = 128;

/// Cut paths looked up per parallel task when the jobs are built.
const JOBS_PER_TASK: usize = 1024;

/// Jobs ahead whose rays the cut starts loading ([`PathStore::prefetch_ray`]), and rays
/// ahead whose reused slots the appends do ([`PathStore::prefetch_slot_at`]).
const CUT_PREFETCH_JOBS: usize = 8;
/// See [`CUT_PREFETCH_JOBS`].
const APPEND_PREFETCH_RAYS: usize = 24;

/// Tasks per batch: the store appends one batch while the next is traced.
const TASKS_PER_BATCH: usize = 32;

/// The rays a reshoot took out of the store and put in.
#[derive(Debug, Default)]
pub struct Reshot {
    /// Removed rays with the values they had (for removal from an index).
    pub removed: Vec<(RayKey, StoredRay)>,
    /// The new rays, keys with the values stored (the store need not be read again to
    /// index them).
    pub added: Vec<(RayKey, StoredRay)>,
}

impl Reshot {
    /// Rays replaced: removed plus added (what an index over the store must take out and
    /// put in).
    #[must_use]
    pub fn replaced(&self) -> usize {
        self.removed.len() + self.added.len()
    }
}

/// One path to reshoot: from bounce `cut` on, continuing from the kept ray `prefix`
/// (`None`: the whole path, light included).
struct Job {
    path: u32,
    cut: u32,
    /// Rays the cut removes.
    removed: u32,
    prefix: Option<StoredRay>,
}

/// What one task traced: per job, the light it left (meaningful when the whole path was
/// traced) and the end of its rays in `rays`.
struct Traced {
    ends: Vec<(u32, usize)>,
    rays: Vec<StoredRay>,
}

/// Cuts every path of `cuts` at its bounce and reshoots the suffix in `scene` (the edited
/// scene, accelerator updated): bounce 0 traces the path anew (light included), bounce
/// `b ≥ 1` continues from the kept ray `b − 1` as [`crate::photon::retrace_from`] does.
/// The kept rays' end instances are renumbered by `renumber` (traced-scene index →
/// edited-scene index; empty when indices did not shift) — every ray that ended on a
/// removed instance is among the cut ones.
pub fn reshoot(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    store: &mut PathStore,
    cuts: &Cuts,
    renumber: &[Option<u32>],
) -> Reshot {
    let renumbered = |e: u32| {
        if e == StoredRay::ESCAPED || renumber.is_empty() {
            return e;
        }
        let new = renumber.get(e as usize).copied().flatten();
        debug_assert!(new.is_some(), "a kept ray ended on removed instance {e}");
        new.unwrap_or(StoredRay::ESCAPED)
    };
    // Read every continuation ray before anything is cut, in parallel (each is a cache
    // miss or two in a store of 100,000s of rays); sizes for the outputs.
    let cut_list: Vec<(u32, u32)> = cuts.iter().collect();
    let jobs: Vec<Job> = cut_list
        .par_iter()
        .with_min_len(JOBS_PER_TASK)
        .map(|&(path, cut)| {
            let rays = &store.path(path).rays;
            let prefix = cut
                .checked_sub(1)
                .and_then(|b| rays.get(b as usize))
                .and_then(|&k| store.ray(k))
                .map(|r| StoredRay {
                    end_instance: renumbered(r.end_instance),
                    ..*r
                });
            // No kept ray to continue from (cannot happen for cuts within a path): the
            // whole path is traced instead, which is exact too.
            let cut = if prefix.is_some() { cut } else { 0 };
            let removed = rays.len().saturating_sub(cut as usize) as u32;
            Job {
                path,
                cut,
                removed,
                prefix,
            }
        })
        .collect();
    let removed_rays: usize = jobs.iter().map(|j| j.removed as usize).sum();
    let mut out = Reshot {
        removed: Vec::with_capacity(removed_rays),
        added: Vec::with_capacity(removed_rays + removed_rays / 8),
    };

    let trace_batch = |b: usize| -> Vec<Traced> {
        let batch = PATHS_PER_TASK * TASKS_PER_BATCH;
        let end = ((b + 1) * batch).min(jobs.len());
        jobs[(b * batch).min(end)..end]
            .par_chunks(PATHS_PER_TASK)
            .map(|task| {
                let starts: Vec<PathStart> = task
                    .iter()
                    .map(|job| match job.prefix {
                        Some(prefix) => PathStart::Resume {
                            index: job.path,
                            from_bounce: job.cut,
                            prefix,
                        },
                        None => PathStart::Emit(job.path),
                    })
                    .collect();
                let mut ends = Vec::with_capacity(task.len());
                let mut rays = Vec::with_capacity(task.len() * 4);
                trace_batch_into(scene, settings, &starts, &mut ends, &mut rays);
                Traced { ends, rays }
            })
            .collect()
    };
    let mut job_index = 0;
    // Where each removed ray was (in `out.removed`'s order): the appends reuse those slots,
    // last freed first — the `n`-th ray appended goes where `removed[len − 1 − n]` was (the
    // store does nothing else in between) — and load them ahead.
    let mut freed_at: Vec<usize> = Vec::with_capacity(removed_rays);
    let mut append = |store: &mut PathStore,
                      added: &mut Vec<(RayKey, StoredRay)>,
                      freed_at: &[usize],
                      traced: Vec<Traced>| {
        for task in traced {
            let mut start = 0;
            for (light, end) in task.ends {
                let job = &jobs[job_index];
                job_index += 1;
                // A resumed path keeps its light; a path traced anew sets it.
                if job.prefix.is_none() {
                    store.set_light(job.path, light);
                }
                let ahead = added.len() + APPEND_PREFETCH_RAYS;
                for n in ahead..ahead + (end - start) {
                    if let Some(i) = freed_at.len().checked_sub(n + 1) {
                        PathStore::prefetch_slot_at(freed_at[i]);
                    }
                }
                let rays = task.rays[start..end].iter().copied();
                store.append_rays_with_values(job.path, rays, added);
                start = end;
            }
        }
    };

    let batches = jobs.len().div_ceil(PATHS_PER_TASK * TASKS_PER_BATCH);
    // Cut (and renumber) while the first batch is traced, so that only rays of the traced
    // scene are renumbered.
    let (mut pending, ()) = rayon::join(
        || trace_batch(0),
        || {
            for (j, job) in jobs.iter().enumerate() {
                if let Some(ahead) = jobs.get(j + CUT_PREFETCH_JOBS) {
                    for &k in store
                        .path(ahead.path)
                        .rays
                        .get(ahead.cut as usize..)
                        .unwrap_or_default()
                    {
                        store.prefetch_ray(k);
                    }
                }
                let cut_keys = store
                    .path(job.path)
                    .rays
                    .get(job.cut as usize..)
                    .unwrap_or_default();
                freed_at.extend(cut_keys.iter().filter_map(|&k| store.slot_address(k)));
                store.truncate_path_into(job.path, job.cut as usize, &mut out.removed);
            }
            if !renumber.is_empty() {
                store.remap_end_instances(renumbered);
            }
        },
    );
    for b in 1..batches {
        let previous = std::mem::take(&mut pending);
        let (next, ()) = rayon::join(
            || trace_batch(b),
            || append(store, &mut out.added, &freed_at, previous),
        );
        pending = next;
    }
    append(store, &mut out.added, &freed_at, pending);
    debug_assert_eq!(job_index, jobs.len());
    out
}
