//! Re-evaluating photon emission after the light set changed.
//!
//! Path `i` picks its light from the power CDF over all lights and carries
//! `Φ_l / (N · p_l)`, so a change of one light's power moves every path's selection
//! probability (and possibly its light). When the light list or its distribution changed
//! in any bit, every path's emission is evaluated again; otherwise only the paths of the
//! lights whose own emission inputs changed. A path whose emitted ray (origin, direction,
//! power) differs in any bit is reshot whole; one whose only difference is its light index
//! is relabelled. Cost: one [`emit_photon`] per checked path (no ray casts) — about as much
//! as the emission part of a full trace.

use std::collections::HashSet;

use rayon::prelude::*;

use crate::paths::PathStore;
use crate::photon::{NO_LIGHT, PhotonSettings, emit_photon};
use crate::scene::{Light, LightRef, LightSet};
use crate::shading::PreparedScene;

/// The outcome of the emission check.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct EmissionCheck {
    /// Paths evaluated again.
    pub checked: u64,
    /// Paths whose emitted ray changed: reshoot from bounce 0.
    pub reshoot: Vec<u32>,
    /// Paths whose emitted ray is unchanged but whose light index moved: (path, light).
    pub relabel: Vec<(u32, u32)>,
    /// Every path's light changed, so every path is to be traced again; `reshoot` and
    /// `relabel` are left empty (evaluating each emission would only confirm it).
    pub every_path: bool,
}

/// What changed that emission reads (edited-scene indices).
pub struct EmissionInputs<'a> {
    /// The light set the store was traced with.
    pub old_lights: &'a LightSet,
    /// Punctual lights whose value changed.
    pub lights: &'a HashSet<u32>,
    /// Instances that moved or were added.
    pub instances: &'a HashSet<u32>,
    /// Materials whose value changed.
    pub materials: &'a HashSet<u32>,
}

/// Compares every path that may emit differently in `scene` (already holding the new
/// light set) with its stored emitted ray.
#[must_use]
pub fn emission_check(
    scene: &PreparedScene,
    store: &PathStore,
    settings: &PhotonSettings,
    inputs: &EmissionInputs<'_>,
) -> EmissionCheck {
    let (old, new) = (inputs.old_lights, &scene.lights);
    let all = old.lights != new.lights || old.distribution != new.distribution;
    let bounds_moved = old.scene_radius.to_bits() != new.scene_radius.to_bits()
        || old.scene_center.to_array().map(f32::to_bits)
            != new.scene_center.to_array().map(f32::to_bits);
    let dirty: HashSet<u32> = if all {
        HashSet::new()
    } else {
        (0..new.lights.len() as u32)
            .filter(|&l| match new.lights[l as usize] {
                LightRef::Punctual(i) => {
                    inputs.lights.contains(&i)
                        || (bounds_moved
                            && matches!(
                                scene.scene.punctual_lights[i as usize],
                                Light::Directional { .. }
                            ))
                }
                LightRef::Area { instance, triangle } => {
                    let inst = &scene.scene.instances[instance as usize];
                    let mesh = &scene.scene.meshes[inst.mesh as usize];
                    inputs.instances.contains(&instance)
                        || inputs
                            .materials
                            .contains(&mesh.triangle_materials[triangle as usize])
                        || old.areas[l as usize].to_bits() != new.areas[l as usize].to_bits()
                }
            })
            .collect()
    };
    if !all && dirty.is_empty() {
        return EmissionCheck::default();
    }
    let paths: Vec<u32> = (0..store.path_count() as u32)
        .filter(|&i| all || dirty.contains(&store.path(i).light))
        .collect();
    if paths.len() == store.path_count() && !paths.is_empty() {
        return EmissionCheck {
            every_path: true,
            ..Default::default()
        };
    }
    let photons = store.path_count() as u32;
    // (path, reshoot, new light)
    let verdicts: Vec<(u32, bool, u32)> = paths
        .par_iter()
        .filter_map(|&i| {
            let path = store.path(i);
            let first = path.rays.first().and_then(|&k| store.ray(k));
            match (emit_photon(scene, settings.seed, photons, i), first) {
                (None, None) => (path.light != NO_LIGHT).then_some((i, false, NO_LIGHT)),
                (Some(e), Some(r)) => {
                    let same = e.origin.to_array().map(f32::to_bits)
                        == r.origin.to_array().map(f32::to_bits)
                        && e.dir.to_array().map(f32::to_bits) == r.dir.to_array().map(f32::to_bits)
                        && e.power.0.map(f32::to_bits) == r.power.0.map(f32::to_bits);
                    if !same {
                        Some((i, true, e.light))
                    } else {
                        (e.light != path.light).then_some((i, false, e.light))
                    }
                }
                (e, _) => Some((i, true, e.map_or(NO_LIGHT, |e| e.light))),
            }
        })
        .collect();
    let mut check = EmissionCheck {
        checked: paths.len() as u64,
        ..Default::default()
    };
    for (i, reshoot, light) in verdicts {
        if reshoot {
            check.reshoot.push(i);
        } else {
            check.relabel.push((i, light));
        }
    }
    check
}
