//! What a case runs: the steps of `raymap render` (load, prepare, trace photons, build the
//! density maps, render) or, for an animation, of `raymap animate` (load the scene and the
//! animation, check the poses, build an engine on frame 0 and render it, pose the engine
//! at a second frame, update and render again), all at 8 × 8 pixels and 1 sample per
//! pixel with a few hundred photons. Errors returned are the library's clean refusals.

use std::path::Path;

use raymap::anim::Animation;
use raymap::dynamic::changes::{same_light, same_material, same_transform};
use raymap::dynamic::validate::{check_light, check_material, check_transform};
use raymap::engine::{Engine, EngineSettings, Estimate, RenderOptions};
use raymap::load::{LoadOptions, load_scene};
use raymap::photon::PhotonSettings;
use raymap::raymap::{Metric, RayMapSettings};
use raymap::render::{
    DensityMaps, DensitySettings, DensitySource, Neighbourhood, RenderSettings, render_density,
    render_image,
};
use raymap::scene::{Camera, Scene};
use raymap::shading::PreparedScene;
use raymap::{Error, Result};

use crate::case::{Integrator, Plan};

/// Image width, pixels.
const WIDTH: u32 = 8;

/// The CLI's default ray extension for a scene of diagonal `diagonal`, metres.
fn default_extension(diagonal: f32) -> f32 {
    0.01f32.min(0.01 * diagonal)
}

/// The image height for the camera's aspect ratio, as the CLI computes it.
fn image_height(aspect: Option<f32>) -> Result<u32> {
    let aspect = aspect.unwrap_or(1.0);
    let h = (f64::from(WIDTH) / f64::from(aspect)).round();
    if !(1.0..=65536.0).contains(&h) {
        return Err(Error::InvalidSetting(format!(
            "aspect ratio {aspect} gives an image height of {h}"
        )));
    }
    Ok(h as u32)
}

fn metric(plan: &Plan) -> Metric {
    match plan.metric {
        0 => Metric::TangentPlane,
        1 => Metric::Segment,
        _ => Metric::Line,
    }
}

/// Runs the case: the scene file `scene`, with the animation file `animation` if given.
/// Returns a one-line summary.
pub fn run(scene: &Path, animation: Option<&Path>, plan: &Plan) -> Result<String> {
    let rest = load_scene(scene, &LoadOptions::default())?;
    let animated = animation.is_some() || (plan.gltf_animation && !rest.animations.is_empty());
    if animated {
        animate(rest, animation, plan)
    } else {
        render(rest, plan)
    }
}

/// Render settings for the camera's aspect ratio.
fn image_settings(scene: &Scene, plan: &Plan) -> Result<RenderSettings> {
    let height = image_height(scene.cameras.first().and_then(|c| c.aspect_ratio))?;
    let settings = RenderSettings {
        width: WIDTH,
        height,
        spp: 1,
        seed: plan.seed,
        max_depth: 12,
        min_scatter: 0,
    };
    settings.validate()?;
    Ok(settings)
}

/// `raymap render`'s steps.
fn render(scene: Scene, plan: &Plan) -> Result<String> {
    let settings = image_settings(&scene, plan)?;
    let aspect = WIDTH as f32 / settings.height as f32;
    let camera = scene.camera_or_default(None, aspect)?;
    let extension = default_extension(scene.bounds().diagonal());
    let triangles = scene.triangle_count();
    let prepared = PreparedScene::new(scene);
    let source = match plan.integrator {
        Integrator::Path => None,
        Integrator::RayMap => Some(DensitySource::RayMap(metric(plan))),
        Integrator::PhotonMap => Some(DensitySource::PhotonMap),
    };
    let image = match source {
        None => render_image(&prepared, &camera, &settings, &|_| {}).0,
        Some(source) => {
            let mut maps = DensityMaps::build(
                &prepared,
                &DensitySettings {
                    photons: PhotonSettings {
                        photons: plan.photons,
                        seed: plan.seed,
                        ..PhotonSettings::default()
                    },
                    source,
                    neighbourhood: Neighbourhood::nearest(plan.k as usize),
                    extension,
                    radius_extension: false,
                    final_gather: 0,
                },
                &camera,
                &settings,
            );
            render_density(&prepared, &mut maps, &camera, &settings, &|_| {})
        }
    };
    Ok(format!(
        "rendered {triangles} triangles ({:?}), mean luminance {:.3e}",
        plan.integrator,
        image.mean_luminance()
    ))
}

/// `raymap animate`'s steps over two frames.
fn animate(rest: Scene, file: Option<&Path>, plan: &Plan) -> Result<String> {
    let anim = match file {
        Some(p) => Animation::load_file(p, &rest)?,
        None => Animation::from_gltf(&rest, 0)?,
    };
    let fps = anim.frame_rate().unwrap_or(24.0);
    let [t0, t1] = anim.time_range();
    let frames_f64 = (f64::from(t1 - t0) * f64::from(fps) + 1e-6).floor() + 1.0;
    if !(frames_f64 >= 1.0 && frames_f64 <= f64::from(u32::MAX)) {
        return Err(Error::InvalidSetting(format!(
            "animation of {} s at {fps} fps has {frames_f64} frames",
            t1 - t0
        )));
    }
    let count = frames_f64 as u32;
    let second = match plan.second_frame {
        0 => 1,
        1 => count / 2,
        _ => count - 1,
    };
    let frames: Vec<u32> = if second == 0 || second >= count {
        vec![0]
    } else {
        vec![0, second]
    };
    let time = |f: u32| (f64::from(t0) + f64::from(f) / f64::from(fps)) as f32;
    // Check every pose before tracing, as the CLI does.
    let pose = |f: u32| {
        let mut posed = rest.clone();
        anim.apply(&mut posed, time(f));
        posed
    };
    for &f in &frames {
        let posed = pose(f);
        for inst in &posed.instances {
            check_transform(&inst.world_from_object)?;
        }
        for l in &posed.punctual_lights {
            check_light(l)?;
        }
        for m in &posed.materials {
            check_material(m, posed.textures.len())?;
        }
    }
    let image = image_settings(&rest, plan)?;
    let aspect = WIDTH as f32 / image.height as f32;
    rest.camera_or_default(None, aspect)?;
    let extension = default_extension(rest.bounds().diagonal());
    let fixed_camera = rest
        .cameras
        .is_empty()
        .then(|| Camera::framing(rest.bounds(), aspect));
    let settings = EngineSettings {
        photons: PhotonSettings {
            photons: plan.photons,
            seed: plan.seed,
            ..PhotonSettings::default()
        },
        ray_map: RayMapSettings {
            extension,
            ..RayMapSettings::DEFAULT
        },
        cross_check: false,
        keep_rest_rays: true,
        refine_ahead: true,
    };
    // Both estimates: the updatable one on the ray map for odd seeds.
    let estimate = if plan.seed % 2 == 1 && !matches!(plan.integrator, Integrator::PhotonMap) {
        Estimate::RestRadius
    } else {
        Estimate::Knn
    };
    let options = RenderOptions {
        image,
        source: match plan.integrator {
            Integrator::PhotonMap => DensitySource::PhotonMap,
            _ => DensitySource::RayMap(metric(plan)),
        },
        neighbourhood: Neighbourhood::nearest(plan.k as usize),
        final_gather: 0,
        radius_extension: false,
        estimate,
    };
    let mut engine: Option<Engine> = None;
    let mut luminance = Vec::new();
    for &f in &frames {
        let posed = pose(f);
        let e = match engine.take() {
            None => Engine::new(posed.clone(), settings)?,
            Some(mut e) => {
                pose_engine(&mut e, &posed)?;
                e.update()?;
                e
            }
        };
        let camera = match &fixed_camera {
            Some(c) => c.clone(),
            None => posed.camera_or_default(None, aspect)?,
        };
        luminance.push(e.render(&camera, &options)?.image.mean_luminance());
        engine = Some(e);
    }
    Ok(format!(
        "animated frames {frames:?} of {count}, mean luminance {luminance:.3?}"
    ))
}

/// Hands the differences between the engine's scene and `posed` to the engine, as
/// `raymap animate` does.
fn pose_engine(engine: &mut Engine, posed: &Scene) -> Result<()> {
    let current = engine.scene();
    let moved: Vec<usize> = (0..posed.instances.len())
        .filter(|&i| {
            !same_transform(
                &current.instances[i].world_from_object,
                &posed.instances[i].world_from_object,
            )
        })
        .collect();
    let lights: Vec<usize> = (0..posed.punctual_lights.len())
        .filter(|&i| !same_light(&current.punctual_lights[i], &posed.punctual_lights[i]))
        .collect();
    let materials: Vec<usize> = (0..posed.materials.len())
        .filter(|&i| !same_material(&current.materials[i], &posed.materials[i]))
        .collect();
    for i in moved {
        engine.set_transform(i, posed.instances[i].world_from_object)?;
    }
    for i in lights {
        engine.set_light(i, posed.punctual_lights[i].clone())?;
    }
    for i in materials {
        engine.set_material(i, posed.materials[i].clone())?;
    }
    Ok(())
}
