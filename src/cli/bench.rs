use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::{Args, Subcommand};
use serde_json::json;

use raymap::baseline::{
    NeighbourSearch, PhotonMapKind, PhotonMapSearch, RayCache, RayCacheSettings, RayMapSearch,
};
use raymap::load::{LoadOptions, load_scene};
use raymap::photon::trace_photons_with_stats;
use raymap::raymap::{KnnQuery, Neighbor, RayMap, RayMapSettings};
use raymap::render::{PreparedScene, visible_points};

use super::options::SharedOptions;

/// `raymap bench …`: measurements printed as JSON.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// One kNN query per pixel (at the camera's first diffuse hits, tile order) through
    /// the ray map, the photon map and the ray cache, in the same process. Each structure
    /// runs the sequence `1 + repeat` times: `first_pass_queries_per_s` includes the ray
    /// map's lazy refinement, `queries_per_s` is the median of the later (steady-state)
    /// passes.
    Queries(QueriesArgs),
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
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
    repeat: u32,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(cmd: BenchCommand) -> anyhow::Result<()> {
    match cmd {
        BenchCommand::Queries(a) => queries(a),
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
    let scene = load_scene(&a.scene_file, &LoadOptions { scene: s.scene })?;
    let height = s.height.unwrap_or(s.width);
    let camera = scene.camera_or_default(s.camera, s.width as f32 / height as f32)?;
    // Rays end exactly on surfaces but their plane crossings are computed by another
    // formula; any extension above rounding (the default) keeps them indexed.
    let extension = s.extension(scene.bounds().diagonal())?;
    let k = s.k as usize;
    let metric = s.ray_metric()?;
    if s.radius.is_some() || s.final_gather > 0 {
        anyhow::bail!(
            "bench queries times k-nearest queries at visible points: --radius and --final-gather do not apply"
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
            eprintln!(
                "traced {} paths, {} rays in {:.0} ms",
                pstats.paths, pstats.rays, pstats.trace_ms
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
                KnnQuery::surface(v.si.p, n, metric, k)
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
                eprintln!("{report:#}");
                anyhow::bail!("{mismatches} of {checked} ray-map answers differ from brute force");
            }
        }
        Ok(report)
    })??;

    if a.json {
        println!("{report:#}");
    } else {
        let st = &report["structures"];
        println!(
            "{} queries, k = {}, {} rays from {} photon paths",
            report["queries"], report["k"], report["rays"], report["photons"]
        );
        for name in ["raymap", "photonmap", "raycache"] {
            if let Some(e) = st.get(name) {
                println!(
                    "{name:<10} {:>10.0} queries/s  mean radius {:.4} m  build {:.1} ms",
                    e["queries_per_s"].as_f64().unwrap_or(0.0),
                    e["mean_radius"].as_f64().unwrap_or(f64::NAN),
                    e["build_ms"].as_f64().unwrap_or(0.0)
                );
            }
        }
        if let Some(v) = report.get("verify") {
            println!("verify: {v}");
        }
    }
    let _ = serde_json::to_string(&report).context("serialising the report")?;
    Ok(())
}
