//! Cutting affected paths and reshooting their suffixes with their own random streams.

use rayon::prelude::*;

use crate::dynamic::search::Cuts;
use crate::paths::{PathStore, RayKey, StoredRay};
use crate::photon::{PhotonSettings, retrace_from, trace_path};
use crate::render::PreparedScene;

/// The rays a reshoot took out of the store and put in.
#[derive(Debug, Default)]
pub struct Reshot {
    /// Removed rays with the values they had (for removal from an index).
    pub removed: Vec<(RayKey, StoredRay)>,
    /// Keys of the new rays.
    pub added: Vec<RayKey>,
}

/// Cuts every path of `cuts` at its bounce and reshoots the suffix in `scene` (the edited
/// scene, accelerator updated): bounce 0 traces the path anew (light included), bounce
/// `b ≥ 1` calls [`retrace_from`] from the kept ray `b − 1`. Between cutting and
/// reshooting, the kept rays' end instances are renumbered by `renumber` (traced-scene
/// index → edited-scene index; empty when indices did not shift) — every ray that ended on
/// a removed instance is among the cut ones.
pub fn reshoot(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    store: &mut PathStore,
    cuts: &Cuts,
    renumber: &[Option<u32>],
) -> Reshot {
    let mut out = Reshot::default();
    // Cut first, so that only rays of the traced scene are renumbered.
    for (&path, &cut) in cuts {
        store.truncate_path_into(path, cut as usize, &mut out.removed);
    }
    if !renumber.is_empty() {
        store.remap_end_instances(|e| {
            let new = renumber.get(e as usize).copied().flatten();
            debug_assert!(new.is_some(), "a kept ray ended on removed instance {e}");
            new.unwrap_or(StoredRay::ESCAPED)
        });
    }
    // Reshoot in parallel; each path draws only from its own streams.
    let mut jobs: Vec<(u32, u32, Option<StoredRay>)> = Vec::with_capacity(cuts.len());
    for (&path, &cut) in cuts {
        let prefix = cut
            .checked_sub(1)
            .and_then(|b| store.path(path).rays.get(b as usize))
            .and_then(|&k| store.ray(k))
            .copied();
        if prefix.is_none() && cut > 0 {
            // No kept ray to continue from (cannot happen for cuts within a path): trace
            // the whole path instead, which is exact too.
            out.removed.extend(store.truncate_path(path, 0));
        }
        jobs.push((path, cut, prefix));
    }
    let traced: Vec<(u32, Option<u32>, Vec<StoredRay>)> = jobs
        .par_iter()
        .map(|&(path, cut, prefix)| match prefix {
            Some(prefix) => (
                path,
                None,
                retrace_from(scene, settings, path, cut, &prefix),
            ),
            None => {
                let (light, rays) = trace_path(scene, settings, path);
                (path, Some(light), rays)
            }
        })
        .collect();
    for (path, light, rays) in traced {
        if let Some(light) = light {
            store.set_light(path, light);
        }
        store.append_rays_into(path, rays, &mut out.added);
    }
    out
}
