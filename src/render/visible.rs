use crate::color::Rgb;
use crate::math::{Ray, Vec2, Vec3, offset_origin};
use crate::sampling::CounterRng;
use crate::scene::{Camera, SurfaceInteraction};
use crate::shading::{Bsdf, PreparedScene, TransportMode};

/// The first diffuse surface point seen through a pixel sample, after any chain of specular
/// bounces (mirrors, glass).
#[derive(Clone, Copy, Debug)]
pub struct VisiblePoint {
    /// The surface interaction at the point.
    pub si: SurfaceInteraction,
    /// Unit direction towards the previous vertex (the camera or the last specular vertex).
    pub wo: Vec3,
    /// Product of the specular weights along the chain (1 when seen directly).
    pub throughput: Rgb,
    /// Number of specular bounces before the point.
    pub specular_bounces: u32,
    /// Radiance emitted towards the camera by surfaces met on the way (emitters seen
    /// directly or through the specular chain, the diffuse point's own emission included),
    /// already multiplied by the chain throughput, W·sr⁻¹·m⁻².
    pub emitted: Rgb,
}

/// Where a camera ray went: its first diffuse point, if it found one, the emission met on
/// the way and how many specular bounces it took.
#[derive(Clone, Copy, Debug)]
pub struct CameraPath {
    /// The first diffuse point, `None` when the path escaped or gave up.
    pub visible: Option<VisiblePoint>,
    /// Radiance emitted towards the camera along the way (see [`VisiblePoint::emitted`]),
    /// W·sr⁻¹·m⁻².
    pub emitted: Rgb,
    /// Specular bounces taken (also when no diffuse point was found).
    pub specular_bounces: u32,
    /// Material of the first surface the camera ray hit, if any.
    pub first_material: Option<u32>,
}

/// Follows `ray` through specular bounces (choosing each lobe with `rng`) to the first
/// surface with a diffuse lobe, giving up after `max_specular` bounces or when the path
/// escapes. Returns the radiance emitted along the way in either case, counting only
/// emission met after at least `min_scatter` bounces.
#[must_use]
pub fn first_diffuse_hit(
    scene: &PreparedScene,
    ray: Ray,
    max_specular: u32,
    min_scatter: u32,
    rng: &mut CounterRng,
) -> (Option<VisiblePoint>, Rgb) {
    let path = trace_camera_path(scene, ray, max_specular, min_scatter, rng);
    (path.visible, path.emitted)
}

/// [`first_diffuse_hit`], also counting the specular bounces of a path that found no
/// diffuse point.
#[must_use]
pub fn trace_camera_path(
    scene: &PreparedScene,
    mut ray: Ray,
    max_specular: u32,
    min_scatter: u32,
    rng: &mut CounterRng,
) -> CameraPath {
    let mut throughput = Rgb::WHITE;
    let mut emitted = Rgb::BLACK;
    let mut bounces = 0;
    let mut first_material = None;
    for bounce in 0..=max_specular {
        bounces = bounce;
        let Some((_, si)) = scene.intersect(&ray) else {
            break;
        };
        first_material.get_or_insert(si.material);
        let wo = -ray.dir;
        if bounce >= min_scatter {
            emitted += throughput * scene.emitted(&si, wo);
        }
        let material = &scene.scene.materials[si.material as usize];
        let bsdf = Bsdf::new(&scene.scene, material, &si);
        if bsdf.has_diffuse() {
            return CameraPath {
                visible: Some(VisiblePoint {
                    si,
                    wo,
                    throughput,
                    specular_bounces: bounce,
                    emitted,
                }),
                emitted,
                specular_bounces: bounce,
                first_material,
            };
        }
        if bounce == max_specular {
            break;
        }
        // Purely specular surface: continue along a sampled delta lobe.
        let (u_lobe, u) = (rng.next_f32(), rng.next_2d());
        let Some(s) = bsdf.sample(wo, u_lobe, u, TransportMode::Radiance) else {
            break;
        };
        if !s.is_specular {
            break;
        }
        throughput *= s.weight;
        ray = Ray::new(offset_origin(si.p, si.ng, s.wi), s.wi);
    }
    CameraPath {
        visible: None,
        emitted,
        specular_bounces: bounces,
        first_material,
    }
}

/// Pixels of a `width × height` image in tile order (16 × 16 tiles, row by row inside a
/// tile), the order coherent queries are issued in.
pub fn pixels_in_tile_order(width: u32, height: u32) -> impl Iterator<Item = (u32, u32)> {
    const TILE: u32 = 16;
    let tiles_x = width.div_ceil(TILE);
    let tiles_y = height.div_ceil(TILE);
    (0..tiles_y * tiles_x).flat_map(move |t| {
        let (x0, y0) = ((t % tiles_x) * TILE, (t / tiles_x) * TILE);
        let (x1, y1) = ((x0 + TILE).min(width), (y0 + TILE).min(height));
        (y0..y1).flat_map(move |y| (x0..x1).map(move |x| (x, y)))
    })
}

/// The visible point through the centre of every pixel, in tile order, for pixels that see
/// a diffuse surface (seeded per pixel, so the set does not depend on anything else).
#[must_use]
pub fn visible_points(
    scene: &PreparedScene,
    camera: &Camera,
    width: u32,
    height: u32,
    seed: u64,
) -> Vec<((u32, u32), VisiblePoint)> {
    pixels_in_tile_order(width, height)
        .filter_map(|(x, y)| {
            let pixel = u64::from(y) * u64::from(width) + u64::from(x);
            let mut rng = CounterRng::new(crate::sampling::Domain::Pixel, seed, pixel, 0);
            let ray = camera.generate_ray(Vec2::new(x as f32 + 0.5, y as f32 + 0.5), width, height);
            first_diffuse_hit(scene, ray, 8, 0, &mut rng)
                .0
                .map(|v| ((x, y), v))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tile_order_visits_every_pixel_once() {
        let mut seen: Vec<(u32, u32)> = pixels_in_tile_order(37, 20).collect();
        assert_eq!(seen.len(), 37 * 20);
        assert_eq!(&seen[..3], &[(0, 0), (1, 0), (2, 0)]);
        assert_eq!(seen[16], (0, 1), "row by row inside the first tile");
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), 37 * 20);
    }
}
