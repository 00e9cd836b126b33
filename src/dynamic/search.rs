//! Finding the rays a change affects: swept boxes, ray-map box queries (or scans), and
//! the exact per-ray tests.

use std::collections::{HashMap, HashSet};

use rayon::prelude::*;

use crate::accel::SceneAccel;
use crate::dynamic::changes::ObjectChange;
use crate::math::{Aabb, Ray, Vec3};
use crate::paths::{PathStore, RayKey, StoredRay};
use crate::raymap::{QueryScratch, RayMap};
use crate::scene::Scene;

/// How far along a ray of `length` metres a new hit can still win against the hit at
/// `length`: a little further, so that a tie (broken by instance index) is not missed.
/// Reshooting more than needed is always exact, only slower.
fn reach(length: f32) -> f32 {
    length + (length + 1.0) * 1e-6
}

/// Metres by which swept boxes are grown: far more than the rounding of hit points, of
/// [`reach`] and of the ray map's segment clipping, relative to the scene's size.
fn search_pad(root: &Aabb) -> f32 {
    1e-5 * (1.0 + root.diagonal() + root.min.abs().max(root.max.abs()).max_element())
}

/// Every object's world bounds, metres, grown as [`swept_box`] grows them, smallest
/// diagonal first (ties in instance order): the boxes each object's first swept box holds,
/// around which a new ray map is refined ahead of need ([`RayMap::refine_ahead`]).
#[must_use]
pub fn object_boxes(accel: &SceneAccel, root: &Aabb) -> Vec<Aabb> {
    let pad = Vec3::splat(search_pad(root));
    let mut boxes: Vec<Aabb> = (0..accel.instance_count())
        .map(|i| accel.instance_bounds(i))
        .filter(|b| !b.is_empty())
        .map(|b| Aabb::new(b.min - pad, b.max + pad))
        .collect();
    boxes.sort_by(|a, b| a.diagonal().total_cmp(&b.diagonal()));
    boxes
}

/// The swept box of a changed object, metres: its old world bounds ∪ its new ones, grown
/// by a margin (see [`search_pad`]).
#[must_use]
pub fn swept_box(change: &ObjectChange, accel: &SceneAccel, root: &Aabb) -> Aabb {
    let old = change.old.map_or(Aabb::EMPTY, |(_, b)| b);
    let new = change
        .new
        .map_or(Aabb::EMPTY, |i| accel.instance_bounds(i as usize));
    let b = old.union(new);
    let pad = Vec3::splat(search_pad(root));
    Aabb::new(b.min - pad, b.max + pad)
}

/// The exact test: ray `r` (traced before the change) is affected by `change` when it
/// ended on the object in its old pose, or when its segment (to where a new hit could
/// still win) hits the object in its new pose (`accel` is the updated accelerator).
#[must_use]
pub fn is_affected(r: &StoredRay, change: &ObjectChange, accel: &SceneAccel) -> bool {
    if let Some((old, _)) = change.old
        && r.end_instance == old
    {
        return true;
    }
    // Whether the object is hit at all before `reach`, not where: the any-hit test, which
    // stops at the first hit it finds. Every hit that could change the ray lies far more
    // than a rounding short of `reach`, where it agrees with the closest-hit test; near
    // `reach` it can only report more, which reshoots more and stays exact.
    change.new.is_some_and(|i| {
        let seg = Ray::segment(r.origin, r.dir, reach(r.length));
        accel.instance_occludes(i as usize, &seg)
    })
}

/// Candidate rays of one changed object.
pub struct Candidates {
    /// Keys returned by the box query (or every key, for a scan). A box query's may hold
    /// keys of rays already removed from the store, which [`exact_test`] drops.
    pub keys: Vec<RayKey>,
    /// True when the swept box left the root box and the store was scanned.
    pub scanned: bool,
}

/// Candidate rays for `swept`: a ray-map box query (refining the map when `refine`;
/// [`RayMap::box_candidates`], which leaves the store lookups to [`exact_test`]) when the
/// box lies inside the map's root box (with a margin), else every stored ray — rays
/// outside the root box are not indexed, so a box query there could miss affected rays.
pub fn candidates(
    map: &mut RayMap,
    store: &PathStore,
    swept: Aabb,
    scratch: &mut QueryScratch,
    refine: bool,
) -> Candidates {
    let root = map.bounds();
    let margin = Vec3::splat(2.0 * map.padding());
    let inside =
        swept.min.cmpge(root.min + margin).all() && swept.max.cmple(root.max - margin).all();
    let mut keys = Vec::new();
    if inside {
        map.box_candidates(store, swept, refine, scratch, &mut keys);
        Candidates {
            keys,
            scanned: false,
        }
    } else {
        keys.extend(store.rays().map(|(k, _)| k));
        Candidates {
            keys,
            scanned: true,
        }
    }
}

/// The affected rays among `keys` for `change`, as (path, bounce) pairs; keys of removed
/// rays are skipped.
#[must_use]
pub fn exact_test(
    store: &PathStore,
    keys: &[RayKey],
    change: &ObjectChange,
    accel: &SceneAccel,
) -> Vec<(u32, u32)> {
    keys.par_chunks(EXACT_CHUNK)
        .flat_map_iter(|chunk| {
            // The store lookups in a loop of their own, so that their cache misses overlap
            // instead of each waiting behind the previous ray's intersection test.
            let rays: Vec<&StoredRay> = chunk.iter().filter_map(|&k| store.ray(k)).collect();
            rays.into_iter()
                .filter(|r| is_affected(r, change, accel))
                .map(|r| (r.path, u32::from(r.bounce)))
        })
        .collect()
}

/// Candidates per parallel task of the exact tests: enough that the store lookups of a
/// task overlap, few enough that the rays they load are still cached for the tests.
const EXACT_CHUNK: usize = 512;

/// Every stored ray the exact test marks affected by `change` (the brute-force reference
/// of the search).
#[must_use]
pub fn brute_force(store: &PathStore, change: &ObjectChange, accel: &SceneAccel) -> Vec<RayKey> {
    let all: Vec<(RayKey, &StoredRay)> = store.rays().collect();
    all.par_iter()
        .filter(|(_, r)| is_affected(r, change, accel))
        .map(|(k, _)| *k)
        .collect()
}

/// How the triangles of an instance's mesh use the changed materials.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Uses {
    /// Every triangle has a changed material.
    All,
    /// Some do: the triangle a ray ended on must be found.
    Some,
}

/// Rays leaving a surface whose material changed: for every stored ray that ended on such
/// a triangle, the path is reshot from the next bounce (the scattering there changes).
/// `renumber` maps traced-scene instance indices to edited-scene ones (empty: unchanged);
/// instances in `skip` (traced-scene indices of moved or removed objects, whose rays are
/// reshot from an earlier bounce anyway) are not looked at. Returns (candidates, affected
/// (path, next bounce) pairs).
#[must_use]
pub fn material_test(
    store: &PathStore,
    scene: &Scene,
    accel: &SceneAccel,
    changed: &HashSet<u32>,
    renumber: &[Option<u32>],
    skip: &HashSet<u32>,
) -> (u64, Vec<(u32, u32)>) {
    // Traced-scene instance → (edited-scene index, how it uses the changed materials).
    let old_count = if renumber.is_empty() {
        scene.instances.len()
    } else {
        renumber.len()
    };
    // How many triangles of each mesh use a changed material, counted once per mesh (a
    // sorted list beats hashing for the few materials an edit changes).
    let mut changed_list: Vec<u32> = changed.iter().copied().collect();
    changed_list.sort_unstable();
    let mut mesh_hits: Vec<Option<usize>> = vec![None; scene.meshes.len()];
    let mut users: HashMap<u32, (u32, Uses)> = HashMap::new();
    for old in 0..old_count as u32 {
        let new = if renumber.is_empty() {
            Some(old)
        } else {
            renumber[old as usize]
        };
        let Some(new) = new.filter(|_| !skip.contains(&old)) else {
            continue;
        };
        let m = scene.instances[new as usize].mesh as usize;
        let mesh = &scene.meshes[m];
        let hits = *mesh_hits[m].get_or_insert_with(|| {
            mesh.triangle_materials
                .iter()
                .filter(|m| changed_list.binary_search(m).is_ok())
                .count()
        });
        if hits == mesh.triangle_materials.len() {
            users.insert(old, (new, Uses::All));
        } else if hits > 0 {
            users.insert(old, (new, Uses::Some));
        }
    }
    if users.is_empty() {
        return (0, Vec::new());
    }
    let ending: Vec<&StoredRay> = store
        .rays()
        .map(|(_, r)| r)
        .filter(|r| users.contains_key(&r.end_instance))
        .collect();
    let affected = ending
        .par_iter()
        .filter(|r| {
            let (new, uses) = users[&r.end_instance];
            uses == Uses::All
                || accel
                    .intersect_instance(new as usize, &Ray::new(r.origin, r.dir))
                    .is_some_and(|h| {
                        let mesh = &scene.meshes[scene.instances[new as usize].mesh as usize];
                        changed.contains(&mesh.triangle_materials[h.triangle as usize])
                    })
        })
        .map(|r| (r.path, u32::from(r.bounce) + 1))
        .collect();
    (ending.len() as u64, affected)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::math::Affine3A;

    /// A unit quad in the plane y = 0 facing +y, as instance 0, under `xf`.
    fn quad(xf: Affine3A) -> SceneAccel {
        let p = [
            Vec3::new(-1.0, 0.0, -1.0),
            Vec3::new(-1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, -1.0),
        ];
        let t = [[0, 1, 2], [0, 2, 3]];
        SceneAccel::new([(p.as_slice(), t.as_slice())], [(0, xf)])
    }

    fn down(x: f32, length: f32, end_instance: u32) -> StoredRay {
        let mut r = StoredRay::new(Vec3::new(x, 1.0, 0.0), Vec3::NEG_Y, length, Rgb::WHITE);
        r.end_instance = end_instance;
        r
    }

    #[test]
    fn old_end_or_new_hit_marks_a_ray() {
        let old = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0));
        // The quad moved down by 0.5.
        let accel = quad(Affine3A::from_translation(Vec3::new(0.0, -0.5, 0.0)));
        let moved = ObjectChange {
            old: Some((0, old)),
            new: Some(0),
        };
        assert!(
            is_affected(&down(0.0, 1.0, 0), &moved, &accel),
            "ended on it"
        );
        assert!(
            !is_affected(&down(0.0, 1.0, 3), &moved, &accel),
            "stops above it"
        );
        assert!(
            is_affected(&down(0.0, 1.5, 3), &moved, &accel),
            "ends exactly on it: a tie"
        );
        assert!(is_affected(&down(0.0, f32::INFINITY, 3), &moved, &accel));
        assert!(
            !is_affected(&down(3.0, f32::INFINITY, 3), &moved, &accel),
            "misses it"
        );
        let removed = ObjectChange {
            old: Some((0, old)),
            new: None,
        };
        assert!(!is_affected(&down(0.0, f32::INFINITY, 3), &removed, &accel));
        // The swept box holds both poses with a margin.
        let b = swept_box(&moved, &accel, &old);
        assert!(b.min.y < -0.5 && b.max.y > 0.0 && b.contains(Vec3::new(1.0, -0.5, 1.0)));
    }
}
