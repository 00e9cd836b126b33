//! The camera side of one pixel sample traced from scratch: its camera path through any
//! specular chain to the first diffuse point, and direct light there by a shadow ray —
//! the same random numbers, in the same order, as the classic density renderer.

use super::kept_sample::{CHAIN, HIT, KeptSample, MET_SURFACE, SHADOW_RAY, SHADOW_TO_INFINITY};
use crate::math::{Ray, Vec2};
use crate::render::{RenderSettings, front_normal, trace_camera_path};
use crate::sampling::{CounterRng, Domain};
use crate::scene::Camera;
use crate::shading::{Bsdf, PreparedScene, sample_light};

/// The camera ray of sample `s` of pixel (`x`, `y`), and the sample's random stream
/// positioned after the film jitter it drew.
pub(crate) fn camera_ray(
    camera: &Camera,
    settings: &RenderSettings,
    (x, y): (u32, u32),
    s: u32,
) -> (Ray, CounterRng) {
    let (w, h) = (settings.width, settings.height);
    let pixel = u64::from(y) * u64::from(w) + u64::from(x);
    let mut rng = CounterRng::new(Domain::Pixel, settings.seed, pixel, s);
    let film = Vec2::new(x as f32, y as f32) + rng.next_2d();
    (camera.generate_ray(film, w, h), rng)
}

/// Traces sample `s` of pixel (`x`, `y`) (`pixel` = y · width + x): every field but the
/// density estimates (`global`, `radius`, `caustic`, `caustic_reach`).
pub(crate) fn trace_sample(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    (x, y): (u32, u32),
    s: u32,
) -> KeptSample {
    let (ray, mut rng) = camera_ray(camera, settings, (x, y), s);
    let min = settings.min_scatter;
    let path = trace_camera_path(
        scene,
        ray,
        settings.max_depth.saturating_sub(1),
        min,
        &mut rng,
    );
    let mut out = KeptSample {
        emitted: path.emitted,
        flags: if path.specular_bounces > 0 { CHAIN } else { 0 },
        ..KeptSample::default()
    };
    let Some(vp) = path.visible else {
        if let Some(m) = path.first_material {
            out.flags |= MET_SURFACE;
            out.material = m;
        }
        return out;
    };
    let bsdf = Bsdf::new(
        &scene.scene,
        &scene.scene.materials[vp.si.material as usize],
        &vp.si,
    );
    out.flags |= HIT;
    out.p = vp.si.p;
    out.n = front_normal(vp.si.ng, vp.wo);
    out.material = vp.si.material;
    out.weight = vp.throughput * bsdf.eval(vp.wo, vp.wo);
    // Direct light by a shadow ray (light sampling only), as the classic renderer does.
    if vp.specular_bounces + 1 >= min
        && let Some(ls) = sample_light(scene, vp.si.p, rng.next_f32(), rng.next_2d())
    {
        let f = bsdf.eval(vp.wo, ls.wi);
        let cos = bsdf.side_normal(vp.wo).dot(ls.wi);
        if !f.is_black() && cos > 0.0 {
            out.flags |= SHADOW_RAY;
            if ls.distance.is_infinite() {
                out.flags |= SHADOW_TO_INFINITY;
                out.shadow_end = ls.wi;
            } else {
                out.shadow_end = ls.point;
            }
            if scene.unoccluded(vp.si.p, vp.si.ng, &ls) {
                out.direct = vp.throughput * (f * ls.li * (cos / ls.pdf));
            }
        }
    }
    out
}
