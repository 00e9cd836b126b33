use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Args;

use raymap::image::{ToneMap, ToneMapOptions, write_image};
use raymap::load::load_scene;
use raymap::render::{
    DensityMaps, DensitySettings, DensitySource, RenderSettings, RenderStats, render_density,
    render_image,
};
use raymap::shading::PreparedScene;

use super::options::{Integrator, SharedOptions};
use super::progress;
use super::usage::usage_bail;

/// Arguments of `raymap render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// glTF scene (.gltf or .glb).
    scene_file: PathBuf,
    /// Output image: .exr (linear f32 RGB) or .png (exposure, tone map, sRGB).
    #[arg(short, long, default_value = "render.png")]
    output: PathBuf,
    #[command(flatten)]
    shared: SharedOptions,
    /// PNG exposure in stops (radiance × 2^EV before tone mapping).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
    /// PNG tone map.
    #[arg(long, value_enum, default_value_t = ToneMapArg::Clamp)]
    tonemap: ToneMapArg,
    /// Write only one component of the light: `indirect` = what reached the camera after
    /// two or more scattering events (no emission seen directly or through one bounce, no
    /// direct lighting at the first vertex); or `geometry` = the geometry AOV (depth, P, N,
    /// shape channels at pixel centres, .exr only) that `raymap compare --aov` reads.
    #[arg(long, value_enum)]
    aov: Option<AovArg>,
    /// Print a JSON summary (timings, settings) on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum AovArg {
    /// Light after two or more scattering events.
    Indirect,
    /// Depth, position, normal and instance at pixel centres (no lighting).
    Geometry,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(super) enum ToneMapArg {
    /// Clip to [0, 1].
    Clamp,
    /// c / (1 + c).
    Reinhard,
    /// ACES filmic (Narkowicz fit).
    Aces,
}

/// The PNG encoding asked for by `--exposure` (stops, finite) and `--tonemap`.
pub(super) fn tone_options(exposure: f32, tonemap: ToneMapArg) -> anyhow::Result<ToneMapOptions> {
    if !exposure.is_finite() {
        usage_bail!("--exposure must be a finite number of stops");
    }
    Ok(ToneMapOptions {
        exposure_ev: exposure,
        tone_map: match tonemap {
            ToneMapArg::Clamp => ToneMap::Clamp,
            ToneMapArg::Reinhard => ToneMap::Reinhard,
            ToneMapArg::Aces => ToneMap::Aces,
        },
    })
}

pub fn run(a: RenderArgs) -> anyhow::Result<()> {
    let tone = tone_options(a.exposure, a.tonemap)?;
    // Refuse an unsupported output before doing any work.
    raymap::image::check_output_path(&a.output)?;
    let s = &a.shared;

    let t0 = Instant::now();
    let scene = load_scene(&a.scene_file, &s.load_options())?;
    for w in &scene.info.warnings {
        errln!("warning: {w}");
    }
    let load_s = t0.elapsed().as_secs_f64();

    let height = s.image_height(
        scene
            .cameras
            .get(s.camera.unwrap_or(0))
            .and_then(|c| c.aspect_ratio),
    )?;
    let settings = RenderSettings {
        width: s.width,
        height,
        spp: s.spp,
        seed: s.seed,
        max_depth: s.max_depth,
        min_scatter: match a.aov {
            None => 0,
            Some(AovArg::Indirect) => 2,
            Some(AovArg::Geometry) => 0,
        },
    };
    settings.validate()?;
    let camera = scene.camera_or_default(s.camera, s.width as f32 / height as f32)?;
    let extension = s.extension(scene.bounds().diagonal())?;
    let metric = s.ray_metric()?;
    let neighbourhood = s.neighbourhood()?;
    let estimate = s.estimate(false)?;
    if s.integrator == Integrator::Path && (s.final_gather > 0 || s.radius.is_some()) {
        usage_bail!("--final-gather and --radius apply to --integrator raymap|photonmap");
    }

    if matches!(a.aov, Some(AovArg::Geometry)) {
        let is_exr = a
            .output
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
        if !is_exr {
            anyhow::bail!(
                "{}: --aov geometry writes named float channels, which need an .exr output",
                a.output.display()
            );
        }
        let channels = s.with_pool(|| {
            let prepared = PreparedScene::new(scene);
            raymap::render::geometry_aov(&prepared, &camera, settings.width, settings.height)
        })?;
        raymap::image::write_channels_exr(
            &a.output,
            settings.width as usize,
            settings.height as usize,
            &channels,
        )
        .with_context(|| format!("writing {}", a.output.display()))?;
        if !s.quiet {
            errln!("geometry AOV -> {}", a.output.display());
        }
        return Ok(());
    }

    let (image, stats, build_s, phases) = s.with_pool(|| -> anyhow::Result<_> {
        if estimate == raymap::engine::Estimate::RestRadius {
            // The updatable estimate of a scene at rest: the engine traces the paths,
            // keeps them as its rest rays and renders from them.
            let t = Instant::now();
            let engine = raymap::Engine::new(
                scene.clone(),
                raymap::EngineSettings {
                    photons: s.photon_settings(),
                    ray_map: raymap::raymap::RayMapSettings {
                        extension,
                        ..raymap::raymap::RayMapSettings::DEFAULT
                    },
                    cross_check: false,
                    keep_rest_rays: true,
                    // One render, no update.
                    refine_ahead: false,
                },
            )?;
            let build_s = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let rendered = engine.render(
                &camera,
                &raymap::engine::RenderOptions {
                    image: settings.clone(),
                    source: DensitySource::RayMap(metric),
                    neighbourhood,
                    final_gather: 0,
                    radius_extension: s.radius_extension(),
                    estimate,
                },
            )?;
            let stats = RenderStats {
                samples: u64::from(settings.width) * u64::from(settings.height) * u64::from(settings.spp),
                nonfinite_samples: 0,
                render_s: t.elapsed().as_secs_f64(),
            };
            return Ok((rendered.image, stats, build_s, None));
        }
        let t = Instant::now();
        let prepared = PreparedScene::new(scene);
        let build_s = t.elapsed().as_secs_f64();
        if prepared.lights.is_empty() {
            errln!("warning: the scene has no light; the image will be black");
        }
        let source = match s.integrator {
            Integrator::Path => None,
            Integrator::Raymap => Some(DensitySource::RayMap(metric)),
            Integrator::Photonmap => Some(DensitySource::PhotonMap),
        };
        let mut density = source.map(|source| {
            let maps = DensityMaps::build(
                &prepared,
                &DensitySettings {
                    photons: s.photon_settings(),
                    source,
                    neighbourhood,
                    extension,
                    radius_extension: s.radius_extension(),
                    final_gather: s.final_gather,
                },
                &camera,
                &settings,
            );
            if !s.quiet {
                let st = maps.stats();
                errln!(
                    "photons: {} paths in {:.2} s; maps ({} indirect, {} caustic rays) built and refined in {:.2} s",
                    st.paths, st.photon_s, st.global_rays, st.caustic_rays, st.tree_s
                );
            }
            maps
        });
        let bar = progress::bar(
            u64::from(settings.width) * u64::from(settings.height),
            "px",
            s.quiet,
        );
        let show = |done| {
            if let Some(b) = &bar {
                b.set_position(done);
            }
        };
        let (image, stats) = match density.as_mut() {
            None => render_image(&prepared, &camera, &settings, &show),
            Some(maps) => {
                let t = Instant::now();
                let image = render_density(&prepared, maps, &camera, &settings, &show);
                let stats = RenderStats {
                    samples: u64::from(settings.width)
                        * u64::from(settings.height)
                        * u64::from(settings.spp),
                    nonfinite_samples: 0,
                    render_s: t.elapsed().as_secs_f64(),
                };
                (image, stats)
            }
        };
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        let phases = density.as_ref().map(|m| m.stats().clone());
        Ok((image, stats, build_s, phases))
    })??;

    let t = Instant::now();
    write_image(&a.output, &image, &tone)
        .with_context(|| format!("writing {}", a.output.display()))?;
    let write_s = t.elapsed().as_secs_f64();

    let threads = s
        .threads
        .map_or_else(rayon::current_num_threads, |t| t as usize);
    let mrays = stats.samples as f64 / stats.render_s / 1e6;
    if !s.quiet {
        errln!(
            "rendered {}x{} at {} spp in {:.2} s ({:.2} M camera samples/s, {} threads); load {:.2} s, BVH {:.3} s, write {:.3} s -> {}",
            settings.width,
            settings.height,
            settings.spp,
            stats.render_s,
            mrays,
            threads,
            load_s,
            build_s,
            write_s,
            a.output.display()
        );
        if stats.nonfinite_samples > 0 {
            errln!(
                "warning: {} non-finite samples were dropped",
                stats.nonfinite_samples
            );
        }
    }
    if a.json {
        let summary = serde_json::json!({
            "output": a.output,
            "width": settings.width,
            "height": settings.height,
            "spp": settings.spp,
            "seed": settings.seed,
            "max_depth": settings.max_depth,
            "threads": threads,
            "load_s": load_s,
            "build_s": build_s,
            "render_s": stats.render_s,
            "write_s": write_s,
            "samples": stats.samples,
            "nonfinite_samples": stats.nonfinite_samples,
            "mean_luminance": image.mean_luminance(),
            "integrator": format!("{:?}", s.integrator).to_lowercase(),
            "phases": phases,
        });
        outln!("{summary:#}");
    }
    Ok(())
}
