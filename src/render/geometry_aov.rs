//! The geometry AOV of a camera (what `aov.exr` beside each reference render holds): per
//! pixel centre, the distance to the first surface, its position, its shading normal and
//! its instance — the input of the edge-band masks in [`crate::image::edge`]. Like the
//! reference AOVs, depth, position and normal are averaged over the pixel (a 4 × 4 grid
//! of samples), so normals come out shorter where a pixel straddles a crease.

use rayon::prelude::*;

use crate::image::Channels;
use crate::math::Vec2;
use crate::scene::Camera;
use crate::shading::PreparedScene;

/// Sub-pixel samples per axis.
const GRID: u32 = 4;

/// Channels `depth` (metres along the camera ray; misses count 0), `P.X/Y/Z` (world
/// position, metres), `N.X/Y/Z` (shading normal facing the camera), each averaged over
/// the pixel, and `shape` (instance index seen through the pixel centre; −1 for a miss)
/// of a `width × height` image.
#[must_use]
pub fn geometry_aov(scene: &PreparedScene, camera: &Camera, width: u32, height: u32) -> Channels {
    let names = ["depth", "P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "shape"];
    let rows: Vec<Vec<[f32; 8]>> = (0..height)
        .into_par_iter()
        .map(|y| {
            (0..width)
                .map(|x| {
                    let mut sum = [0.0f32; 8];
                    for j in 0..GRID * GRID {
                        let sub = Vec2::new((j % GRID) as f32 + 0.5, (j / GRID) as f32 + 0.5);
                        let film = Vec2::new(x as f32, y as f32) + sub / GRID as f32;
                        let v = sample(scene, camera, film, width, height);
                        for (s, v) in sum.iter_mut().zip(v).take(7) {
                            *s += v / (GRID * GRID) as f32;
                        }
                    }
                    let centre = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                    sum[7] = sample(scene, camera, centre, width, height)[7];
                    sum
                })
                .collect()
        })
        .collect();
    let mut channels = Channels::new();
    // Row-major, top row first.
    for (c, name) in names.iter().enumerate() {
        channels.insert(
            (*name).to_string(),
            rows.iter().flatten().map(|px| px[c]).collect(),
        );
    }
    channels
}

/// depth, P, N, shape through film position `film` (pixels).
fn sample(scene: &PreparedScene, camera: &Camera, film: Vec2, width: u32, height: u32) -> [f32; 8] {
    let ray = camera.generate_ray(film, width, height);
    match scene.intersect(&ray) {
        None => [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0],
        Some((hit, si)) => {
            let n = if si.ns.dot(ray.dir) > 0.0 {
                -si.ns
            } else {
                si.ns
            };
            let p = si.p;
            [hit.t, p.x, p.y, p.z, n.x, n.y, n.z, hit.instance as f32]
        }
    }
}
