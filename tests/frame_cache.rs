//! Incremental re-rendering through the engine: after every kind of edit, a render that
//! starts from the kept camera side equals a render of the same scene from scratch, bit
//! for bit; a render after no change recomputes nothing; results do not depend on the
//! thread count.

use std::path::Path;

use raymap::color::Rgb;
use raymap::engine::{Engine, EngineSettings, Estimate, MeshSource, NewObject, RenderOptions};
use raymap::image::Image;
use raymap::load::{LoadOptions, load_scene};
use raymap::math::{Affine3A, Vec3};
use raymap::photon::PhotonSettings;
use raymap::raymap::Metric;
use raymap::render::{DensitySource, Neighbourhood, RenderSettings};
use raymap::scene::{Light, Scene};

fn bundled(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    load_scene(&path, &LoadOptions::default()).expect("bundled scene")
}

fn settings() -> EngineSettings {
    let mut s = EngineSettings {
        photons: PhotonSettings {
            photons: 4000,
            seed: 3,
            ..PhotonSettings::default()
        },
        keep_rest_rays: true,
        ..EngineSettings::default()
    };
    s.ray_map.extension = 0.01;
    s
}

fn options(metric: Metric) -> RenderOptions {
    RenderOptions {
        image: RenderSettings {
            width: 24,
            height: 24,
            spp: 2,
            ..Default::default()
        },
        source: DensitySource::RayMap(metric),
        neighbourhood: Neighbourhood::nearest(10),
        final_gather: 0,
        radius_extension: metric == Metric::Segment,
        estimate: Estimate::RestRadius,
    }
}

/// The render of `engine`'s current scene by a fresh engine sharing its rest rays.
fn from_scratch(engine: &Engine, options: &RenderOptions) -> Image {
    let fresh = Engine::with_rest(
        engine.scene().clone(),
        EngineSettings {
            keep_rest_rays: false,
            ..*engine.settings()
        },
        engine.rest_radius().expect("rest rays").clone(),
    )
    .unwrap();
    let r = fresh.render(&engine.scene().cameras[0], options).unwrap();
    assert!(r.frame.as_ref().unwrap().from_scratch);
    r.image
}

fn translated(engine: &Engine, name: &str, by: Vec3) -> Affine3A {
    let i = engine.object_index(name).unwrap();
    Affine3A::from_translation(by) * engine.scene().instances[i].world_from_object
}

#[test]
fn every_kind_of_edit_renders_as_from_scratch() {
    for (scene, moving, metric) in [
        ("cornell-glass.gltf", "glass_sphere", Metric::TangentPlane),
        ("cornell-box.gltf", "short_block", Metric::Segment),
    ] {
        let mut loaded = bundled(scene);
        if scene == "cornell-box.gltf" {
            // A lamp beside the area light, so a punctual light can be edited too.
            loaded.punctual_lights.push(Light::Point {
                name: "bulb".into(),
                position: Vec3::new(0.1, 0.4, -0.3),
                intensity: Rgb::splat(0.03),
            });
        }
        let mut engine = Engine::new(loaded, settings()).unwrap();
        let camera = engine.scene().cameras[0].clone();
        let options = options(metric);
        let first = engine.render(&camera, &options).unwrap();
        assert!(first.frame.unwrap().from_scratch);
        assert_eq!(
            first
                .image
                .first_difference(&from_scratch(&engine, &options)),
            None
        );
        type Edit = Box<dyn Fn(&mut Engine)>;
        let edits: Vec<(&str, Edit)> = vec![
            ("nothing", Box::new(|_: &mut Engine| {})),
            (
                "small move",
                Box::new(move |e: &mut Engine| {
                    let xf = translated(e, moving, Vec3::new(0.01, 0.0, 0.0));
                    e.set_transform(moving, xf).unwrap();
                }),
            ),
            (
                "two small moves",
                Box::new(move |e: &mut Engine| {
                    for _ in 0..2 {
                        let xf = translated(e, moving, Vec3::new(0.0, 0.0, -0.01));
                        e.set_transform(moving, xf).unwrap();
                        e.update().unwrap();
                    }
                }),
            ),
            (
                "large move",
                Box::new(move |e: &mut Engine| {
                    let xf = translated(e, moving, Vec3::new(-0.15, 0.05, 0.1));
                    e.set_transform(moving, xf).unwrap();
                }),
            ),
            (
                // A black surface has no diffuse lobe: camera paths stop on it without a
                // diffuse point, and the next edit must still find them.
                "black material",
                Box::new(|e: &mut Engine| {
                    let mut m = e.scene().materials[0].clone();
                    m.base_color = Rgb::BLACK;
                    e.set_material(0, m).unwrap();
                }),
            ),
            (
                "material",
                Box::new(|e: &mut Engine| {
                    let mut m = e.scene().materials[0].clone();
                    m.base_color = Rgb::new(0.2, 0.6, 0.3);
                    e.set_material(0, m).unwrap();
                }),
            ),
            (
                "added object",
                Box::new(|e: &mut Engine| {
                    let mesh = e.scene().instances[0].mesh;
                    e.add_object(NewObject {
                        name: "copy".into(),
                        mesh: MeshSource::Existing(mesh),
                        material: None,
                        world_from_object: Affine3A::from_translation(Vec3::new(0.0, 0.12, 0.0))
                            * Affine3A::from_scale(Vec3::splat(0.2)),
                    })
                    .unwrap();
                }),
            ),
            (
                "removed object",
                Box::new(|e: &mut Engine| e.remove_object("copy").unwrap()),
            ),
            (
                "light",
                Box::new(|e: &mut Engine| {
                    e.set_light(
                        0,
                        Light::Point {
                            name: "bulb".into(),
                            position: Vec3::new(0.1, 0.4, -0.2),
                            intensity: Rgb::splat(0.05),
                        },
                    )
                    .unwrap();
                }),
            ),
        ];
        let lamps = !engine.scene().punctual_lights.is_empty();
        let mut previous = first.image.clone();
        for (name, edit) in &edits {
            if *name == "light" && !lamps {
                continue;
            }
            edit(&mut engine);
            engine.update().unwrap();
            let r = engine.render(&camera, &options).unwrap();
            let stats = r.frame.unwrap();
            // (A move out of the room's bounds grows the maps' root box: from scratch.)
            assert!(
                *name == "large move" || !stats.from_scratch,
                "{scene}, {name}"
            );
            if *name == "light" {
                assert_eq!(stats.reshaded, stats.samples, "every sample's direct light");
            }
            if *name == "nothing" {
                assert_eq!((stats.reshaded, stats.density_terms_updated), (0, 0));
                assert_eq!(r.image.first_difference(&first.image), None);
            }
            if *name == "small move" {
                assert!(
                    stats.reshaded < stats.samples / 2,
                    "{scene}, {name}: {stats:?}"
                );
                assert!(stats.indirect_patched > 0, "{scene}, {name}: {stats:?}");
                assert!(stats.untouched_pixels > 0, "{scene}, {name}: {stats:?}");
            }
            // No flicker: every pixel no change reached keeps its value bit for bit, so at
            // least that many pixels equal the previous frame's.
            let same = (0..r.image.height)
                .flat_map(|y| (0..r.image.width).map(move |x| (x, y)))
                .filter(|&(x, y)| {
                    previous.get(x, y).map(f32::to_bits) == r.image.get(x, y).map(f32::to_bits)
                })
                .count() as u64;
            assert!(
                same >= stats.untouched_pixels,
                "{scene}, {name}: {same} pixels equal the previous frame's, {} untouched",
                stats.untouched_pixels
            );
            previous = r.image.clone();
            let want = from_scratch(&engine, &options);
            assert_eq!(
                r.image.first_difference(&want),
                None,
                "{scene}, after the {name} edit"
            );
        }
    }
}

#[test]
fn renders_do_not_depend_on_the_thread_count() {
    let render = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut engine = Engine::new(bundled("cornell-glass.gltf"), settings()).unwrap();
                let camera = engine.scene().cameras[0].clone();
                let options = options(Metric::TangentPlane);
                let a = engine.render(&camera, &options).unwrap().image;
                let xf = translated(&engine, "glass_sphere", Vec3::new(0.02, 0.0, 0.0));
                engine.set_transform("glass_sphere", xf).unwrap();
                engine.update().unwrap();
                (a, engine.render(&camera, &options).unwrap().image)
            })
    };
    let (a1, b1) = render(1);
    let (a3, b3) = render(3);
    assert_eq!(a1.first_difference(&a3), None);
    assert_eq!(b1.first_difference(&b3), None);
    assert!(b1.first_difference(&a1).is_some(), "the sphere moved");
}
