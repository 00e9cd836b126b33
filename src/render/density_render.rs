//! Rendering by direct visualization of density estimates, with optional final gathering.
//!
//! At the first diffuse surface a camera path reaches (through any specular chain), the
//! pixel gets: emission seen on the way, direct light by a shadow ray, caustics from the
//! caustic map, and the remaining indirect light either read straight from the indirect
//! map (direct visualization) or averaged over gather rays, each of which reads the light
//! leaving the diffuse point it reaches (final gathering).
//!
//! Tiles of 16 × 16 pixels are rendered in parallel; inside a tile the visible points are
//! queried in order with a warm-started (coherent) kNN, whose answers equal cold queries,
//! so the image does not depend on the thread count.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use super::density::{DensityMaps, QueryOrder, Scratch, front_normal};
use super::film::render_tiles;
use crate::color::Rgb;
use crate::image::Image;
use crate::math::{Frame, Ray, Vec2, offset_origin};
use crate::render::{RenderSettings, VisiblePoint, first_diffuse_hit};
use crate::sampling::{CounterRng, Domain, sample_cosine_hemisphere};
use crate::scene::Camera;
use crate::shading::{Bsdf, PreparedScene, sample_light};

/// Per-thread time accounting, nanoseconds.
#[derive(Default)]
struct Clock {
    query_ns: u64,
    direct_ns: u64,
    queries: u64,
}

/// Renders `scene` by direct visualization of `maps` (or by final gathering over them,
/// when `maps` were built with `final_gather > 0`). Pixel samples are seeded per
/// (seed, pixel, sample); `progress(pixels_done)` is called after each tile.
#[must_use]
pub fn render_density(
    scene: &PreparedScene,
    maps: &mut DensityMaps,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64) + Sync),
) -> Image {
    let start = Instant::now();
    let (w, h) = (settings.width, settings.height);
    let (query_ns, direct_ns, thread_ns, queries) = (
        AtomicU64::new(0),
        AtomicU64::new(0),
        AtomicU64::new(0),
        AtomicU64::new(0),
    );
    let maps_ref = &*maps;
    let image = render_tiles(w, h, Scratch::default, progress, |scratch, tile| {
        let tile_start = Instant::now();
        let mut clock = Clock::default();
        let mut px = Vec::with_capacity(tile.pixel_count());
        for (x, y) in tile.pixels() {
            let pixel = u64::from(y) * u64::from(w) + u64::from(x);
            let mut sum = Rgb::BLACK;
            for s in 0..settings.spp {
                let mut rng = CounterRng::new(Domain::Pixel, settings.seed, pixel, s);
                let film = Vec2::new(x as f32, y as f32) + rng.next_2d();
                let ray = camera.generate_ray(film, w, h);
                let l = sample_radiance(
                    scene, maps_ref, ray, settings, &mut rng, scratch, &mut clock,
                );
                if l.is_finite() {
                    sum += l;
                }
            }
            px.push(sum / settings.spp as f32);
        }
        query_ns.fetch_add(clock.query_ns, Ordering::Relaxed);
        direct_ns.fetch_add(clock.direct_ns, Ordering::Relaxed);
        queries.fetch_add(clock.queries, Ordering::Relaxed);
        thread_ns.fetch_add(elapsed_ns(tile_start), Ordering::Relaxed);
        px
    });
    let st = &mut maps.stats;
    st.render_s = start.elapsed().as_secs_f64();
    st.query_thread_s = query_ns.into_inner() as f64 * 1e-9;
    st.direct_thread_s = direct_ns.into_inner() as f64 * 1e-9;
    st.render_thread_s = thread_ns.into_inner() as f64 * 1e-9;
    st.queries = queries.into_inner();
    image
}

fn elapsed_ns(since: Instant) -> u64 {
    u64::try_from(since.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

/// Radiance along one camera ray, W·sr⁻¹·m⁻².
fn sample_radiance(
    scene: &PreparedScene,
    maps: &DensityMaps,
    ray: Ray,
    settings: &RenderSettings,
    rng: &mut CounterRng,
    scratch: &mut Scratch,
    clock: &mut Clock,
) -> Rgb {
    // Scattering events so far: the specular chain, then the visible point itself.
    let min = settings.min_scatter;
    let (vp, emitted) =
        first_diffuse_hit(scene, ray, settings.max_depth.saturating_sub(1), min, rng);
    let Some(vp) = vp else {
        return emitted;
    };
    let bsdf = Bsdf::new(
        &scene.scene,
        &scene.scene.materials[vp.si.material as usize],
        &vp.si,
    );
    let mut l = emitted;
    // Direct light by a shadow ray (light sampling only: emission found by BSDF sampling
    // belongs to the photon estimates' bounce-0 rays, which are left out of the maps).
    if vp.specular_bounces + 1 >= min {
        l += vp.throughput * direct_light(scene, &vp, &bsdf, rng, clock);
    }
    // Caustics, then indirect light (Lambertian lobe: f is the same for every incident
    // direction on the front side).
    let n = front_normal(vp.si.ng, vp.wo);
    let f = bsdf.eval(vp.wo, vp.wo);
    let source = maps.settings.source;
    let t = Instant::now();
    let mut e = maps
        .caustic
        .irradiance(vp.si.p, n, source, QueryOrder::Coherent, scratch);
    let gathers = maps.settings.final_gather;
    if gathers == 0 {
        e += maps
            .global
            .irradiance(vp.si.p, n, source, QueryOrder::Coherent, scratch);
        clock.queries += 2;
    } else {
        clock.queries += 1;
    }
    clock.query_ns += elapsed_ns(t);
    l += vp.throughput * f * e;
    if gathers > 0 {
        let mut sum = Rgb::BLACK;
        for _ in 0..gathers {
            sum += gather(scene, maps, &vp, &bsdf, settings, rng, scratch, clock);
        }
        l += vp.throughput * sum / gathers as f32;
    }
    l
}

/// Light from one sampled light source reflected at `vp` towards `vp.wo`, before the chain
/// throughput, W·sr⁻¹·m⁻².
fn direct_light(
    scene: &PreparedScene,
    vp: &VisiblePoint,
    bsdf: &Bsdf,
    rng: &mut CounterRng,
    clock: &mut Clock,
) -> Rgb {
    let t = Instant::now();
    let mut l = Rgb::BLACK;
    if let Some(ls) = sample_light(scene, vp.si.p, rng.next_f32(), rng.next_2d()) {
        let f = bsdf.eval(vp.wo, ls.wi);
        let cos = bsdf.side_normal(vp.wo).dot(ls.wi);
        if !f.is_black() && cos > 0.0 && scene.unoccluded(vp.si.p, vp.si.ng, &ls) {
            l = f * ls.li * (cos / ls.pdf);
        }
    }
    clock.direct_ns += elapsed_ns(t);
    l
}

/// One final-gather estimate of the indirect light leaving `vp` towards `vp.wo`, before
/// the chain throughput: a cosine-distributed ray from `vp`, followed through specular
/// surfaces to a diffuse point `y`, returns `f·π ×` (direct light at `y` + density
/// estimates at `y`). Emission the gather ray meets is skipped: seen directly it is the
/// direct light already sampled at `vp`, seen through specular surfaces it is a caustic.
#[allow(clippy::too_many_arguments)]
fn gather(
    scene: &PreparedScene,
    maps: &DensityMaps,
    vp: &VisiblePoint,
    bsdf: &Bsdf,
    settings: &RenderSettings,
    rng: &mut CounterRng,
    scratch: &mut Scratch,
    clock: &mut Clock,
) -> Rgb {
    let n_side = bsdf.side_normal(vp.wo);
    let wi = Frame::from_normal(n_side).to_world(sample_cosine_hemisphere(rng.next_2d()));
    let f = bsdf.eval(vp.wo, wi);
    if f.is_black() || wi.dot(n_side) <= 0.0 {
        return Rgb::BLACK;
    }
    let ray = Ray::new(offset_origin(vp.si.p, vp.si.ng, wi), wi);
    let max_specular = settings.max_depth.saturating_sub(2 + vp.specular_bounces);
    let (y, _) = first_diffuse_hit(scene, ray, max_specular, u32::MAX, rng);
    let Some(y) = y else {
        return Rgb::BLACK;
    };
    let bsdf_y = Bsdf::new(
        &scene.scene,
        &scene.scene.materials[y.si.material as usize],
        &y.si,
    );
    let mut l = direct_light(scene, &y, &bsdf_y, rng, clock);
    let n = front_normal(y.si.ng, y.wo);
    let source = maps.settings.source;
    let t = Instant::now();
    let e = maps
        .global
        .irradiance(y.si.p, n, source, QueryOrder::Scattered, scratch)
        + maps
            .caustic
            .irradiance(y.si.p, n, source, QueryOrder::Scattered, scratch);
    clock.query_ns += elapsed_ns(t);
    clock.queries += 2;
    l += bsdf_y.eval(y.wo, y.wo) * e;
    // Cosine sampling: f·cos/pdf = f·π.
    f * y.throughput * l * std::f32::consts::PI
}
