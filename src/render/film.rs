use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use crate::color::Rgb;
use crate::image::Image;
use crate::math::Vec2;
use crate::render::PathTracer;
use crate::sampling::{CounterRng, Domain};
use crate::scene::Camera;
use crate::shading::PreparedScene;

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
    let nonfinite = AtomicU64::new(0);
    let image = render_tiles(
        w,
        h,
        || (),
        progress,
        |(), tile| {
            let mut px = Vec::with_capacity(tile.pixel_count());
            let mut bad = 0;
            for (x, y) in tile.pixels() {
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
            nonfinite.fetch_add(bad, Ordering::Relaxed);
            px
        },
    );
    let stats = RenderStats {
        samples: u64::from(w) * u64::from(h) * u64::from(settings.spp),
        nonfinite_samples: nonfinite.into_inner(),
        render_s: start.elapsed().as_secs_f64(),
    };
    (image, stats)
}

/// A rectangle of pixels, `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Tile {
    pub fn pixel_count(&self) -> usize {
        ((self.x1 - self.x0) * (self.y1 - self.y0)) as usize
    }

    /// The tile's pixels, row by row.
    pub fn pixels(self) -> impl Iterator<Item = (u32, u32)> {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| (x, y)))
    }
}

/// Renders a `w × h` image as [`TILE`]-sized tiles in parallel on the current rayon pool:
/// `shade(state, tile)` returns the tile's pixels row by row, with `state` made by `init`
/// once per worker split (scratch memory); `progress(pixels_done)` is called after each
/// tile. Tiles are independent, so the image does not depend on the thread count.
pub(crate) fn render_tiles<S>(
    w: u32,
    h: u32,
    init: impl Fn() -> S + Sync + Send,
    progress: &(dyn Fn(u64) + Sync),
    shade: impl Fn(&mut S, Tile) -> Vec<Rgb> + Sync + Send,
) -> Image {
    let tiles_x = w.div_ceil(TILE);
    let tiles: Vec<Tile> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty)))
        .map(|(tx, ty)| {
            let (x0, y0) = (tx * TILE, ty * TILE);
            Tile {
                x0,
                y0,
                x1: (x0 + TILE).min(w),
                y1: (y0 + TILE).min(h),
            }
        })
        .collect();
    let done = AtomicU64::new(0);
    let rendered: Vec<(Tile, Vec<Rgb>)> = tiles
        .par_iter()
        .map_init(init, |state, &tile| {
            let px = shade(state, tile);
            debug_assert_eq!(px.len(), tile.pixel_count());
            progress(done.fetch_add(px.len() as u64, Ordering::Relaxed) + px.len() as u64);
            (tile, px)
        })
        .collect();
    let mut image = Image::new(w as usize, h as usize);
    for (tile, px) in rendered {
        for ((x, y), p) in tile.pixels().zip(px) {
            image.set(x as usize, y as usize, p.0);
        }
    }
    image
}
