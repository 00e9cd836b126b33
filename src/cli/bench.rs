use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use serde_json::json;

use raymap::baseline::{
    NeighbourSearch, PhotonMapKind, PhotonMapSearch, RayCache, RayCacheSettings, RayMapSearch,
};
use raymap::dynamic::FrameTimeTails;
use raymap::engine::{Engine, EngineSettings};
use raymap::load::load_scene;
use raymap::math::{Aabb, Vec3};
use raymap::photon::trace_photons;
use raymap::photon::trace_photons_with_stats;
use raymap::raymap::{KnnQuery, Neighbor, RayMap, RayMapSettings};
use raymap::render::visible_points;
use raymap::shading::PreparedScene;

use super::frames::{Timeline, frames_arg, pose_engine};
use super::options::{ExtensionArg, Integrator, SharedOptions};
use super::peak_memory::peak_resident_bytes;
use super::progress;
use super::suffix_time::{PathKeys, cut_suffixes, time_suffixes};
use super::usage::usage_bail;

/// `raymap bench …`: measurements printed as JSON.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// One kNN query per pixel (at the camera's first diffuse hits, tile order) through
    /// the ray map, the photon map and the ray cache, in the same process. Each structure
    /// runs the sequence `1 + repeat` times: `first_pass_queries_per_s` includes the ray
    /// map's lazy refinement, `queries_per_s` is the median of the later (steady-state)
    /// passes.
    Queries(QueriesArgs),
    /// Per frame of an animation, the engine's incremental update against a full retrace
    /// (fresh BVHs and light set, every photon path traced, a new unrefined ray map). The
    /// first frame initialises the engine and is not timed.
    Update(UpdateArgs),
}

/// Arguments of `raymap bench update`.
#[derive(Debug, Args)]
pub struct UpdateArgs {
    /// glTF scene (.gltf or .glb).
    scene_file: PathBuf,
    /// Animation file (animations/*.json) [default: the scene's first glTF animation].
    #[arg(long)]
    animation: Option<PathBuf>,
    /// Frames, half-open `A..B` (`A..` to the end), at least two: frame A initialises
    /// [default: every frame].
    #[arg(long)]
    frames: Option<String>,
    /// Frames per second; overrides an animation file's `fps`, required for glTF
    /// animations.
    #[arg(long, allow_negative_numbers = true)]
    fps: Option<f32>,
    #[command(flatten)]
    shared: SharedOptions,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Arguments of `raymap bench queries`.
#[derive(Debug, Args)]
pub struct QueriesArgs {
    /// glTF scene (.gltf or .glb).
    scene_file: PathBuf,
    #[command(flatten)]
    shared: SharedOptions,
    /// Also check every 16th ray-map answer against a scan over all rays; exit non-zero on
    /// any mismatch.
    #[arg(long)]
    verify: bool,
    /// Skip the ray cache (it is one to two orders of magnitude slower).
    #[arg(long)]
    no_ray_cache: bool,
    /// Timed passes per structure after the first; the passes of the structures are
    /// interleaved (so load from other processes hits all alike) and the median is
    /// reported.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    repeat: u32,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Queries(a) => queries(a),
        BenchCommand::Update(a) => update(a),
    }
}

/// Timing and neighbourhood size of one structure over the query sequence.
struct Measured {
    build_ms: f64,
    /// The first pass over the sequence (includes the ray map's lazy refinement).
    first_pass_s: f64,
    /// Later passes over the same sequence (steady state), one per repetition.
    pass_s: Vec<f64>,
    mean_radius: f64,
    full_answers: usize,
    memory_bytes: usize,
}

impl Measured {
    /// The median of the steady-state passes, seconds.
    fn query_s(&self) -> f64 {
        let mut v = self.pass_s.clone();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        }
    }
}

/// The first pass of `search` over `queries`: timing and the answers' mean k-th radius.
fn first_pass(
    search: &mut dyn NeighbourSearch,
    store: &raymap::paths::PathStore,
    queries: &[KnnQuery],
    build_ms: f64,
) -> Measured {
    let mut out: Vec<Neighbor> = Vec::new();
    let mut radius_sum = 0.0f64;
    let mut full = 0usize;
    let t = Instant::now();
    for q in queries {
        search.knn(store, q, &mut out);
        if out.len() == q.k {
            radius_sum += f64::from(out[q.k - 1].distance);
            full += 1;
        }
    }
    Measured {
        build_ms,
        first_pass_s: t.elapsed().as_secs_f64(),
        pass_s: Vec::new(),
        mean_radius: if full > 0 {
            radius_sum / full as f64
        } else {
            f64::NAN
        },
        full_answers: full,
        memory_bytes: search.memory_bytes(),
    }
}

/// One more timed pass of `search` over `queries`, recorded in `m`.
fn timed_pass(
    search: &mut dyn NeighbourSearch,
    store: &raymap::paths::PathStore,
    queries: &[KnnQuery],
    m: &mut Measured,
) {
    let mut out: Vec<Neighbor> = Vec::new();
    let t = Instant::now();
    for q in queries {
        search.knn(store, q, &mut out);
    }
    m.pass_s.push(t.elapsed().as_secs_f64());
    m.memory_bytes = search.memory_bytes();
}

fn queries(a: QueriesArgs) -> anyhow::Result<()> {
    let s = &a.shared;
    let scene = load_scene(&a.scene_file, &s.load_options())?;
    let height = s.height.unwrap_or(s.width);
    let camera = scene.camera_or_default(s.camera, s.width as f32 / height as f32)?;
    // Rays end exactly on surfaces but their plane crossings are computed by another
    // formula; any extension above rounding (the default) keeps them indexed.
    let extension = s.extension(scene.bounds().diagonal())?;
    let k = s.k as usize;
    let metric = s.ray_metric()?;
    if s.radius.is_some() || s.final_gather > 0 || s.integrator == Integrator::Path {
        usage_bail!(
            "bench queries times k-nearest queries at visible points: --radius, --final-gather and --integrator path do not apply"
        );
    }
    let verify = a.verify;
    let no_cache = a.no_ray_cache;
    let repeat = a.repeat;
    let quiet = s.quiet;

    let report = s.with_pool(move || -> anyhow::Result<serde_json::Value> {
        let prepared = PreparedScene::new(scene);
        if prepared.lights.is_empty() {
            anyhow::bail!("the scene has no light, so there are no photons to query");
        }
        let bounds = RayMap::root_box_for(prepared.scene.bounds(), extension);
        let (store, pstats) = trace_photons_with_stats(&prepared, &s.photon_settings());
        if !quiet {
            errln!(
                "traced {} paths, {} rays in {:.0} ms",
                pstats.paths,
                pstats.rays,
                pstats.trace_ms
            );
        }
        if k as u64 > pstats.rays {
            usage_bail!(
                "--k {k} asks for more neighbours than the {} rays traced (raise --photons)",
                pstats.rays
            );
        }

        // One query per pixel centre that sees a diffuse surface, normal towards the viewer.
        let points = visible_points(&prepared, &camera, s.width, height, s.seed);
        let queries: Vec<KnnQuery> = points
            .iter()
            .map(|(_, v)| {
                let n = if v.si.ng.dot(v.wo) >= 0.0 {
                    v.si.ng
                } else {
                    -v.si.ng
                };
                KnnQuery {
                    radius_extension: s.radius_extension(),
                    ..KnnQuery::surface(v.si.p, n, metric, k)
                }
            })
            .collect();

        let t = Instant::now();
        let map = RayMap::new(
            &store,
            bounds,
            RayMapSettings {
                extension,
                ..RayMapSettings::DEFAULT
            },
        );
        let mut ray_map = RayMapSearch::new(map);
        let mut rm = first_pass(
            &mut ray_map,
            &store,
            &queries,
            t.elapsed().as_secs_f64() * 1e3,
        );

        let t = Instant::now();
        let mut photon_map = PhotonMapSearch::build(&store, PhotonMapKind::default());
        let mut pm = first_pass(
            &mut photon_map,
            &store,
            &queries,
            t.elapsed().as_secs_f64() * 1e3,
        );

        let mut rc = (!no_cache).then(|| {
            let t = Instant::now();
            let mut cache = RayCache::new(RayCacheSettings {
                extension,
                clip: Some(ray_map.map.bounds()),
                cache_radius: 0.02 * bounds.diagonal(),
                ..RayCacheSettings::DEFAULT
            });
            let build_ms = t.elapsed().as_secs_f64() * 1e3;
            let m = first_pass(&mut cache, &store, &queries, build_ms);
            (cache, m)
        });

        // Steady-state passes, the structures taking turns.
        for _ in 0..repeat {
            timed_pass(&mut ray_map, &store, &queries, &mut rm);
            timed_pass(&mut photon_map, &store, &queries, &mut pm);
            if let Some((cache, m)) = &mut rc {
                timed_pass(cache, &store, &queries, m);
            }
        }
        let rc = rc.map(|(cache, m)| (m, cache.stats().hit_rate()));

        // Brute-force check of a sample of ray-map answers.
        let mut mismatches = 0usize;
        let mut checked = 0usize;
        if verify {
            let (mut got, mut want) = (Vec::new(), Vec::new());
            for q in queries.iter().step_by(16) {
                ray_map
                    .map
                    .knn_frozen(&store, q, &mut Default::default(), &mut got);
                ray_map.map.knn_brute_force(&store, q, &mut want);
                checked += 1;
                if got != want {
                    mismatches += 1;
                }
            }
        }

        let entry = |m: &Measured| {
            json!({
                "queries_per_s": queries.len() as f64 / m.query_s(),
                "first_pass_queries_per_s": queries.len() as f64 / m.first_pass_s,
                "us_per_query": m.query_s() * 1e6 / queries.len().max(1) as f64,
                "passes": m.pass_s.len(),
                "mean_radius": m.mean_radius,
                "full_answers": m.full_answers,
                "build_ms": m.build_ms,
                "memory_bytes": m.memory_bytes,
            })
        };
        let mut structures = serde_json::Map::new();
        structures.insert("raymap".into(), entry(&rm));
        structures.insert("photonmap".into(), entry(&pm));
        if let Some((m, hit_rate)) = &rc {
            let mut e = entry(m);
            e["hit_rate"] = json!(hit_rate);
            structures.insert("raycache".into(), e);
        }
        let mut report = json!({
            "scene": a.scene_file,
            "photons": pstats.paths,
            "rays": pstats.rays,
            "k": k,
            "metric": format!("{metric:?}"),
            "queries": queries.len(),
            "width": s.width,
            "height": height,
            "trace_ms": pstats.trace_ms,
            "structures": structures,
            "time_ratio_raymap_over_photonmap": rm.query_s() / pm.query_s(),
        });
        if let Some((m, _)) = &rc {
            report["time_ratio_raycache_over_raymap"] = json!(m.query_s() / rm.query_s());
        }
        if verify {
            report["verify"] = json!({ "checked": checked, "mismatches": mismatches });
            if mismatches > 0 {
                errln!("{report:#}");
                anyhow::bail!("{mismatches} of {checked} ray-map answers differ from brute force");
            }
        }
        Ok(report)
    })??;

    if a.json {
        outln!("{report:#}");
    } else {
        let st = &report["structures"];
        outln!(
            "{} queries, k = {}, {} rays from {} photon paths",
            report["queries"],
            report["k"],
            report["rays"],
            report["photons"]
        );
        for name in ["raymap", "photonmap", "raycache"] {
            if let Some(e) = st.get(name) {
                outln!(
                    "{name:<10} {:>10.0} queries/s  mean radius {:.4} m  build {:.1} ms",
                    e["queries_per_s"].as_f64().unwrap_or(0.0),
                    e["mean_radius"].as_f64().unwrap_or(f64::NAN),
                    e["build_ms"].as_f64().unwrap_or(0.0)
                );
            }
        }
        if let Some(v) = report.get("verify") {
            outln!("verify: {v}");
        }
    }
    let _ = serde_json::to_string(&report).context("serialising the report")?;
    Ok(())
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

fn update(a: UpdateArgs) -> anyhow::Result<()> {
    let s = &a.shared;
    let range = frames_arg(a.frames.as_deref())?;
    let rest = load_scene(&a.scene_file, &s.load_options())?;
    let timeline = Timeline::new(&rest, a.animation.as_deref(), a.fps, range)?;
    timeline.check_poses(&rest, timeline.frames.clone())?;
    if timeline.frames.len() < 2 {
        usage_bail!(
            "bench update needs at least two frames (the first initialises), got {}..{}",
            timeline.frames.start,
            timeline.frames.end
        );
    }
    if s.radius.is_some() || s.final_gather > 0 || s.integrator == Integrator::Path {
        usage_bail!(
            "bench update times photon-path updates: --radius, --final-gather and --integrator path do not apply"
        );
    }
    if s.extension == Some(ExtensionArg::Radius) {
        usage_bail!(
            "--extension radius follows density estimates, and bench update makes none: give the extension in metres"
        );
    }
    let extension = s.extension(rest.bounds().diagonal())?;
    let settings = EngineSettings {
        photons: s.photon_settings(),
        ray_map: RayMapSettings {
            extension,
            ..RayMapSettings::DEFAULT
        },
        cross_check: false,
        keep_rest_rays: false,
        refine_ahead: true,
    };
    let quiet = s.quiet;

    let report = s.with_pool(|| -> anyhow::Result<serde_json::Value> {
        let first = timeline.frames.start;
        let t = Instant::now();
        let mut engine = Engine::new(timeline.pose(&rest, first), settings)?;
        let init_ms = ms(t);
        let bar = progress::bar(timeline.frames.len() as u64 - 1, "frames", quiet);
        let mut frames = Vec::new();
        for frame in first + 1..timeline.frames.end {
            let posed = timeline.pose(&rest, frame);
            // Which rays the update replaces is read off the keys afterwards.
            let keys_before = PathKeys::of(engine.store());
            // Incremental: hand the edits to the engine and update.
            let t = Instant::now();
            pose_engine(&mut engine, &posed)?;
            let st = engine.update()?;
            let incremental_ms = ms(t);
            // Full: what `Engine::new` does, by phase (the scene copy is not timed), but
            // for the refinement ahead of the first edits: a fresh map's lazy root, as a
            // renderer without an update to come would build it.
            let copy = posed.clone();
            let t = Instant::now();
            let prepared = PreparedScene::new(copy);
            let prepare_ms = ms(t);
            let t = Instant::now();
            let store = trace_photons(&prepared, &settings.photons);
            let trace_ms = ms(t);
            let t = Instant::now();
            let bounds = prepared.scene.bounds();
            let root = if bounds.is_empty() {
                Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0))
            } else {
                RayMap::root_box_for(bounds, extension)
            };
            let map = RayMap::new(&store, root, settings.ray_map);
            let map_build_ms = ms(t);
            let full_ms = prepare_ms + trace_ms + map_build_ms;
            let equal = engine.store().first_difference(&store).is_none();
            // The update's cut suffixes traced alone, in the same scene.
            let cuts = cut_suffixes(&keys_before, engine.store(), st.retraced_all);
            drop(keys_before);
            let suffix_ms = time_suffixes(&prepared, &settings.photons, engine.store(), &cuts);
            drop((map, store, prepared));
            let total = engine.store().path_count() as u64;
            frames.push(json!({
                "frame": frame,
                "time_s": timeline.time(frame),
                "incremental_ms": incremental_ms,
                "full_ms": full_ms,
                "ratio_full_over_incremental": full_ms / incremental_ms,
                "suffix_ms": suffix_ms,
                "suffix_paths": cuts.len(),
                // No cut, no bound to compare with (`null`, left out of the median).
                "incremental_over_suffix": (!cuts.is_empty()).then(|| incremental_ms / suffix_ms),
                "prepare_ms": prepare_ms,
                "trace_ms": trace_ms,
                "map_build_ms": map_build_ms,
                "affected_paths": st.affected_paths,
                "total_paths": total,
                "affected_fraction": st.affected_paths as f64 / total.max(1) as f64,
                "rays_removed": st.rays_removed,
                "rays_added": st.rays_added,
                "total_rays": engine.store().ray_count(),
                "accel_ms": st.accel_ms,
                "search_ms": st.search_ms,
                "candidates": st.candidates,
                "affected_rays": st.affected_rays,
                "search_fraction_of_full": st.search_ms / full_ms,
                "exact_ms": st.exact_ms,
                "retrace_ms": st.retrace_ms,
                "map_ms": st.map_ms,
                "map_rebuilt": st.map_rebuilt,
                "retraced_all": st.retraced_all,
                "scan_fallbacks": st.scan_fallbacks,
                "store_equal": equal,
            }));
            if let Some(b) = &bar {
                b.inc(1);
            }
        }
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let column = |key: &str| -> Vec<f64> {
            frames
                .iter()
                .map(|f| f[key].as_f64().unwrap_or(f64::NAN))
                .collect()
        };
        // What the engine holds after the last frame, per stored ray.
        let memory = engine.memory();
        let rays = engine.store().ray_count().max(1) as f64;
        let memory = json!({
            "stored_rays": engine.store().ray_count(),
            "store_bytes": memory.store_bytes,
            "ray_map_bytes": memory.ray_map_bytes,
            "ray_map_references": engine.ray_map().reference_count(),
            "scratch_bytes": memory.scratch_bytes,
            "store_bytes_per_ray": memory.store_bytes as f64 / rays,
            "ray_map_bytes_per_ray": memory.ray_map_bytes as f64 / rays,
            "scratch_bytes_per_ray": memory.scratch_bytes as f64 / rays,
            "peak_resident_bytes": peak_resident_bytes(),
        });
        Ok(json!({
            "scene": a.scene_file,
            "animation": timeline.animation.name(),
            "fps": timeline.fps_as_given(),
            "first_frame": first,
            "end_frame": timeline.frames.end,
            "photons": settings.photons.photons,
            "seed": settings.photons.seed,
            "threads": rayon::current_num_threads(),
            "init_ms": init_ms,
            "median_ratio": median(&mut column("ratio_full_over_incremental")),
            "median_incremental_ms": median(&mut column("incremental_ms")),
            "median_full_ms": median(&mut column("full_ms")),
            "median_suffix_ms": median(&mut column("suffix_ms")),
            "median_incremental_over_suffix": median(
                &mut column("incremental_over_suffix")
                    .into_iter()
                    .filter(|v| !v.is_nan())
                    .collect::<Vec<_>>()
            ),
            "median_affected_fraction": median(&mut column("affected_fraction")),
            "median_search_ms": median(&mut column("search_ms")),
            "median_search_fraction_of_full": median(&mut column("search_fraction_of_full")),
            // The first update after the engine was built is a frame too, but it pays for
            // first refinements: reported apart from the tails of the later ones.
            "first_edit_ms": column("incremental_ms").first(),
            "incremental_tails": FrameTimeTails::of(column("incremental_ms").get(1..).unwrap_or(&[])),
            "full_tails": FrameTimeTails::of(&column("full_ms")),
            "all_equal": frames.iter().all(|f| f["store_equal"] == true),
            "memory": memory,
            "frames": frames,
        }))
    })??;

    if a.json {
        outln!("{report:#}");
    } else {
        outln!(
            "{} paths, frames {}..{} (frame {} initialises in {:.0} ms)",
            report["photons"],
            report["first_frame"],
            report["end_frame"],
            report["first_frame"],
            report["init_ms"].as_f64().unwrap_or(f64::NAN)
        );
        outln!(
            "frame  incremental_ms  full_ms  ratio  suffix_ms  incr/suffix  affected  search_ms  equal"
        );
        for f in report["frames"].as_array().into_iter().flatten() {
            let num = |k: &str| f[k].as_f64().unwrap_or(f64::NAN);
            outln!(
                "{:>5}  {:>14.1}  {:>7.1}  {:>5.2}  {:>9.1}  {:>11.2}  {:>7.1}%  {:>9.1}  {}",
                f["frame"],
                num("incremental_ms"),
                num("full_ms"),
                num("ratio_full_over_incremental"),
                num("suffix_ms"),
                num("incremental_over_suffix"),
                100.0 * num("affected_fraction"),
                num("search_ms"),
                f["store_equal"]
            );
        }
        let tails = &report["incremental_tails"];
        let tail = |k: &str| tails[k].as_f64().unwrap_or(f64::NAN);
        outln!(
            "first edit {:.1} ms; after it: {}",
            report["first_edit_ms"].as_f64().unwrap_or(f64::NAN),
            if tails.is_null() {
                "no frames".to_string()
            } else {
                format!(
                    "p50 {:.1} / p95 {:.1} / p99 {:.1} / max {:.1} ms",
                    tail("p50_ms"),
                    tail("p95_ms"),
                    tail("p99_ms"),
                    tail("max_ms")
                )
            }
        );
        outln!(
            "median full / incremental = {:.2}; median incremental / suffixes alone = {:.2}; median search = {:.1} % of a full retrace",
            report["median_ratio"].as_f64().unwrap_or(f64::NAN),
            report["median_incremental_over_suffix"]
                .as_f64()
                .unwrap_or(f64::NAN),
            100.0
                * report["median_search_fraction_of_full"]
                    .as_f64()
                    .unwrap_or(f64::NAN)
        );
        let m = &report["memory"];
        let per_ray = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
        outln!(
            "{} stored rays; bytes per ray: store {:.1}, ray map {:.1}, scratch {:.1}; peak resident {}",
            m["stored_rays"],
            per_ray("store_bytes_per_ray"),
            per_ray("ray_map_bytes_per_ray"),
            per_ray("scratch_bytes_per_ray"),
            m["peak_resident_bytes"]
                .as_u64()
                .map_or("not reported".to_string(), |b| format!(
                    "{:.0} MiB",
                    b as f64 / 1048576.0
                ))
        );
    }
    Ok(())
}

/// The median of `values` (the mean of the middle two for an even count); NaN when empty.
#[must_use]
fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }
}
