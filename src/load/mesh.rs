//! glTF meshes → [`Mesh`]: all triangle primitives of a mesh merged, morph targets applied
//! at given weights, degenerate triangles dropped.

use gltf::json;
use gltf::json::mesh::{Mode, Semantic};
use gltf::json::validation::Checked;

use super::{Ctx, label};
use crate::error::Result;
use crate::math::{Aabb, Vec2, Vec3};
use crate::scene::Mesh;

/// A triangle is degenerate when `|e1 × e2| ≤ DEGENERATE_RATIO × (longest edge)²`, i.e. when
/// the sine of its widest-angle deviation from a line is below f32 precision (exactly
/// zero area, repeated vertices, collinear corners).
const DEGENERATE_RATIO: f32 = f32::EPSILON;

/// The vertex index triples of a primitive's faces, converted from `mode`; `None` for
/// non-triangle modes.
fn faces(mode: Mode, idx: &[u32]) -> Option<Vec<[u32; 3]>> {
    let n = idx.len();
    Some(match mode {
        Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        // Strip triangle i = (p_i, p_{i+1+i%2}, p_{i+2-i%2}): alternating winding fixed.
        Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| [idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]])
            .collect(),
        // Fan triangle i = (p_{i+1}, p_{i+2}, p_0).
        Mode::TriangleFan => (0..n.saturating_sub(2))
            .map(|i| [idx[i + 1], idx[i + 2], idx[0]])
            .collect(),
        Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip => return None,
    })
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Points => "POINTS",
        Mode::Lines => "LINES",
        Mode::LineLoop => "LINE_LOOP",
        Mode::LineStrip => "LINE_STRIP",
        Mode::Triangles => "TRIANGLES",
        Mode::TriangleStrip => "TRIANGLE_STRIP",
        Mode::TriangleFan => "TRIANGLE_FAN",
    }
}

/// True when the triangle has (numerically) zero area.
fn is_degenerate([a, b, c]: [Vec3; 3]) -> bool {
    let (e1, e2, e3) = (b - a, c - a, c - b);
    let longest = e1
        .length_squared()
        .max(e2.length_squared())
        .max(e3.length_squared());
    let area2 = e1.cross(e2).length();
    // NaN corners make the comparison false, so they count as degenerate too; so do
    // triangles whose cross product overflows (the shading normal is computed from it).
    let nondegenerate = area2 > DEGENERATE_RATIO * longest && area2.is_finite();
    !nondegenerate
}

/// The attribute accessor of `prim` for `semantic`.
fn attribute(prim: &json::mesh::Primitive, semantic: Semantic) -> Option<usize> {
    prim.attributes
        .get(&Checked::Valid(semantic))
        .map(|i| i.value())
}

/// Spends `bytes` of the load's budget on `what`.
fn spend(ctx: &Ctx<'_>, bytes: u64, what: &str) -> Result<()> {
    ctx.budget.spend(bytes, what).map_err(|m| ctx.invalid(m))
}

/// One primitive's vertex data, before merging.
struct Part {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    uvs: Option<Vec<Vec2>>,
    triangles: Vec<[u32; 3]>,
    material: u32,
}

/// Builds glTF mesh `mi` with morph-target `weights` (missing weights count as 0).
/// Primitives without a material get `default_material`; `*uses_default` is set when that
/// happens. Returns a mesh with no triangles when nothing is renderable.
pub(crate) fn build_mesh(
    ctx: &mut Ctx<'_>,
    mi: usize,
    weights: &[f32],
    default_material: u32,
    uses_default: &mut bool,
) -> Result<Mesh> {
    let root = ctx.root;
    let gmesh = root
        .meshes
        .get(mi)
        .ok_or_else(|| ctx.invalid(format!("mesh {mi} does not exist")))?;
    let name = label("mesh", mi, gmesh.name.as_deref());
    if let Some(w) = weights.iter().find(|w| !w.is_finite()) {
        return Err(ctx.invalid(format!("{name}: morph weight {w} is not finite")));
    }
    let mut parts = Vec::new();
    let mut triangles = 0usize;
    for (pi, prim) in gmesh.primitives.iter().enumerate() {
        let what = format!("{name} primitive {pi}");
        let Checked::Valid(mode) = prim.mode else {
            return Err(ctx.invalid(format!("{what}: invalid mode")));
        };
        if faces(mode, &[]).is_none() {
            ctx.warnings.push(format!(
                "{what}: mode {} skipped (only triangles are rendered)",
                mode_name(mode)
            ));
            continue;
        }
        if let Some(part) = read_part(
            ctx,
            prim,
            mode,
            &what,
            weights,
            default_material,
            uses_default,
        )? {
            // Stop as soon as the mesh alone is over the limit, not once it is all decoded
            // (a primitive list repeated thousands of times is cheap to write).
            triangles += part.triangles.len();
            if triangles > ctx.limits.max_triangles {
                return Err(ctx.invalid(format!(
                    "{name}: more than {} triangles by primitive {pi}, the limit \
                     (LoadLimits::max_triangles, --max-triangles)",
                    ctx.limits.max_triangles
                )));
            }
            parts.push(part);
        }
    }
    merge(ctx, &name, gmesh, mi, parts)
}

/// Reads one triangle primitive; `None` when it has no faces.
fn read_part(
    ctx: &mut Ctx<'_>,
    prim: &json::mesh::Primitive,
    mode: Mode,
    what: &str,
    weights: &[f32],
    default_material: u32,
    uses_default: &mut bool,
) -> Result<Option<Part>> {
    // Read the vertex attributes.
    let pos_acc = attribute(prim, Semantic::Positions)
        .ok_or_else(|| ctx.invalid(format!("{what} has no POSITION attribute")))?;
    let mut positions = ctx
        .buffers
        .read_vec3(pos_acc, &format!("POSITION of {what}"))?;
    let n = positions.len();
    let check_len = |len: usize, attr: &str| {
        if len == n {
            Ok(())
        } else {
            Err(ctx.invalid(format!(
                "{what}: {attr} has {len} elements, POSITION has {n}"
            )))
        }
    };
    let mut normals = match attribute(prim, Semantic::Normals) {
        Some(a) => Some(ctx.buffers.read_vec3(a, &format!("NORMAL of {what}"))?),
        None => None,
    };
    if let Some(nm) = &normals {
        check_len(nm.len(), "NORMAL")?;
    }
    let uvs = match attribute(prim, Semantic::TexCoords(0)) {
        Some(a) => Some(ctx.buffers.read_vec2(a, &format!("TEXCOORD_0 of {what}"))?),
        None => None,
    };
    if let Some(uv) = &uvs {
        check_len(uv.len(), "TEXCOORD_0")?;
    }
    // Add the weighted morph-target displacements.
    for (ti, target) in prim.targets.iter().flatten().enumerate() {
        let w = weights.get(ti).copied().unwrap_or(0.0);
        if w == 0.0 {
            continue;
        }
        if let Some(a) = target.positions {
            let d = ctx
                .buffers
                .read_vec3(a.value(), &format!("morph target {ti} POSITION of {what}"))?;
            check_len(d.len(), &format!("morph target {ti} POSITION"))?;
            positions.iter_mut().zip(&d).for_each(|(p, d)| *p += w * *d);
        }
        if let (Some(a), Some(nm)) = (target.normals, normals.as_mut()) {
            let d = ctx
                .buffers
                .read_vec3(a.value(), &format!("morph target {ti} NORMAL of {what}"))?;
            check_len(d.len(), &format!("morph target {ti} NORMAL"))?;
            nm.iter_mut().zip(&d).for_each(|(v, d)| *v += w * *d);
        }
    }
    if let Some(nm) = normals.as_mut() {
        nm.iter_mut().for_each(|v| *v = v.normalize_or_zero());
    }
    // Reject non-finite positions.
    if let Some((v, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(ctx.invalid(format!("{what}: vertex {v} has a non-finite position {p}")));
    }
    // Assemble the faces and check their indices.
    let indices = match prim.indices {
        Some(a) => ctx
            .buffers
            .read_indices(a.value(), &format!("indices of {what}"))?,
        None => {
            spend(ctx, n as u64 * 4, &format!("the vertex list of {what}"))?;
            (0..n as u32).collect()
        }
    };
    if mode == Mode::Triangles && indices.len() % 3 != 0 {
        // Without an index accessor the vertices are the triangles' corners.
        let (count, noun) = if prim.indices.is_some() {
            (indices.len(), "indices")
        } else {
            (n, "vertices (the primitive has no indices)")
        };
        ctx.warnings.push(format!(
            "{what}: {count} {noun} is not a multiple of 3; the last {} ignored",
            indices.len() % 3
        ));
    }
    if let Some((k, &i)) = indices.iter().enumerate().find(|&(_, &i)| i as usize >= n) {
        return Err(ctx.invalid(format!(
            "{what}: index {i} (at position {k}) is out of range: the primitive has {n} vertices"
        )));
    }
    // A strip or fan makes a triangle of every index: spend them before they are made.
    let face_count = match mode {
        Mode::Triangles => indices.len() / 3,
        _ => indices.len().saturating_sub(2),
    };
    spend(
        ctx,
        face_count as u64 * 12,
        &format!("the {face_count} triangles of {what}"),
    )?;
    let triangles = faces(mode, &indices).unwrap_or_default();
    if triangles.is_empty() {
        return Ok(None);
    }
    let material = match prim.material {
        Some(m) => m.value() as u32,
        None => {
            *uses_default = true;
            default_material
        }
    };
    Ok(Some(Part {
        positions,
        normals,
        uvs,
        triangles,
        material,
    }))
}

/// Concatenates the primitives of one mesh, dropping degenerate triangles.
fn merge(
    ctx: &mut Ctx<'_>,
    name: &str,
    gmesh: &json::Mesh,
    mi: usize,
    parts: Vec<Part>,
) -> Result<Mesh> {
    let all_normals = parts.iter().all(|p| p.normals.is_some());
    let any_normals = parts.iter().any(|p| p.normals.is_some());
    let any_uvs = parts.iter().any(|p| p.uvs.is_some());
    if any_normals && !all_normals {
        ctx.warnings.push(format!(
            "{name}: some primitives lack normals; the whole mesh is shaded with face normals"
        ));
    }
    let total: usize = parts.iter().map(|p| p.positions.len()).sum();
    if u32::try_from(total).is_err() {
        return Err(ctx.invalid(format!(
            "{name} has {total} vertices, more than u32 indices allow"
        )));
    }
    // The merged mesh is a second copy of its parts until they are dropped.
    let vertex_bytes = 12 + if all_normals { 12 } else { 0 } + if any_uvs { 8 } else { 0 };
    let triangle_count: usize = parts.iter().map(|p| p.triangles.len()).sum();
    spend(
        ctx,
        total as u64 * vertex_bytes + triangle_count as u64 * 16,
        &format!("{name} as stored ({total} vertices, {triangle_count} triangles)"),
    )?;
    let mut mesh = Mesh {
        name: gmesh.name.clone().unwrap_or_else(|| format!("mesh_{mi}")),
        positions: Vec::with_capacity(total),
        normals: all_normals.then(|| Vec::with_capacity(total)),
        uvs: any_uvs.then(|| Vec::with_capacity(total)),
        triangles: Vec::new(),
        triangle_materials: Vec::new(),
        bounds: Aabb::EMPTY,
    };
    let mut degenerate = 0usize;
    for part in parts {
        let base = mesh.positions.len() as u32;
        let kept_before = mesh.triangles.len();
        for t in &part.triangles {
            if is_degenerate(t.map(|i| part.positions[i as usize])) {
                degenerate += 1;
                continue;
            }
            mesh.triangles.push(t.map(|i| i + base));
            mesh.triangle_materials.push(part.material);
        }
        if !part.triangles.is_empty() && mesh.triangles.len() == kept_before {
            ctx.zero_area_primitives
                .push((name.to_string(), part.material));
        }
        let count = part.positions.len();
        mesh.positions.extend(part.positions);
        if let (Some(dst), Some(src)) = (mesh.normals.as_mut(), part.normals) {
            dst.extend(src);
        }
        if let Some(dst) = mesh.uvs.as_mut() {
            match part.uvs {
                Some(src) => dst.extend(
                    src.into_iter()
                        .map(|uv| if uv.is_finite() { uv } else { Vec2::ZERO }),
                ),
                None => dst.extend(std::iter::repeat_n(Vec2::ZERO, count)),
            }
        }
    }
    if degenerate > 0 {
        ctx.warnings.push(format!(
            "{name}: {degenerate} degenerate (zero-area) triangle{} dropped",
            if degenerate == 1 { "" } else { "s" }
        ));
    }
    mesh.update_bounds();
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strip_and_fan_conversion() {
        let idx = [0, 1, 2, 3, 4];
        assert_eq!(
            faces(Mode::TriangleStrip, &idx).unwrap(),
            vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]
        );
        assert_eq!(
            faces(Mode::TriangleFan, &idx).unwrap(),
            vec![[1, 2, 0], [2, 3, 0], [3, 4, 0]]
        );
        assert_eq!(faces(Mode::Triangles, &idx).unwrap(), vec![[0, 1, 2]]);
        assert!(faces(Mode::Points, &idx).is_none());
        assert!(faces(Mode::TriangleStrip, &[0, 1]).unwrap().is_empty());
    }

    #[test]
    fn strip_winding_is_consistent() {
        // A strip over a planar zig-zag: every face normal must point the same way.
        let p: Vec<Vec3> = (0..6)
            .map(|i| Vec3::new((i / 2) as f32, (i % 2) as f32, 0.0))
            .collect();
        for t in faces(Mode::TriangleStrip, &[0, 1, 2, 3, 4, 5]).unwrap() {
            let [a, b, c] = t.map(|i| p[i as usize]);
            assert!((b - a).cross(c - a).z < 0.0, "{t:?}");
        }
    }

    #[test]
    fn degenerate_detection() {
        let o = Vec3::ZERO;
        assert!(is_degenerate([o, o, Vec3::X]));
        assert!(is_degenerate([o, Vec3::X, Vec3::X * 2.0]));
        assert!(is_degenerate([o, Vec3::splat(0.1), Vec3::splat(0.3)]));
        assert!(!is_degenerate([o, Vec3::X, Vec3::Y]));
        assert!(!is_degenerate([o, Vec3::X * 1e-3, Vec3::Y * 1e-3]));
        assert!(is_degenerate([o, Vec3::X, Vec3::NAN]));
    }
}
