//! The random walk of photon paths, and reshooting a path's suffix.
//!
//! ## Path by path and breadth first
//! [`trace_path`] and [`retrace_from`] follow one path at a time: they are the reference.
//! [`trace_batch_into`] (which [`super::trace_photons`] and reshooting use) traces many
//! paths breadth first, one bounce of each path in flight per round, so that the cache
//! misses of different paths' surfaces overlap. It must give, and is tested to give,
//! the reference's rays bit for bit: only the order of the work differs. Both record a
//! traced ray with one `record` function and scatter with one `scatter` function.
//!
//! ## Random streams
//! Bounce `b` of path `i` draws only from `CounterRng::new(Domain::Photon, seed, i, b)`:
//! - `b = 0`: the light choice and the emitted ray ([`emit_photon`]);
//! - `b ≥ 1`: the scattering decision at the vertex where ray `b` starts (the end of ray
//!   `b − 1`), in the fixed order lobe (1), direction (2), Russian roulette (1) — the
//!   roulette number is drawn even when roulette is not played.
//!
//! Nothing else consumes random numbers, and the walk's state at a vertex (position via
//! the stored ray, power, "all scattering specular so far") is recoverable from the stored
//! ray that ends there. So [`retrace_from`] reproduces the suffix of [`trace_path`] bit
//! for bit.
//!
//! ## Stored rays
//! A stored ray is exactly the ray that was intersected: `origin` is the emission point or
//! the previous hit point pushed off its surface by [`offset_origin`] (≈ 1e-4 m), `dir` the
//! unit direction, `length` the hit distance (∞ when it escapes). So a ray's origin lies
//! one offset away from the previous ray's end.
//!
//! ## Russian roulette
//! From scattering event `rr_depth` on (the vertex that starts ray `b ≥ rr_depth`), a
//! photon whose power goes from `Φ_old` to `Φ_new = Φ_old · weight` survives with
//! probability `q = min(1, max_c Φ_new / max_c Φ_old)` and then carries `Φ_new / q`.
//! For grey albedo ρ this keeps the photon's power constant (`q = ρ`). The estimator
//! stays unbiased per channel: `E[power] = q · Φ_new / q = Φ_new`.

use crate::accel::Hit;
use crate::color::Rgb;
use crate::math::{Ray, Vec3, offset_origin};
use crate::paths::{RayFlags, StoredRay};
use crate::photon::PhotonSettings;
use crate::photon::emit::emit_photon;
use crate::sampling::{CounterRng, Domain};
use crate::scene::SurfaceInteraction;
use crate::shading::{Bsdf, PreparedScene, TransportMode};

/// Light index reported for a path of a scene without lights (it has no rays).
pub const NO_LIGHT: u32 = u32::MAX;

/// The largest number of rays a path can hold (bounce indices are `u8`).
pub const MAX_RAYS_PER_PATH: u32 = 256;

/// A ray about to be traced.
#[derive(Clone, Copy, Debug)]
struct Pending {
    origin: Vec3,
    dir: Vec3,
    power: Rgb,
    flags: RayFlags,
}

/// Rays per path after clamping to what a `u8` bounce index can hold.
fn max_rays(settings: &PhotonSettings) -> u32 {
    settings.max_depth.min(MAX_RAYS_PER_PATH)
}

/// Traces photon path `index`: returns the index of the light it left (or [`NO_LIGHT`])
/// and its rays in bounce order (at most `settings.max_depth`).
#[must_use]
pub fn trace_path(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
) -> (u32, Vec<StoredRay>) {
    let mut rays = Vec::with_capacity(8);
    let light = trace_path_into(scene, settings, index, &mut rays);
    (light, rays)
}

/// As [`trace_path`], appending the rays to `out` (which is not cleared).
pub fn trace_path_into(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    out: &mut Vec<StoredRay>,
) -> u32 {
    let Some((light, first)) = emitted(scene, settings, index) else {
        return NO_LIGHT;
    };
    walk(scene, settings, index, 0, first, out);
    light
}

/// The light and first ray of path `index`; `None` when the path has no rays (no light,
/// or `max_depth` 0).
fn emitted(scene: &PreparedScene, settings: &PhotonSettings, index: u32) -> Option<(u32, Pending)> {
    if max_rays(settings) == 0 {
        return None;
    }
    let e = emit_photon(scene, settings.seed, settings.photons, index)?;
    let first = Pending {
        origin: e.origin,
        dir: e.dir,
        power: e.power,
        flags: RayFlags::default(),
    };
    Some((e.light, first))
}

/// Ray `from_bounce` of path `index`, scattered at the end of its kept ray `prefix`
/// (bounce `from_bounce − 1`); `None` when the suffix is empty (see [`retrace_from`]).
fn resumed(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    from_bounce: u32,
    prefix: &StoredRay,
) -> Option<Pending> {
    debug_assert!(
        from_bounce == 0
            || from_bounce > MAX_RAYS_PER_PATH
            || u32::from(prefix.bounce) + 1 == from_bounce,
        "prefix ray has bounce {} but the suffix starts at {from_bounce}",
        prefix.bounce
    );
    if from_bounce == 0 || from_bounce >= max_rays(settings) || !prefix.length.is_finite() {
        return None;
    }
    // The prefix ray still ends where it ended, on instance `end_instance`: that instance
    // alone gives the same hit as the whole scene, for a fraction of the traversal.
    let ray = Ray::new(prefix.origin, prefix.dir);
    let (_, si) = scene.intersect_instance(prefix.end_instance, &ray)?;
    scatter(scene, settings, index, from_bounce, prefix, &si)
}

/// How many hits ahead [`trace_batch_into`] starts loading a hit's vertex data (and twice
/// as far ahead its triangle's indices).
const PREFETCH_DISTANCE: usize = 4;

/// Where a path of [`trace_batch_into`] begins.
#[derive(Clone, Copy, Debug)]
pub enum PathStart {
    /// Path `index` from its light: what [`trace_path_into`] traces.
    Emit(u32),
    /// Path `index` from bounce `from_bounce` on, continuing from its kept ray `prefix`
    /// (bounce `from_bounce − 1`): what [`retrace_from`] traces. No rays when
    /// `from_bounce` is 0 or at least `max_depth`, or when the prefix escaped.
    Resume {
        /// Path index.
        index: u32,
        /// First bounce traced.
        from_bounce: u32,
        /// The path's kept ray before `from_bounce`.
        prefix: StoredRay,
    },
}

/// A path of [`trace_batch_into`] whose next ray is about to be traced.
#[derive(Clone, Copy, Debug)]
struct InFlight {
    /// Position of the path's start in the batch.
    slot: u32,
    index: u32,
    bounce: u32,
    ray: Pending,
}

/// Traces the paths `paths` (consecutive indices) from their lights, as
/// [`trace_batch_into`] with one [`PathStart::Emit`] per path.
pub fn trace_range_into(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    paths: std::ops::Range<u32>,
    ends: &mut Vec<(u32, usize)>,
    out: &mut Vec<StoredRay>,
) {
    let starts: Vec<PathStart> = paths.map(PathStart::Emit).collect();
    trace_batch_into(scene, settings, &starts, ends, out);
}

/// Traces the paths of `starts` breadth first, one bounce of every path in flight at a
/// time, and appends their rays to `out` in the order of `starts`, each path's rays in
/// bounce order: exactly what [`trace_path_into`] and [`retrace_from`] give path by path.
/// Pushes one `(light, end)` per start to `ends`: the light an `Emit` path left
/// ([`NO_LIGHT`] for a `Resume` or a path without rays) and the end offset of the path's
/// rays in `out`. A path listed twice is traced twice, the same way.
///
/// Why breadth first: a round first finds the closest hits of all its rays, then shades
/// them. The hits' surface data (vertex indices, normals, materials) are independent
/// loads from one hit to the next, so their cache misses are started ahead of time and
/// overlap, instead of stalling each path's chain of dependent steps in turn.
pub fn trace_batch_into(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    starts: &[PathStart],
    ends: &mut Vec<(u32, usize)>,
    out: &mut Vec<StoredRay>,
) {
    let n = starts.len();
    let limit = max_rays(settings);
    let mut lights = vec![NO_LIGHT; n];
    let mut flight = Vec::with_capacity(n);
    for (slot, start) in starts.iter().enumerate() {
        let (index, bounce, first) = match start {
            &PathStart::Emit(index) => {
                let Some((light, first)) = emitted(scene, settings, index) else {
                    continue;
                };
                lights[slot] = light;
                (index, 0, first)
            }
            PathStart::Resume {
                index,
                from_bounce,
                prefix,
            } => {
                let Some(first) = resumed(scene, settings, *index, *from_bounce, prefix) else {
                    continue;
                };
                (*index, *from_bounce, first)
            }
        };
        flight.push(InFlight {
            slot: slot as u32,
            index,
            bounce,
            ray: first,
        });
    }
    // Rays in the order they were traced (round by round) with their slots, counted per
    // slot.
    let mut traced: Vec<(u32, StoredRay)> = Vec::with_capacity(n * 4);
    let mut counts = vec![0u32; n];
    let mut hits = Vec::with_capacity(flight.len());
    while !flight.is_empty() {
        hits.clear();
        hits.extend(
            flight
                .iter()
                .map(|f| scene.accel.intersect(&Ray::new(f.ray.origin, f.ray.dir))),
        );
        // Each hit's surface loads are started ahead of time, in two steps because the
        // vertex data's addresses come from the triangle's indices; the first hits of the
        // round get theirs before the loop.
        let ahead = |k: usize| hits.get(k).copied().flatten();
        for k in 0..2 * PREFETCH_DISTANCE {
            if let Some(h) = ahead(k) {
                scene.scene.prefetch_triangle(h.instance, h.triangle);
            }
        }
        for k in 0..PREFETCH_DISTANCE {
            if let Some(h) = ahead(k) {
                scene.scene.prefetch_vertices(h.instance, h.triangle);
            }
        }
        let mut kept = 0;
        for k in 0..flight.len() {
            if let Some(h) = ahead(k + 2 * PREFETCH_DISTANCE) {
                scene.scene.prefetch_triangle(h.instance, h.triangle);
            }
            if let Some(h) = ahead(k + PREFETCH_DISTANCE) {
                scene.scene.prefetch_vertices(h.instance, h.triangle);
            }
            let f = flight[k];
            let hit = hits[k];
            let stored = record(&f.ray, f.index, f.bounce, hit.as_ref());
            traced.push((f.slot, stored));
            counts[f.slot as usize] += 1;
            let Some(h) = hit.filter(|_| f.bounce + 1 < limit) else {
                continue;
            };
            let si = scene.scene.interaction(h.instance, h.triangle, h.b1, h.b2);
            if let Some(ray) = scatter(scene, settings, f.index, f.bounce + 1, &stored, &si) {
                flight[kept] = InFlight {
                    bounce: f.bounce + 1,
                    ray,
                    ..f
                };
                kept += 1;
            }
        }
        flight.truncate(kept);
    }
    // Counting sort by slot: rounds go in bounce order, so each path's rays stay in order.
    let mut next = Vec::with_capacity(n);
    let mut end = out.len();
    for (light, count) in lights.iter().zip(&counts) {
        next.push(end);
        end += *count as usize;
        ends.push((*light, end));
    }
    let Some(&(_, filler)) = traced.first() else {
        return;
    };
    out.resize(end, filler);
    for (slot, r) in traced {
        let at = &mut next[slot as usize];
        out[*at] = r;
        *at += 1;
    }
}

/// Reshoots path `index` from bounce `from_bounce` on: `prefix_last_ray` is its stored ray
/// `from_bounce − 1` (unchanged), whose end point is where the path scatters next. The
/// result equals `trace_path(..).1[from_bounce..]` bit for bit in the same scene.
///
/// The prefix ray is intersected again with the instance it ended on
/// (`prefix_last_ray.end_instance`, an index into `scene`'s instances) to recover the
/// surface there, so it must not be affected by whatever changed in the scene. Returns
/// no rays when the prefix ray escaped (or no longer hits anything), when `from_bounce` is
/// 0 (use [`trace_path`]) or when the path already has `max_depth` rays.
#[must_use]
pub fn retrace_from(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    from_bounce: u32,
    prefix_last_ray: &StoredRay,
) -> Vec<StoredRay> {
    let mut out = Vec::new();
    if let Some(next) = resumed(scene, settings, index, from_bounce, prefix_last_ray) {
        walk(scene, settings, index, from_bounce, next, &mut out);
    }
    out
}

/// Traces `ray` as bounce `b` and continues the walk until it escapes, is absorbed, is
/// ended by Russian roulette or reaches `max_depth` rays.
fn walk(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    mut b: u32,
    mut ray: Pending,
    out: &mut Vec<StoredRay>,
) {
    let limit = max_rays(settings);
    loop {
        let hit = scene.intersect(&Ray::new(ray.origin, ray.dir));
        let stored = record(&ray, index, b, hit.as_ref().map(|(h, _)| h));
        out.push(stored);
        let Some((_, si)) = hit else {
            return;
        };
        if b + 1 >= limit {
            return;
        }
        match scatter(scene, settings, index, b + 1, &stored, &si) {
            Some(next) => ray = next,
            None => return,
        }
        b += 1;
    }
}

/// The stored form of `ray`, traced as bounce `bounce` of path `index`, that hit `hit`
/// (`None`: it escaped).
fn record(ray: &Pending, index: u32, bounce: u32, hit: Option<&Hit>) -> StoredRay {
    let (length, end_instance) = match hit {
        Some(h) => (h.t, h.instance),
        None => (f32::INFINITY, StoredRay::ESCAPED),
    };
    StoredRay {
        origin: ray.origin,
        dir: ray.dir,
        length,
        power: ray.power,
        path: index,
        end_instance,
        bounce: bounce as u8,
        flags: ray.flags,
    }
}

/// The scattering decision at the end of `incoming` (surface `si`), which starts ray `b`;
/// draws from bounce `b`'s stream only. `None` when the photon is absorbed (zero weight,
/// failed sample) or ended by Russian roulette.
fn scatter(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    b: u32,
    incoming: &StoredRay,
    si: &SurfaceInteraction,
) -> Option<Pending> {
    let mut rng = CounterRng::new(Domain::Photon, settings.seed, u64::from(index), b);
    let u_lobe = rng.next_f32();
    let u_dir = rng.next_2d();
    let u_rr = rng.next_f32();

    let material = &scene.scene.materials[si.material as usize];
    let bsdf = Bsdf::new(&scene.scene, material, si);
    let wo = -incoming.dir;
    let s = bsdf.sample(wo, u_lobe, u_dir, TransportMode::Importance)?;
    let mut power = incoming.power * s.weight;
    if power.max_channel() <= 0.0 || !power.is_finite() {
        return None;
    }
    if b >= settings.rr_depth {
        let q = (power.max_channel() / incoming.power.max_channel()).min(1.0);
        if q.is_nan() || u_rr >= q {
            return None;
        }
        if q < 1.0 {
            power = power / q;
        }
    }

    let dir = s.wi.normalize();
    let mut flags = RayFlags::default();
    if s.is_specular {
        flags = flags.with(RayFlags::AFTER_SPECULAR);
        // Ray b − 1 was emitted (b = 1) or already a caustic ray: the chain stays specular.
        if b == 1 || incoming.flags.contains(RayFlags::CAUSTIC) {
            flags = flags.with(RayFlags::CAUSTIC);
        }
    }
    if s.is_transmission {
        flags = flags.with(RayFlags::TRANSMITTED);
    }
    Some(Pending {
        origin: offset_origin(si.p, si.ng, dir),
        dir,
        power,
        flags,
    })
}
