use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::color::Rgb;
use crate::image::Image;
use crate::math::Vec2;
use crate::render::{PathTracer, PreparedScene};
use crate::sampling::{CounterRng, Domain};
use crate::scene::Camera;

/// Image and sampling settings of a render.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    /// Scene seed; pixel samples depend only on (seed, pixel, sample index).
    pub seed: u64,
    /// Maximum path length in segments, camera ray included (12 = Mitsuba's default used by
    /// the reference renders).
    pub max_depth: u32,
    /// Count only light that scattered at least this many times (0 = the full image, 2 =
    /// the indirect image).
    pub min_scatter: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            spp: 64,
            seed: 0,
            max_depth: 12,
            min_scatter: 0,
        }
    }
}

impl RenderSettings {
    /// Checks that every value is usable.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |m: &str| Err(crate::Error::InvalidSetting(m.to_string()));
        if self.width == 0 || self.height == 0 {
            return bad("image width and height must be at least 1 pixel");
        }
        if u64::from(self.width) * u64::from(self.height) > 1 << 28 {
            return bad("image is larger than 2^28 pixels");
        }
        if self.spp == 0 {
            return bad("--spp must be at least 1");
        }
        if self.max_depth == 0 {
            return bad("--max-depth must be at least 1 (the camera ray)");
        }
        Ok(())
    }
}

/// What a render did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RenderStats {
    /// Camera samples traced.
    pub samples: u64,
    /// Samples whose radiance was NaN or infinite and was therefore dropped.
    pub nonfinite_samples: u64,
    /// Wall time, seconds.
    pub render_s: f64,
}

/// Side length of the square tiles rendered as independent parallel tasks, pixels.
const TILE: u32 = 16;

/// Renders `scene` through `camera` with the reference path tracer. Tiles are rendered in
/// parallel on the current rayon pool; `progress(pixels_done)` is called after each tile.
#[must_use]
pub fn render_image(
    scene: &PreparedScene,
    camera: &Camera,
    settings: &RenderSettings,
    progress: &(dyn Fn(u64) + Sync),
) -> (Image, RenderStats) {
    let start = Instant::now();
    let tracer = PathTracer {
        max_depth: settings.max_depth,
        min_scatter: settings.min_scatter,
        ..Default::default()
    };
    let (w, h) = (settings.width, settings.height);
    let tiles_x = w.div_ceil(TILE);
    let tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty)))
        .collect();
    let done = AtomicU64::new(0);
    let nonfinite = AtomicU64::new(0);
    let rendered: Vec<(u32, u32, Vec<Rgb>)> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let (x0, y0) = (tx * TILE, ty * TILE);
            let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
            let mut px = Vec::with_capacity(((x1 - x0) * (y1 - y0)) as usize);
            let mut bad = 0;
            for y in y0..y1 {
                for x in x0..x1 {
                    let pixel = u64::from(y) * u64::from(w) + u64::from(x);
                    let mut sum = Rgb::BLACK;
                    for s in 0..settings.spp {
                        let mut rng = CounterRng::new(Domain::Pixel, settings.seed, pixel, s);
                        let film = Vec2::new(x as f32, y as f32) + rng.next_2d();
                        let ray = camera.generate_ray(film, w, h);
                        let l = tracer.li(scene, ray, &mut rng);
                        if l.is_finite() {
                            sum += l;
                        } else {
                            bad += 1;
                        }
                    }
                    px.push(sum / settings.spp as f32);
                }
            }
            nonfinite.fetch_add(bad, Ordering::Relaxed);
            let n = done.fetch_add(px.len() as u64, Ordering::Relaxed) + px.len() as u64;
            progress(n);
            (tx, ty, px)
        })
        .collect();
    let mut image = Image::new(w as usize, h as usize);
    for (tx, ty, px) in rendered {
        let (x0, y0) = (tx * TILE, ty * TILE);
        let tw = (x0 + TILE).min(w) - x0;
        for (i, p) in px.into_iter().enumerate() {
            let (x, y) = (x0 + i as u32 % tw, y0 + i as u32 / tw);
            image.set(x as usize, y as usize, p.0);
        }
    }
    let stats = RenderStats {
        samples: u64::from(w) * u64::from(h) * u64::from(settings.spp),
        nonfinite_samples: nonfinite.into_inner(),
        render_s: start.elapsed().as_secs_f64(),
    };
    (image, stats)
}
