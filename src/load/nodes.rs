//! The node hierarchy of one glTF scene: world transforms, and the instances, cameras and
//! punctual lights hanging on the nodes.

use std::collections::HashMap;

use gltf::json;
use gltf::json::camera::Type as CameraType;
use gltf::json::extensions::scene::khr_lights_punctual::{Light as GltfLight, Type as LightType};
use gltf::json::validation::Checked;

use super::{Ctx, MAX_WORLD_COORDINATE, label, mesh};
use crate::color::Rgb;
use crate::error::Result;
use crate::math::{Affine3A, Mat3, Mat4, Quat, Vec3};
use crate::scene::{
    Camera, Instance, Light, LightSource, LocalTransform, Mesh, SceneGraph, SceneNode, light_pose,
    rigid_part,
};

/// Deepest node nesting accepted (guards the recursive walk's stack; cycles are found
/// before it).
pub(crate) const MAX_DEPTH: usize = 256;

/// Smallest |determinant| accepted for the world transform of a node with a mesh or camera.
pub(crate) const MIN_DETERMINANT: f32 = 1e-12;

/// What the traversal of one scene produced.
#[derive(Default)]
pub(crate) struct Placed {
    /// Meshes, in order of first use; instances index into this.
    pub meshes: Vec<Mesh>,
    /// One instance per node occurrence with a (non-empty) mesh, in traversal order.
    pub instances: Vec<Instance>,
    /// Perspective cameras, in traversal order.
    pub cameras: Vec<Camera>,
    /// Orthographic cameras skipped.
    pub skipped_cameras: usize,
    /// Punctual lights, in traversal order.
    pub lights: Vec<Light>,
    /// True when some primitive uses the default material.
    pub uses_default_material: bool,
    /// The node occurrences visited, with what each placed.
    pub graph: SceneGraph,
}

/// Traversal state.
struct Walk<'p> {
    placed: &'p mut Placed,
    /// (glTF mesh, morph weight bits) → index into `placed.meshes`, or `None` when empty.
    mesh_cache: HashMap<(usize, Vec<u32>), Option<u32>>,
    default_material: u32,
    /// Triangles over the meshes built so far.
    triangles: usize,
}

/// The local transform of a node as the file gives it: its matrix, or T, R, S.
fn local_of(node: &json::Node) -> LocalTransform {
    if let Some(m) = node.matrix {
        return LocalTransform::Matrix(Mat4::from_cols_array(&m));
    }
    LocalTransform::Trs {
        translation: Vec3::from(node.translation.unwrap_or([0.0; 3])),
        rotation: Quat::from_array(node.rotation.map_or([0.0, 0.0, 0.0, 1.0], |q| q.0)),
        scale: Vec3::from(node.scale.unwrap_or([1.0; 3])),
    }
}

/// Fails unless node `name`'s local transform is one glTF allows: a matrix or T, R, S
/// (not both), a matrix whose last row is (0, 0, 0, 1), a rotation of non-zero finite
/// length, finite numbers throughout.
fn check_local(node: &json::Node, name: &str) -> std::result::Result<(), String> {
    if let Some(m) = node.matrix {
        if node.translation.is_some() || node.rotation.is_some() || node.scale.is_some() {
            return Err(format!(
                "{name} has both a matrix and translation/rotation/scale (glTF allows one)"
            ));
        }
        if m.iter().any(|v| !v.is_finite()) {
            return Err(format!("{name} has a matrix with non-finite entries"));
        }
        // Column-major: the last row is entries 3, 7, 11, 15.
        // Exporters round: a last row within 1e-5 of (0, 0, 0, 1) is taken as affine.
        let row = [m[3], m[7], m[11], m[15] - 1.0];
        if row.iter().any(|v| v.abs() > 1e-5) {
            return Err(format!(
                "{name} has a projective matrix (last row [{}, {}, {}, {}], must be [0, 0, 0, 1])",
                m[3], m[7], m[11], m[15]
            ));
        }
    }
    if let Some(q) = node.rotation {
        let len = Quat::from_array(q.0).length();
        if !(len.is_finite() && len > 1e-12) {
            return Err(format!(
                "{name} has rotation {:?}, which is not a valid quaternion ({})",
                q.0,
                if len.is_finite() {
                    "zero length"
                } else {
                    "non-finite length"
                }
            ));
        }
    }
    let finite = |v: Option<[f32; 3]>| v.is_none_or(|v| v.iter().all(|x| x.is_finite()));
    if !finite(node.translation) || !finite(node.scale) {
        return Err(format!("{name} has a non-finite translation or scale"));
    }
    Ok(())
}

/// The local transform of a node: its matrix, or T × R × S with the rotation normalized.
fn local_transform(node: &json::Node) -> Mat4 {
    local_of(node).to_mat4()
}

/// Places every node of scene `scene_index` (with its descendants).
pub(crate) fn place_scene(
    ctx: &mut Ctx<'_>,
    scene_index: usize,
    default_material: u32,
) -> Result<Placed> {
    let root = ctx.root;
    let scene = root
        .scenes
        .get(scene_index)
        .ok_or_else(|| ctx.invalid(format!("scene {scene_index} does not exist")))?;
    check_hierarchy(ctx, &scene.nodes)?;
    let mut placed = Placed::default();
    let mut walk = Walk {
        placed: &mut placed,
        mesh_cache: HashMap::new(),
        default_material,
        triangles: 0,
    };
    for n in &scene.nodes {
        visit(ctx, &mut walk, n.value(), None, Mat4::IDENTITY, 0)?;
    }
    Ok(placed)
}

/// Checks the node hierarchy under the scene's `roots` before it is walked: a cycle, a
/// node under several parents, and a root listed twice or also someone's child are each
/// an error naming the node. glTF requires disjoint strict trees, and a walk of anything
/// else would place nodes once per path to them.
fn check_hierarchy(ctx: &mut Ctx<'_>, roots: &[json::Index<json::Node>]) -> Result<()> {
    let nodes = &ctx.root.nodes;
    let name = |i: usize| label("node", i, nodes.get(i).and_then(|n| n.name.as_deref()));
    let mut parents = vec![0usize; nodes.len()];
    for node in nodes {
        for c in node.children.iter().flatten() {
            if let Some(p) = parents.get_mut(c.value()) {
                *p += 1;
            }
        }
    }
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        OnPath,
        Done,
    }
    let mut mark = vec![Mark::New; nodes.len()];
    for start in 0..nodes.len() {
        if mark[start] != Mark::New {
            continue;
        }
        // (node, index of its next child to visit)
        let mut stack = vec![(start, 0usize)];
        mark[start] = Mark::OnPath;
        while let Some(&mut (n, ref mut next)) = stack.last_mut() {
            let children = nodes[n].children.as_deref().unwrap_or(&[]);
            let Some(c) = children.get(*next).map(|c| c.value()) else {
                mark[n] = Mark::Done;
                stack.pop();
                continue;
            };
            *next += 1;
            match mark.get(c) {
                Some(Mark::OnPath) => {
                    return Err(ctx.invalid(format!(
                        "{} is its own ancestor: the node hierarchy has a cycle",
                        name(c)
                    )));
                }
                Some(Mark::New) => {
                    mark[c] = Mark::OnPath;
                    stack.push((c, 0));
                }
                // Done, or out of range (reported when the node is visited).
                _ => {}
            }
        }
    }
    // glTF requires the hierarchy to be disjoint strict trees. A node under several
    // parents would be placed once per path from a root, which a file of a few hundred
    // bytes can make exponential; it is refused rather than expanded.
    if let Some((i, &p)) = parents.iter().enumerate().find(|(_, p)| **p > 1) {
        return Err(ctx.invalid(format!(
            "{} is the child of {p} nodes; glTF nodes must form strict trees (one parent each)",
            name(i)
        )));
    }
    let mut listed = vec![false; nodes.len()];
    for r in roots {
        let i = r.value();
        let Some(seen) = listed.get_mut(i) else {
            continue;
        };
        if *seen {
            return Err(ctx.invalid(format!(
                "{} is listed more than once among the scene's root nodes",
                name(i)
            )));
        }
        *seen = true;
        if parents[i] > 0 {
            return Err(ctx.invalid(format!(
                "{} is a root node of the scene and also a child of another node; glTF root \
                 nodes must not have a parent",
                name(i)
            )));
        }
    }
    Ok(())
}

/// Visits node `ni` under occurrence `parent_node` with world transform `parent` (world
/// from parent), depth first, children in order.
fn visit(
    ctx: &mut Ctx<'_>,
    walk: &mut Walk<'_>,
    ni: usize,
    parent_node: Option<usize>,
    parent: Mat4,
    depth: usize,
) -> Result<()> {
    let root = ctx.root;
    let node = root
        .nodes
        .get(ni)
        .ok_or_else(|| ctx.invalid(format!("node {ni} does not exist")))?;
    let name = label("node", ni, node.name.as_deref());
    check_local(node, &name).map_err(|m| ctx.invalid(m))?;
    // Guard the stack (the hierarchy is known to be strict trees without cycles).
    if depth >= MAX_DEPTH {
        return Err(ctx.invalid(format!(
            "{name}: the node hierarchy is deeper than {MAX_DEPTH} levels, the most raymap accepts"
        )));
    }
    // Compose the world transform: world = parent × local.
    let world = parent * local_transform(node);
    let world_affine = Affine3A::from_mat4(world);
    let display_name = node.name.clone().unwrap_or_else(|| format!("node_{ni}"));
    let needs_transform = node.mesh.is_some() || node.camera.is_some() || light_of(node).is_some();
    if needs_transform {
        if !world.is_finite() {
            return Err(ctx.invalid(format!("{name} has a non-finite world transform")));
        }
        let reach = world_affine.translation.abs().max_element();
        if reach > MAX_WORLD_COORDINATE {
            return Err(ctx.invalid(format!(
                "{name} is placed {reach:e} m from the origin, beyond the \
                 ±{MAX_WORLD_COORDINATE:e} m raymap accepts"
            )));
        }
        let det = Mat3::from(world_affine.matrix3).determinant();
        if (node.mesh.is_some() || node.camera.is_some())
            && !(det.abs() >= MIN_DETERMINANT && det.is_finite())
        {
            return Err(ctx.invalid(format!(
                "{name} has a {} world transform (determinant {det:e})",
                if det.is_finite() {
                    "singular"
                } else {
                    "too large"
                }
            )));
        }
    }
    // Record the occurrence; what it places is attached below.
    let gi = walk.placed.graph.nodes.len();
    walk.placed.graph.nodes.push(SceneNode {
        name: display_name.clone(),
        gltf_index: ni,
        parent: parent_node,
        local: local_of(node),
        world,
        instances: Vec::new(),
        lights: Vec::new(),
        cameras: Vec::new(),
    });
    if node.skin.is_some() {
        ctx.warnings.push(format!(
            "{name}: skinning is not supported; the mesh is shown unskinned"
        ));
    }
    // Instance the mesh.
    if let Some(m) = node.mesh {
        let mi = m.value();
        let weights = morph_weights(root, node, mi);
        let key = (mi, weights.iter().map(|w| w.to_bits()).collect::<Vec<_>>());
        let mesh_index = match walk.mesh_cache.get(&key) {
            Some(&i) => i,
            None => {
                let built = mesh::build_mesh(
                    ctx,
                    mi,
                    &weights,
                    walk.default_material,
                    &mut walk.placed.uses_default_material,
                )?;
                let i = if built.triangles.is_empty() {
                    ctx.warnings.push(format!(
                        "{}: no triangles to render",
                        label(
                            "mesh",
                            mi,
                            root.meshes.get(mi).and_then(|m| m.name.as_deref())
                        )
                    ));
                    None
                } else {
                    walk.triangles += built.triangles.len();
                    if walk.triangles > ctx.limits.max_triangles {
                        return Err(ctx.invalid(format!(
                            "{}: the scene's meshes hold more than {} triangles, the limit \
                             (LoadLimits::max_triangles, --max-triangles)",
                            label(
                                "mesh",
                                mi,
                                root.meshes.get(mi).and_then(|m| m.name.as_deref())
                            ),
                            ctx.limits.max_triangles
                        )));
                    }
                    walk.placed.meshes.push(built);
                    Some((walk.placed.meshes.len() - 1) as u32)
                };
                walk.mesh_cache.insert(key, i);
                i
            }
        };
        if let Some(mesh) = mesh_index {
            if walk.placed.instances.len() >= ctx.limits.max_instances {
                return Err(ctx.invalid(format!(
                    "{name}: the scene places more than {} mesh instances, the limit \
                     (LoadLimits::max_instances, --max-instances)",
                    ctx.limits.max_instances
                )));
            }
            walk.placed.graph.nodes[gi]
                .instances
                .push(walk.placed.instances.len());
            walk.placed
                .instances
                .push(Instance::new(display_name.clone(), ni, mesh, world_affine));
        }
    }
    // Place the camera.
    if let Some(c) = node.camera {
        let before = walk.placed.cameras.len();
        place_camera(ctx, walk, c.value(), &name, &display_name, world_affine)?;
        if walk.placed.cameras.len() > before {
            walk.placed.graph.nodes[gi].cameras.push(before);
        }
    }
    // Place the light.
    if let Some(li) = light_of(node) {
        walk.placed.graph.nodes[gi]
            .lights
            .push(walk.placed.lights.len());
        place_light(ctx, walk, li, &name, display_name, world_affine, gi)?;
    }
    // Recurse into the children.
    for child in node.children.iter().flatten() {
        visit(ctx, walk, child.value(), Some(gi), world, depth + 1)?;
    }
    Ok(())
}

/// The default morph weights of a node's mesh: the node's `weights`, else the mesh's.
fn morph_weights(root: &json::Root, node: &json::Node, mi: usize) -> Vec<f32> {
    let targets = root.meshes.get(mi).map_or(0, |m| {
        m.primitives
            .iter()
            .map(|p| p.targets.as_ref().map_or(0, Vec::len))
            .max()
            .unwrap_or(0)
    });
    if targets == 0 {
        return Vec::new();
    }
    let given = node
        .weights
        .as_deref()
        .or_else(|| root.meshes.get(mi).and_then(|m| m.weights.as_deref()))
        .unwrap_or(&[]);
    (0..targets)
        .map(|i| given.get(i).copied().unwrap_or(0.0))
        .collect()
}

/// The KHR_lights_punctual light index on a node.
fn light_of(node: &json::Node) -> Option<usize> {
    node.extensions
        .as_ref()?
        .khr_lights_punctual
        .as_ref()
        .map(|l| l.light.value())
}

fn place_camera(
    ctx: &mut Ctx<'_>,
    walk: &mut Walk<'_>,
    ci: usize,
    node_label: &str,
    node_name: &str,
    world: Affine3A,
) -> Result<()> {
    let cam = ctx
        .root
        .cameras
        .get(ci)
        .ok_or_else(|| ctx.invalid(format!("{node_label}: camera {ci} does not exist")))?;
    let what = format!(
        "{} on {node_label}",
        label("camera", ci, cam.name.as_deref())
    );
    match (cam.type_, &cam.perspective) {
        (Checked::Valid(CameraType::Perspective), Some(p)) => {
            if !(p.yfov.is_finite() && p.yfov > 0.0 && p.yfov < std::f32::consts::PI) {
                return Err(ctx.invalid(format!("{what}: yfov {} is not in (0, π)", p.yfov)));
            }
            let aspect_ratio = match p.aspect_ratio {
                Some(a) if a.is_finite() && a > 0.0 => Some(a),
                Some(a) => {
                    ctx.warnings
                        .push(format!("{what}: aspectRatio {a} ignored"));
                    None
                }
                None => None,
            };
            // Drop the scale: the camera frame is rigid.
            walk.placed.cameras.push(Camera {
                name: cam.name.clone().unwrap_or_else(|| node_name.to_owned()),
                world_from_camera: rigid_part(world),
                yfov: p.yfov,
                aspect_ratio,
            });
        }
        (Checked::Valid(CameraType::Orthographic), _) => {
            walk.placed.skipped_cameras += 1;
            ctx.warnings.push(format!(
                "glTF {what} is orthographic; only perspective cameras are supported, skipped (--camera counts perspective cameras only)"
            ));
        }
        _ => return Err(ctx.invalid(format!("{what}: type and projection do not match"))),
    }
    Ok(())
}

fn place_light(
    ctx: &mut Ctx<'_>,
    walk: &mut Walk<'_>,
    li: usize,
    node_label: &str,
    name: String,
    world: Affine3A,
    node: usize,
) -> Result<()> {
    let lights: &[GltfLight] = ctx.root.as_ref();
    let light = lights
        .get(li)
        .ok_or_else(|| ctx.invalid(format!("{node_label}: light {li} does not exist")))?;
    let what = format!(
        "{} on {node_label}",
        label("light", li, light.name.as_deref())
    );
    // Check the emission.
    let [r, g, b] = light.color;
    let k = light.intensity;
    if ![r, g, b, k].iter().all(|v| v.is_finite() && *v >= 0.0) {
        return Err(ctx.invalid(format!(
            "{what}: colour and intensity must be finite and ≥ 0"
        )));
    }
    let source = LightSource {
        node,
        color: Rgb::new(r, g, b),
        intensity: k,
    };
    let emission = source.emission();
    if !emission.is_finite() {
        return Err(ctx.invalid(format!(
            "{what}: colour × intensity {:?} overflows (must be finite)",
            emission.0
        )));
    }
    // Position and emission axis (the node's −Z) in world space.
    let (position, direction) = light_pose(world);
    let Checked::Valid(kind) = light.type_ else {
        return Err(ctx.invalid(format!("{what}: invalid type")));
    };
    if kind != LightType::Point && direction == Vec3::ZERO {
        return Err(ctx.invalid(format!(
            "{what}: the node transform collapses the light direction"
        )));
    }
    walk.placed.graph.lights.push(source);
    walk.placed.lights.push(match kind {
        LightType::Point => Light::Point {
            name,
            position,
            intensity: emission,
        },
        LightType::Directional => Light::Directional {
            name,
            direction,
            irradiance: emission,
        },
        LightType::Spot => {
            let (inner, outer) = light
                .spot
                .as_ref()
                .map_or((0.0, std::f32::consts::FRAC_PI_4), |s| {
                    (s.inner_cone_angle, s.outer_cone_angle)
                });
            if !(inner.is_finite() && outer.is_finite()) {
                return Err(ctx.invalid(format!("{what}: cone angles must be finite")));
            }
            let outer_c = outer.clamp(0.0, std::f32::consts::FRAC_PI_2);
            let inner_c = inner.clamp(0.0, outer_c);
            if (inner_c, outer_c) != (inner, outer) {
                ctx.warnings.push(format!(
                    "{what}: cone angles ({inner}, {outer}) clamped to ({inner_c}, {outer_c})"
                ));
            }
            Light::Spot {
                name,
                position,
                direction,
                intensity: emission,
                cos_inner: inner_c.cos(),
                cos_outer: outer_c.cos(),
            }
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trs_matches_matrix_form() {
        let node: json::Node = serde_json::from_str(
            r#"{"translation":[1,2,3],"rotation":[0,0.7071068,0,0.7071068],"scale":[2,2,2]}"#,
        )
        .unwrap();
        let m = local_transform(&node);
        let p = m.transform_point3(Vec3::X);
        // Scale 2, rotate +90° about Y (x → −z), translate.
        assert!((p - Vec3::new(1.0, 2.0, 1.0)).length() < 1e-5, "{p}");
    }

    #[test]
    fn unnormalized_rotation_is_normalized() {
        let node: json::Node = serde_json::from_str(r#"{"rotation":[0,0,0,2]}"#).unwrap();
        assert!(local_transform(&node).abs_diff_eq(Mat4::IDENTITY, 1e-6));
    }
}
