//! A frame's camera side kept for the next frame, and the render that recomputes only
//! what the edits since reached.
//!
//! Per frame, in order:
//! 1. **Marks.** A sample is re-traced (camera path and shadow ray) when the light set
//!    changed, when its camera segment or its shadow ray meets a swept box, when its
//!    diffuse point's material changed, or — for samples seen through a specular chain,
//!    whose later segments are not kept — when any object or material changed.
//! 2. **Re-trace.** A re-traced sample whose diffuse point is bit for bit the kept one
//!    keeps its density estimates; one with a new point gathers afresh.
//! 3. **Reverse queries.** Each changed indirect ray is added to (or subtracted from) the
//!    exact sum of every kept sample that counts it, found through the hierarchy of
//!    gather balls (`regions.rs`); each changed caustic ray marks the kept caustic
//!    estimates it may enter. Past [`REVERSE_MAX_FRACTION`] of the map's rays changed,
//!    the sums are recomputed instead (the same bits, by a query per sample).
//! 4. **Gather.** New points get their radius from the rest rays and both estimates from
//!    scratch; marked caustic estimates are queried again.
//! 5. **Compose** every pixel from its samples' terms.
//!
//! Every term is a function of the frame alone — the camera path and shadow ray of the
//! frame's scene, the radius of the rest rays, the exact sum of the rays counted — so the
//! image equals, bit for bit, the same frame rendered from scratch.

use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;

use super::changes::FrameChanges;
use super::exact_sum::Quantum;
use super::gather::GatherRule;
use super::kept_sample::{CHAIN, HIT, KeptSample, MET_SURFACE, SHADOW_RAY, SHADOW_TO_INFINITY};
use super::regions::{Ball, BallHierarchy};
use super::rest_radius::{RestMap, RestRadius};
use super::scratch_pool::ScratchPool;
use super::shade::{camera_ray, trace_sample};
use crate::color::Rgb;
use crate::image::Image;
use crate::math::{Aabb, Vec3};
use crate::paths::{PathStore, StoredRay};
use crate::raymap::geometry::{Seg, clip_interval};
use crate::raymap::{KnnQuery, Metric, RayMap};
use crate::render::{DensityCache, RenderSettings, is_caustic, is_global};
use crate::scene::Camera;
use crate::shading::PreparedScene;

/// Beyond this fraction of a map's rays changed (removed plus added), its estimates are
/// recomputed by a query per sample instead of updated ray by ray: both visit every
/// (sample, ray) pair they count, and past half of the pairs the per-sample queries are
/// the cheaper walk.
const REVERSE_MAX_FRACTION: f64 = 0.5;

/// Work marks of one frame.
const RESHADE: u8 = 1;
const GATHER_NEW: u8 = 2;
const INDIRECT_NEW: u8 = 4;
const CAUSTIC_NEW: u8 = 8;
const INDIRECT_PATCHED: u8 = 16;

/// What one render did, counts and milliseconds.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct FrameStats {
    /// Every sample was traced and gathered afresh (no kept frame could be used).
    pub from_scratch: bool,
    /// Pixel samples.
    pub samples: u64,
    /// Samples whose camera path and shadow ray were traced again.
    pub reshaded: u64,
    /// Samples at a new diffuse point: radius and both estimates from scratch.
    pub gathered: u64,
    /// Kept points whose indirect sum was recomputed by a query.
    pub indirect_recomputed: u64,
    /// Kept points whose indirect sum was updated by changed rays.
    pub indirect_patched: u64,
    /// Kept points whose caustic estimate was queried again.
    pub caustic_recomputed: u64,
    /// Density terms (indirect and caustic, two per sample with a diffuse point).
    pub density_terms: u64,
    /// Of those, terms whose value was computed or updated this frame.
    pub density_terms_updated: u64,
    /// Pixels of the image.
    pub pixels: u64,
    /// Pixels none of whose samples any change reached (camera path, shadow ray, gather
    /// regions): their values are the kept frame's, bit for bit.
    pub untouched_pixels: u64,
    /// Samples left out of their pixel because their radiance was not finite.
    pub nonfinite_samples: u64,
    /// Changed indirect rays (removed plus added) since the kept frame.
    pub indirect_rays_changed: u64,
    /// Changed caustic rays since the kept frame.
    pub caustic_rays_changed: u64,
    /// (sample, changed ray) pairs the reverse queries tested exactly.
    pub pairs_tested: u64,
    /// Time marking samples, ms.
    pub mark_ms: f64,
    /// Time re-tracing camera paths and shadow rays, ms.
    pub reshade_ms: f64,
    /// Time in the reverse queries (hierarchy builds included), ms.
    pub reverse_ms: f64,
    /// Time refining the ray maps around new points, ms.
    pub refine_ms: f64,
    /// Time in the per-sample estimates, ms.
    pub gather_ms: f64,
    /// Time composing the pixels, ms.
    pub compose_ms: f64,
    /// The whole render, ms.
    pub total_ms: f64,
}

impl FrameStats {
    /// Fraction of the samples re-traced.
    #[must_use]
    pub fn reshaded_fraction(&self) -> f64 {
        self.reshaded as f64 / self.samples.max(1) as f64
    }

    /// Fraction of the density terms computed or updated.
    #[must_use]
    pub fn density_updated_fraction(&self) -> f64 {
        self.density_terms_updated as f64 / self.density_terms.max(1) as f64
    }
}

/// What a render reads: the scene as of the last update, the view, the engine's rays and
/// their density maps, the rest radii.
pub(crate) struct FrameInputs<'a> {
    pub scene: &'a PreparedScene,
    pub camera: &'a Camera,
    pub settings: &'a RenderSettings,
    pub rule: GatherRule,
    pub store: &'a PathStore,
    pub maps: &'a mut DensityCache,
    pub rest: &'a RestRadius,
    pub quantum: Quantum,
}

/// The kept camera side of the last frame: every pixel sample's terms (128 bytes each),
/// in tile order, pixel by pixel.
pub struct FrameCache {
    /// The indirect map's root box the sums were indexed against.
    root: Aabb,
    camera: Camera,
    settings: RenderSettings,
    rule: GatherRule,
    quantum: Quantum,
    samples: Vec<KeptSample>,
    /// Indirect and caustic rays in the store as of this frame.
    rays: [usize; 2],
    /// Query scratch of the gather phase, kept between frames.
    scratch: ScratchPool,
}

impl std::fmt::Debug for FrameCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameCache")
            .field("samples", &self.samples.len())
            .finish_non_exhaustive()
    }
}

/// Pixel `i` of a `w × h` image in tile order (16 × 16 tiles, rows of tiles top to bottom,
/// row by row inside a tile), as [`crate::render::pixels_in_tile_order`] lists them.
fn tile_order_pixel(i: usize, w: u32, h: u32) -> (u32, u32) {
    const T: usize = 16;
    let (w, h) = (w as usize, h as usize);
    let ty = i / (T * w);
    let o = i - ty * T * w;
    let th = T.min(h - ty * T);
    let tx = o / (T * th);
    let local = o - tx * T * th;
    let tw = T.min(w - tx * T);
    ((tx * T + local % tw) as u32, (ty * T + local / tw) as u32)
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

/// `b` grown by what the pushed ends of camera and shadow rays may add: offsets of up to
/// 10⁻⁴ m, or 2·10⁻⁶ of the coordinates (`math::offset_origin`), twice over.
fn grown(b: &Aabb) -> Aabb {
    let scale = b.min.abs().max(b.max.abs()).max_element();
    let pad = Vec3::splat(2e-4 + 4e-6 * scale);
    Aabb::new(b.min - pad, b.max + pad)
}

/// True when the segment from `a` along unit `d` for `len` metres meets a box.
fn meets_any(a: Vec3, d: Vec3, len: f32, boxes: &[Aabb]) -> bool {
    boxes
        .iter()
        .any(|b| clip_interval(a, d, 0.0, len, b).is_some())
}

/// True when the segment from `a` to `b` meets a box.
fn segment_meets_any(a: Vec3, b: Vec3, boxes: &[Aabb]) -> bool {
    let v = b - a;
    let len = v.length();
    if len.is_nan() || len <= 0.0 {
        return boxes.iter().any(|x| x.contains(a));
    }
    meets_any(a, v / len, len, boxes)
}

impl FrameCache {
    /// True when a render with these inputs can start from this frame.
    pub(crate) fn serves(
        &self,
        camera: &Camera,
        settings: &RenderSettings,
        rule: &GatherRule,
        root: Aabb,
    ) -> bool {
        self.camera == *camera
            && self.settings == *settings
            && self.rule == *rule
            && self.root == root
    }

    /// Bytes held per pixel sample.
    #[must_use]
    pub fn bytes_per_sample() -> usize {
        std::mem::size_of::<KeptSample>()
    }

    /// Renders a frame from scratch and keeps its camera side.
    pub(crate) fn render_new(
        inputs: FrameInputs<'_>,
        root: Aabb,
    ) -> (FrameCache, Image, FrameStats) {
        let count = inputs.settings.width as usize
            * inputs.settings.height as usize
            * inputs.settings.spp as usize;
        let mut cache = FrameCache {
            root,
            camera: inputs.camera.clone(),
            settings: inputs.settings.clone(),
            rule: inputs.rule,
            quantum: inputs.quantum,
            samples: (0..count).map(|_| KeptSample::default()).collect(),
            rays: [0; 2],
            scratch: ScratchPool::default(),
        };
        let (image, stats) = cache.run(inputs, None);
        (cache, image, stats)
    }

    /// Renders the next frame from this one, given what changed since.
    pub(crate) fn render_update(
        &mut self,
        inputs: FrameInputs<'_>,
        changes: &FrameChanges,
    ) -> (Image, FrameStats) {
        self.run(inputs, Some(changes))
    }

    fn run(
        &mut self,
        inputs: FrameInputs<'_>,
        changes: Option<&FrameChanges>,
    ) -> (Image, FrameStats) {
        let start = Instant::now();
        let FrameInputs {
            scene,
            camera,
            settings,
            rule,
            store,
            maps,
            rest,
            quantum,
        } = inputs;
        let spp = settings.spp as usize;
        let (w, h) = (settings.width, settings.height);
        let n = self.samples.len();
        let mut stats = FrameStats {
            from_scratch: changes.is_none(),
            samples: n as u64,
            ..FrameStats::default()
        };

        if changes.is_none_or(|c| !c.is_empty()) {
            let (g, c) = store.rays().fold((0, 0), |(g, c), (_, r)| {
                (
                    g + usize::from(is_global(r)),
                    c + usize::from(is_caustic(r)),
                )
            });
            self.rays = [g, c];
        }
        // 1. Marks.
        let t = Instant::now();
        let marks: Vec<AtomicU8> = match changes {
            None => (0..n).map(|_| AtomicU8::new(RESHADE)).collect(),
            Some(c) => self.marks(c, camera, settings),
        };
        let quantum_changed = quantum != self.quantum;
        self.quantum = quantum;
        stats.mark_ms = ms(t);

        // 2. Re-trace.
        let t = Instant::now();
        let reshaded = AtomicU64::new(0);
        self.samples
            .par_iter_mut()
            .zip(&marks)
            .enumerate()
            .for_each(|(i, (kept, mark))| {
                if mark.load(Ordering::Relaxed) & RESHADE == 0 {
                    return;
                }
                reshaded.fetch_add(1, Ordering::Relaxed);
                let pixel = tile_order_pixel(i / spp, w, h);
                let fresh = trace_sample(scene, camera, settings, pixel, (i % spp) as u32);
                let same_point = changes.is_some()
                    && kept.hit()
                    && fresh.hit()
                    && kept.p.to_array().map(f32::to_bits) == fresh.p.to_array().map(f32::to_bits)
                    && kept.n.to_array().map(f32::to_bits) == fresh.n.to_array().map(f32::to_bits);
                if same_point {
                    let global = kept.global.get();
                    let (radius, caustic, reach) = (kept.radius, kept.caustic, kept.caustic_reach);
                    *kept = fresh;
                    kept.global.set(global);
                    kept.radius = radius;
                    kept.caustic = caustic;
                    kept.caustic_reach = reach;
                } else {
                    *kept = fresh;
                    if kept.hit() {
                        mark.fetch_or(GATHER_NEW, Ordering::Relaxed);
                    }
                }
            });
        stats.reshaded = reshaded.into_inner();
        stats.reshade_ms = ms(t);

        // 3. Reverse queries (or recomputation) of the kept estimates.
        let t = Instant::now();
        let (global_map, caustic_map) = maps.maps();
        if let Some(c) = changes {
            let unknown = c.rays_unknown;
            let pick = |keep: fn(&StoredRay) -> bool| -> Vec<(bool, &StoredRay)> {
                c.removed
                    .iter()
                    .map(|r| (false, r))
                    .chain(c.added.iter().map(|r| (true, r)))
                    .filter(|(_, r)| keep(r))
                    .collect()
            };
            let global_changed = if unknown { Vec::new() } else { pick(is_global) };
            let caustic_changed = if unknown {
                Vec::new()
            } else {
                pick(is_caustic)
            };
            stats.indirect_rays_changed = global_changed.len() as u64;
            stats.caustic_rays_changed = caustic_changed.len() as u64;
            let too_many =
                |changed: usize, rays: usize| changed as f64 > REVERSE_MAX_FRACTION * rays as f64;
            let recompute_global =
                unknown || quantum_changed || too_many(global_changed.len(), self.rays[0]);
            let recompute_caustic = unknown || too_many(caustic_changed.len(), self.rays[1]);
            let samples = &self.samples;
            let kept_point = |i: usize, extra: u8| {
                samples[i].hit() && marks[i].load(Ordering::Relaxed) & (GATHER_NEW | extra) == 0
            };
            if recompute_global {
                mark_all(&marks, samples, INDIRECT_NEW);
            } else if !global_changed.is_empty() {
                let hierarchy = BallHierarchy::build(n, rule.metric == Metric::TangentPlane, |i| {
                    let s = &samples[i];
                    (kept_point(i, 0) && s.radius > 0.0).then_some(Ball {
                        p: s.p,
                        n: s.n,
                        r: s.radius,
                    })
                });
                // Atomic adds: integer additions in any order give the same bits (and per-
                // worker arrays of deltas, tried instead, were no faster and cost
                // samples × threads of memory).
                stats.pairs_tested += reverse_parallel(
                    &global_changed,
                    global_map,
                    &hierarchy,
                    |i, b, added, ray, seg| {
                        let q = rule.query(b.p, b.n, rule.k);
                        let Some(units) =
                            rule.contribution_of_seg(global_map, seg, ray, &q, b.r, quantum)
                        else {
                            return;
                        };
                        let s = &samples[i];
                        if added {
                            s.global.add(units);
                        } else {
                            s.global.sub(units);
                        }
                        marks[i].fetch_or(INDIRECT_PATCHED, Ordering::Relaxed);
                    },
                );
            }
            if recompute_caustic {
                mark_all(&marks, samples, CAUSTIC_NEW);
            } else if !caustic_changed.is_empty() {
                let hierarchy = BallHierarchy::build(n, rule.metric == Metric::TangentPlane, |i| {
                    let s = &samples[i];
                    kept_point(i, CAUSTIC_NEW).then_some(Ball {
                        p: s.p,
                        n: s.n,
                        r: s.caustic_reach,
                    })
                });
                stats.pairs_tested += reverse_parallel(
                    &caustic_changed,
                    caustic_map,
                    &hierarchy,
                    |i, b, _, _, seg| {
                        let q = rule.query(b.p, b.n, rule.caustic_k);
                        if GatherRule::reaches_caustic(caustic_map, seg, &q, b.r) {
                            marks[i].fetch_or(CAUSTIC_NEW, Ordering::Relaxed);
                        }
                    },
                );
            }
        }
        stats.reverse_ms = ms(t);

        // 4. Refinement around the new points, then the estimates.
        let t = Instant::now();
        // The shared rest map, or, while another render holds it (perhaps this thread,
        // re-entered by work stealing from the parallel estimates below), a map of this
        // render's own: the same radii, and no render waits for another.
        let (mut shared, mut own);
        let rest_tree: &mut RayMap = match rest.try_map() {
            Some(guard) => {
                shared = guard;
                &mut shared
            }
            None => {
                own = rest.fresh_map();
                &mut own
            }
        };
        let mut rest_map = rest.with(rest_tree);
        self.refine(&marks, maps, &mut rest_map, store, changes.is_none());
        stats.refine_ms = ms(t);
        let t = Instant::now();
        let (global_map, caustic_map) = maps.maps();
        let rest_map = &rest_map;
        let counts = [AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)];
        self.samples
            .par_iter_mut()
            .zip(&marks)
            .with_min_len(1024)
            .for_each_init(
                || self.scratch.take(),
                |pooled, (s, mark)| {
                    let pooled = &mut **pooled;
                    let (rest_state, caustic_state, scratch, found) = (
                        &mut pooled.rest,
                        &mut pooled.caustic,
                        &mut pooled.range,
                        &mut pooled.found,
                    );
                    let m = mark.load(Ordering::Relaxed);
                    if !s.hit() || m & (GATHER_NEW | INDIRECT_NEW | CAUSTIC_NEW) == 0 {
                        return;
                    }
                    let q = rule.query(s.p, s.n, rule.k);
                    if m & GATHER_NEW != 0 {
                        counts[0].fetch_add(1, Ordering::Relaxed);
                        s.radius = rest_map.radius(&q, rest_state, found);
                    } else {
                        if m & INDIRECT_NEW != 0 {
                            counts[1].fetch_add(1, Ordering::Relaxed);
                        }
                        if m & CAUSTIC_NEW != 0 {
                            counts[2].fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    if m & (GATHER_NEW | INDIRECT_NEW) != 0 {
                        let sum = rule
                            .indirect_sum(global_map, store, &q, s.radius, quantum, scratch, found);
                        s.global.set(sum);
                    }
                    if m & (GATHER_NEW | CAUSTIC_NEW) != 0 {
                        let qc = rule.query(s.p, s.n, rule.caustic_k);
                        let (e, reach) =
                            rule.caustic(caustic_map, store, &qc, s.radius, caustic_state, found);
                        s.caustic = e;
                        s.caustic_reach = reach;
                    }
                },
            );
        let [gathered, indirect, caustic] = counts.map(AtomicU64::into_inner);
        stats.gathered = gathered;
        stats.indirect_recomputed = indirect;
        stats.caustic_recomputed = caustic;
        stats.gather_ms = ms(t);

        // 5. Compose.
        let t = Instant::now();
        let hits = self.samples.iter().filter(|s| s.hit()).count() as u64;
        stats.indirect_patched = marks
            .iter()
            .filter(|m| {
                let m = m.load(Ordering::Relaxed);
                m & INDIRECT_PATCHED != 0 && m & (GATHER_NEW | INDIRECT_NEW) == 0
            })
            .count() as u64;
        stats.density_terms = 2 * hits;
        stats.density_terms_updated = 2 * stats.gathered
            + stats.indirect_recomputed
            + stats.caustic_recomputed
            + stats.indirect_patched;
        stats.pixels = (n / spp.max(1)) as u64;
        stats.untouched_pixels = marks
            .par_chunks(spp.max(1))
            .filter(|px| px.iter().all(|m| m.load(Ordering::Relaxed) == 0))
            .count() as u64;
        let (image, nonfinite) = self.compose();
        stats.nonfinite_samples = nonfinite;
        stats.compose_ms = ms(t);
        stats.total_ms = ms(start);
        (image, stats)
    }

    /// Which samples the changes reach (see the module docs).
    fn marks(&self, c: &FrameChanges, camera: &Camera, settings: &RenderSettings) -> Vec<AtomicU8> {
        let spp = settings.spp as usize;
        let (w, h) = (settings.width, settings.height);
        let boxes: Vec<Aabb> = c.swept.iter().map(grown).collect();
        let geometry = !boxes.is_empty();
        let eye = camera.position();
        self.samples
            .par_iter()
            .enumerate()
            .map(|(i, s)| {
                let reshade = c.lights
                    || (s.flags & CHAIN != 0 && (geometry || !c.materials.is_empty()))
                    || (s.flags & (HIT | MET_SURFACE) != 0
                        && c.materials.binary_search(&s.material).is_ok())
                    || (geometry && {
                        let camera_meets = if s.hit() {
                            segment_meets_any(eye, s.p, &boxes)
                        } else {
                            let pixel = tile_order_pixel(i / spp, w, h);
                            let (ray, _) = camera_ray(camera, settings, pixel, (i % spp) as u32);
                            meets_any(ray.origin, ray.dir, f32::INFINITY, &boxes)
                        };
                        camera_meets
                            || (s.flags & SHADOW_RAY != 0
                                && if s.flags & SHADOW_TO_INFINITY != 0 {
                                    meets_any(s.p, s.shadow_end, f32::INFINITY, &boxes)
                                } else {
                                    segment_meets_any(s.p, s.shadow_end, &boxes)
                                })
                    });
                AtomicU8::new(if reshade { RESHADE } else { 0 })
            })
            .collect()
    }

    /// Refines the maps where samples gather afresh: the leaves holding their points in
    /// parallel, then lazily along a sparse subset of their queries.
    fn refine(
        &self,
        marks: &[AtomicU8],
        maps: &mut DensityCache,
        rest: &mut RestMap<'_>,
        store: &PathStore,
        from_scratch: bool,
    ) {
        let spp = self.settings.spp as usize;
        let rule = self.rule;
        // From scratch, the first sample of every other pixel in each direction (the
        // leaves a query splits serve its neighbours too); after edits, every new point.
        let (w, h) = (self.settings.width, self.settings.height);
        let picked: Vec<(&KeptSample, u8)> = self
            .samples
            .iter()
            .zip(marks)
            .enumerate()
            .map(|(i, (s, m))| (i, s, m.load(Ordering::Relaxed)))
            .filter(|&(i, s, m)| {
                if !s.hit() || m & (GATHER_NEW | INDIRECT_NEW | CAUSTIC_NEW) == 0 {
                    return false;
                }
                if !from_scratch {
                    return true;
                }
                let (x, y) = tile_order_pixel(i / spp, w, h);
                i % spp == 0 && x % 2 == 0 && y % 2 == 0
            })
            .map(|(_, s, m)| (s, m))
            .collect();
        if picked.is_empty() {
            return;
        }
        let points: Vec<Vec3> = picked.iter().map(|(s, _)| s.p).collect();
        rest.refine_around(&points);
        let (global, caustic) = maps.maps_mut();
        global.refine_around(store, &points);
        caustic.refine_around(store, &points);
        // Then the queries themselves, lazily, on a sparse subset: what else they reach.
        let mut pooled = self.scratch.take();
        let pooled = &mut *pooled;
        let (rest_state, caustic_state, scratch, found) = (
            &mut pooled.rest,
            &mut pooled.caustic,
            &mut pooled.range,
            &mut pooled.found,
        );
        for (s, m) in picked.iter().step_by(if from_scratch { 1 } else { 4 }) {
            let q = rule.query(s.p, s.n, rule.k);
            let r = if m & GATHER_NEW != 0 {
                rest.warm_radius(&q, rest_state, found)
            } else {
                s.radius
            };
            if r <= 0.0 {
                continue;
            }
            if m & (GATHER_NEW | INDIRECT_NEW) != 0 {
                global.range(store, &rule.superset(&q, r), scratch, found);
            }
            if m & (GATHER_NEW | CAUSTIC_NEW) != 0 {
                let qc = KnnQuery {
                    max_distance: r,
                    ..rule.query(s.p, s.n, rule.caustic_k)
                };
                caustic.knn(store, &qc, caustic_state, found);
            }
        }
    }

    /// The image from the kept samples, and how many samples were left out as not finite.
    fn compose(&self) -> (Image, u64) {
        let spp = self.settings.spp as usize;
        let (w, h) = (self.settings.width, self.settings.height);
        let quantum = self.quantum;
        let pixels: Vec<(Rgb, u64)> = self
            .samples
            .par_chunks(spp)
            .map(|px| {
                let mut sum = Rgb::BLACK;
                let mut bad = 0;
                for s in px {
                    let global = GatherRule::indirect_irradiance(s.global.get(), s.radius, quantum);
                    let l = s.radiance(global);
                    if l.is_finite() {
                        sum += l;
                    } else {
                        bad += 1;
                    }
                }
                (sum / spp as f32, bad)
            })
            .collect();
        let mut image = Image::new(w as usize, h as usize);
        let mut nonfinite = 0;
        for (i, (p, bad)) in pixels.into_iter().enumerate() {
            let (x, y) = tile_order_pixel(i, w, h);
            image.set(x as usize, y as usize, p.0);
            nonfinite += bad;
        }
        (image, nonfinite)
    }
}

/// Sets `mark` on every sample with a diffuse point that does not gather afresh.
fn mark_all(marks: &[AtomicU8], samples: &[KeptSample], mark: u8) {
    marks.par_iter().zip(samples).for_each(|(m, s)| {
        if s.hit() && m.load(Ordering::Relaxed) & GATHER_NEW == 0 {
            m.fetch_or(mark, Ordering::Relaxed);
        }
    });
}

/// Offers each changed ray (`added`, ray) of `map` to the samples near its indexed
/// segment, in order: `test(sample, ball, added, ray, segment)`. Returns the pairs
/// offered.
fn reverse(
    changed: &[(bool, &StoredRay)],
    map: &RayMap,
    hierarchy: &BallHierarchy,
    mut test: impl FnMut(usize, &Ball, bool, &StoredRay, &Seg),
) -> u64 {
    let mut stack = Vec::new();
    let mut pairs = 0;
    for &(added, ray) in changed {
        let Some(seg) = map.seg(ray) else {
            continue;
        };
        hierarchy.for_each_near(&seg, &mut stack, |i, b| {
            pairs += 1;
            test(i, b, added, ray, &seg);
        });
    }
    pairs
}

/// [`reverse`] over chunks of `changed` in parallel (`test` must be safe to run at once).
fn reverse_parallel(
    changed: &[(bool, &StoredRay)],
    map: &RayMap,
    hierarchy: &BallHierarchy,
    test: impl Fn(usize, &Ball, bool, &StoredRay, &Seg) + Sync,
) -> u64 {
    changed
        .par_chunks(64)
        .map(|chunk| reverse(chunk, map, hierarchy, &test))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::pixels_in_tile_order;

    #[test]
    fn tile_order_pixels_by_index() {
        for (w, h) in [(37, 20), (16, 16), (5, 3), (256, 256), (33, 47)] {
            for (i, p) in pixels_in_tile_order(w, h).enumerate() {
                assert_eq!(tile_order_pixel(i, w, h), p, "{w}x{h} pixel {i}");
            }
        }
    }
}
