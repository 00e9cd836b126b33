//! Light leaking through a thin wall: two closed rooms share a 1 cm partition and only the
//! first is lit. Whatever a density estimate finds in the dark room is leak.

use glam::{Affine3A, Vec3};
use raymap::color::Rgb;
use raymap::estimate::{Estimator, Kernel, irradiance};
use raymap::paths::PathStore;
use raymap::photon::{PhotonSettings, trace_photons};
use raymap::raymap::{
    Domain, KnnQuery, KnnState, Metric, QueryScratch, RangeQuery, RayMap, RayMapSettings,
};
use raymap::scene::{Instance, Light, Material, Mesh, Scene};
use raymap::shading::PreparedScene;

/// Half the partition's thickness, metres.
const HALF_WALL: f32 = 0.005;

/// Two 1 × 1 × 1 m rooms, x ∈ [−1, −HALF_WALL] (lit by a point light) and
/// [HALF_WALL, 1] (dark), built from double-sided diffuse quads.
fn two_rooms() -> PreparedScene {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    let mut quad = |c: [Vec3; 4]| {
        let b = positions.len() as u32;
        positions.extend(c);
        triangles.push([b, b + 1, b + 2]);
        triangles.push([b, b + 2, b + 3]);
    };
    for (x0, x1) in [(-1.0, -HALF_WALL), (HALF_WALL, 1.0)] {
        let v = |x: f32, y: f32, z: f32| Vec3::new(x, y, z);
        quad([
            v(x0, 0.0, -0.5),
            v(x1, 0.0, -0.5),
            v(x1, 0.0, 0.5),
            v(x0, 0.0, 0.5),
        ]);
        quad([
            v(x0, 1.0, -0.5),
            v(x0, 1.0, 0.5),
            v(x1, 1.0, 0.5),
            v(x1, 1.0, -0.5),
        ]);
        quad([
            v(x0, 0.0, -0.5),
            v(x0, 1.0, -0.5),
            v(x1, 1.0, -0.5),
            v(x1, 0.0, -0.5),
        ]);
        quad([
            v(x0, 0.0, 0.5),
            v(x1, 0.0, 0.5),
            v(x1, 1.0, 0.5),
            v(x0, 1.0, 0.5),
        ]);
        for x in [x0, x1] {
            quad([
                v(x, 0.0, -0.5),
                v(x, 0.0, 0.5),
                v(x, 1.0, 0.5),
                v(x, 1.0, -0.5),
            ]);
        }
    }
    let mut mesh = Mesh {
        name: "rooms".into(),
        triangle_materials: vec![0; triangles.len()],
        positions,
        triangles,
        ..Default::default()
    };
    mesh.update_bounds();
    let mut m = Material::diffuse("white", Rgb::splat(0.7));
    m.double_sided = true;
    PreparedScene::new(Scene {
        meshes: vec![mesh],
        instances: vec![Instance::new("rooms".into(), 0, 0, Affine3A::IDENTITY)],
        materials: vec![m],
        punctual_lights: vec![Light::Point {
            name: "lamp".into(),
            position: Vec3::new(-0.5, 0.5, 0.0),
            intensity: Rgb::splat(1.0),
        }],
        ..Default::default()
    })
}

/// `photons` paths traced in the two rooms with `seed`.
fn traced(scene: &PreparedScene, photons: u32, seed: u64) -> PathStore {
    trace_photons(
        scene,
        &PhotonSettings {
            photons,
            seed,
            ..Default::default()
        },
    )
}

/// A ray map over `store` with rays indexed `extension` metres past their ends.
fn map_with_extension(scene: &PreparedScene, store: &PathStore, extension: f32) -> RayMap {
    RayMap::new(
        store,
        RayMap::root_box_for(scene.scene.bounds(), extension),
        RayMapSettings {
            extension,
            ..RayMapSettings::DEFAULT
        },
    )
}

/// Disc-estimate irradiance (W·m⁻²) at `x` with normal `n` over a fixed radius `r`.
fn disc_irradiance(map: &RayMap, store: &PathStore, x: Vec3, n: Vec3, r: f32) -> f32 {
    let mut scratch = QueryScratch::new();
    let mut found = Vec::new();
    map.range_frozen(
        store,
        &RangeQuery::front(Domain::Disc { x, n, r }),
        &mut scratch,
        &mut found,
    );
    let rays = found
        .iter()
        .filter_map(|nb| store.ray(nb.key).map(|ray| (ray, nb.distance)));
    irradiance(rays, x, n, r, Estimator::Disc, Kernel::Box).luminance()
}

/// With the front-side rule, rays indexed past their end through the partition never
/// light its dark face. On the dark floor, a disc that reaches across the wall (centre
/// 3 mm from it, radius 2 cm) gathers the lit floor's rays whatever the extension — the
/// leak every planar or ball neighbourhood has; a disc that stays clear of the wall
/// (centre 25 mm away) is dark unless rays are extended far enough to come out of the
/// wall and reach it.
#[test]
fn extension_leaks_only_past_the_wall_thickness() {
    let scene = two_rooms();
    let store = traced(&scene, 40_000, 5);
    // Reference level: the lit room's floor, 25 mm from the partition.
    let lit_floor = Vec3::new(-HALF_WALL - 0.025, 0.0, 0.0);
    let near_dark_floor = Vec3::new(HALF_WALL + 0.003, 0.0, 0.0);
    let dark_floor = Vec3::new(HALF_WALL + 0.025, 0.0, 0.0);
    let dark_face = Vec3::new(HALF_WALL, 0.3, 0.0);
    let r = 0.02;
    for extension in [1e-4, 0.005, 0.02, 0.05] {
        let map = map_with_extension(&scene, &store, extension);
        let lit = disc_irradiance(&map, &store, lit_floor, Vec3::Y, r);
        let floor_leak = disc_irradiance(&map, &store, dark_floor, Vec3::Y, r);
        let near_leak = disc_irradiance(&map, &store, near_dark_floor, Vec3::Y, r);
        let face_leak = disc_irradiance(&map, &store, dark_face, Vec3::X, r);
        eprintln!(
            "extension {extension} m: lit floor {lit:.4} W/m²; dark floor 3 mm from the wall {near_leak:.4} ({:.1} %), 25 mm from it {floor_leak:.4} ({:.1} %); dark face of the wall {face_leak:.4}",
            100.0 * near_leak / lit,
            100.0 * floor_leak / lit
        );
        assert!(lit > 0.0 && near_leak > 0.0);
        assert_eq!(
            face_leak, 0.0,
            "extension {extension}: the dark face is lit"
        );
        if extension <= 2.0 * HALF_WALL {
            assert_eq!(
                floor_leak, 0.0,
                "extension {extension}: the dark floor is lit"
            );
        }
        if extension >= 0.05 {
            assert!(floor_leak > 0.0, "extension {extension}: expected a leak");
        }
    }
}

/// The half-ball of a surface query lies in front of the surface, so the rays that leave
/// the partition's lit face, 1 cm behind its dark face and travelling away from it (they
/// pass the front-side rule there), are not neighbours of a point on the dark face. A
/// ball with the same rule would take them in.
#[test]
fn half_ball_neighbours_exclude_rays_behind_the_surface() {
    let scene = two_rooms();
    let store = traced(&scene, 20_000, 6);
    let mut map = map_with_extension(&scene, &store, 1e-4);
    let (mut state, mut found) = (KnnState::new(), Vec::new());
    let mut neighbours = |x: Vec3, n: Vec3, half_space: bool| {
        let q = KnnQuery {
            half_space,
            max_distance: 0.03,
            ..KnnQuery::surface(x, n, Metric::Segment, 20)
        };
        map.knn(&store, &q, &mut state, &mut found);
        found.len()
    };
    for y in [0.3, 0.5, 0.7] {
        let dark_face = Vec3::new(HALF_WALL, y, 0.0);
        let lit_face = Vec3::new(-HALF_WALL, y, 0.0);
        assert_eq!(
            neighbours(dark_face, Vec3::X, true),
            0,
            "dark face at y = {y}"
        );
        assert!(
            neighbours(dark_face, Vec3::X, false) > 0,
            "a ball reaches the lit face's rays at y = {y}"
        );
        assert_eq!(
            neighbours(lit_face, -Vec3::X, true),
            20,
            "lit face at y = {y}"
        );
    }
}
