//! The random walk of one photon path, and reshooting a path's suffix.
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

use crate::color::Rgb;
use crate::math::{Ray, Vec3, offset_origin};
use crate::paths::{RayFlags, StoredRay};
use crate::photon::PhotonSettings;
use crate::photon::emit::emit_photon;
use crate::render::{Bsdf, PreparedScene, TransportMode};
use crate::sampling::{CounterRng, Domain};
use crate::scene::SurfaceInteraction;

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
    if max_rays(settings) == 0 {
        return NO_LIGHT;
    }
    let Some(e) = emit_photon(scene, settings.seed, settings.photons, index) else {
        return NO_LIGHT;
    };
    let first = Pending {
        origin: e.origin,
        dir: e.dir,
        power: e.power,
        flags: RayFlags::default(),
    };
    walk(scene, settings, index, 0, first, out);
    e.light
}

/// Reshoots path `index` from bounce `from_bounce` on: `prefix_last_ray` is its stored ray
/// `from_bounce − 1` (unchanged), whose end point is where the path scatters next. The
/// result equals `trace_path(..).1[from_bounce..]` bit for bit in the same scene.
///
/// The prefix ray is intersected again with the instance it ended on
/// (`prefix_last_ray.end_instance`, an index into `scene`'s instances) to recover the
/// surface there, so it must not be affected by whatever changed in the scene. Returns no rays when the prefix ray
/// escaped (or no longer hits anything), when `from_bounce` is 0 (use [`trace_path`]) or
/// when the path already has `max_depth` rays.
#[must_use]
pub fn retrace_from(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    from_bounce: u32,
    prefix_last_ray: &StoredRay,
) -> Vec<StoredRay> {
    let mut out = Vec::new();
    retrace_from_into(
        scene,
        settings,
        index,
        from_bounce,
        prefix_last_ray,
        &mut out,
    );
    out
}

/// As [`retrace_from`], appending the rays to `out` (which is not cleared).
pub fn retrace_from_into(
    scene: &PreparedScene,
    settings: &PhotonSettings,
    index: u32,
    from_bounce: u32,
    prefix_last_ray: &StoredRay,
    out: &mut Vec<StoredRay>,
) {
    debug_assert!(
        from_bounce == 0
            || from_bounce > MAX_RAYS_PER_PATH
            || u32::from(prefix_last_ray.bounce) + 1 == from_bounce,
        "prefix ray has bounce {} but the suffix starts at {from_bounce}",
        prefix_last_ray.bounce
    );
    if from_bounce == 0 || from_bounce >= max_rays(settings) || !prefix_last_ray.length.is_finite()
    {
        return;
    }
    // The prefix ray still ends where it ended, on instance `end_instance`: that instance
    // alone gives the same hit as the whole scene, for a fraction of the traversal.
    let ray = Ray::new(prefix_last_ray.origin, prefix_last_ray.dir);
    let Some((_, si)) = scene.intersect_instance(prefix_last_ray.end_instance, &ray) else {
        return;
    };
    if let Some(next) = scatter(scene, settings, index, from_bounce, prefix_last_ray, &si) {
        walk(scene, settings, index, from_bounce, next, out);
    }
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
        let (length, end_instance) = match &hit {
            Some((h, _)) => (h.t, h.instance),
            None => (f32::INFINITY, StoredRay::ESCAPED),
        };
        let stored = StoredRay {
            origin: ray.origin,
            dir: ray.dir,
            length,
            power: ray.power,
            path: index,
            end_instance,
            bounce: b as u8,
            flags: ray.flags,
        };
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
