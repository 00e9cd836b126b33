//! Checks applied to every edit before it reaches the scene, so that the scene stays valid
//! (finite, invertible, in range) and the tracing core never fails on it.

use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::math::{Affine3A, Mat3};
use crate::scene::{Light, MAX_WORLD_COORDINATE, Material, Mesh};

fn bad<T>(what: String) -> Result<T> {
    Err(Error::InvalidEdit(what))
}

/// Accepts a `world_from_object` transform that is finite and invertible (with a finite
/// inverse), as the loader requires of node transforms.
pub fn check_transform(world_from_object: &Affine3A) -> Result<()> {
    if !world_from_object.is_finite() {
        return bad(format!(
            "transform {:?} is not finite",
            world_from_object.to_cols_array()
        ));
    }
    let det = Mat3::from(world_from_object.matrix3).determinant();
    // A determinant that is zero or underflows makes the inverse (and so the normals and
    // the object-space rays) infinite; one that overflows, the normals.
    if !det.is_finite() {
        return bad(format!(
            "transform {:?} is too large: its determinant overflows",
            world_from_object.to_cols_array()
        ));
    }
    if det == 0.0 || !world_from_object.inverse().is_finite() {
        return bad(format!(
            "transform {:?} is singular (determinant {det})",
            world_from_object.to_cols_array()
        ));
    }
    Ok(())
}

/// Accepts `mesh` placed at `world_from_object` when every corner of its placed bounds is
/// finite and within ±[`MAX_WORLD_COORDINATE`] metres, as the loader requires of loaded
/// instances (a finite transform can still carry a mesh past what f32 arithmetic holds).
///
/// # Errors
/// [`Error::InvalidEdit`] naming the mesh and how far it reaches.
pub fn check_placement(mesh: &Mesh, world_from_object: &Affine3A) -> Result<()> {
    let reach = mesh.reach_when_placed(world_from_object);
    if reach > MAX_WORLD_COORDINATE {
        return bad(format!(
            "mesh `{}` placed there reaches {reach:e} m from the origin, beyond the \
             ±{MAX_WORLD_COORDINATE:e} m a scene may span",
            mesh.name
        ));
    }
    Ok(())
}

/// Accepts a whole scene handed to an engine: every mesh well formed, every instance
/// placed by a valid transform within ±[`MAX_WORLD_COORDINATE`], every light and material
/// valid. Loaded scenes always pass; a scene built or posed by hand may not.
///
/// # Errors
/// [`Error::InvalidSetting`] naming the first offending mesh, instance, light or material.
pub fn check_scene(scene: &crate::scene::Scene) -> Result<()> {
    let named = |what: String, e: Error| {
        let detail = match e {
            Error::InvalidEdit(m) => m,
            other => other.to_string(),
        };
        Error::InvalidSetting(format!("{what}: {detail}"))
    };
    for (i, m) in scene.meshes.iter().enumerate() {
        check_mesh(m, scene.materials.len()).map_err(|e| named(format!("mesh {i}"), e))?;
        // The placement check trusts the bounds: a hand-built mesh may not have them.
        let fresh = m.triangle_bounds();
        let holds =
            fresh.is_empty() || (m.bounds.contains(fresh.min) && m.bounds.contains(fresh.max));
        if !holds {
            return Err(Error::InvalidSetting(format!(
                "mesh {i} (`{}`): its bounds do not hold its triangles (Mesh::update_bounds)",
                m.name
            )));
        }
    }
    for inst in &scene.instances {
        let what = || format!("object `{}`", inst.name);
        let Some(mesh) = scene.meshes.get(inst.mesh as usize) else {
            return Err(Error::InvalidSetting(format!(
                "{}: mesh {} does not exist (the scene has {})",
                what(),
                inst.mesh,
                scene.meshes.len()
            )));
        };
        check_transform(&inst.world_from_object)
            .and_then(|()| check_placement(mesh, &inst.world_from_object))
            .map_err(|e| named(what(), e))?;
    }
    for (i, l) in scene.punctual_lights.iter().enumerate() {
        check_light(l).map_err(|e| named(format!("light {i}"), e))?;
    }
    for m in &scene.materials {
        check_material(m, scene.textures.len())
            .map_err(|e| named(format!("material `{}`", m.name), e))?;
    }
    Ok(())
}

fn check_rgb(what: &str, c: Rgb) -> Result<()> {
    if c.0.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return bad(format!("{what} {:?} must be finite and non-negative", c.0));
    }
    Ok(())
}

fn check_unit_interval(what: &str, v: f32) -> Result<()> {
    if !(0.0..=1.0).contains(&v) {
        return bad(format!("{what} {v} must lie in [0, 1]"));
    }
    Ok(())
}

/// Accepts a material whose colours are finite and non-negative, whose weights lie in
/// [0, 1], whose index of refraction is finite and positive and whose texture (if any) is
/// one of the scene's `textures` textures.
pub fn check_material(m: &Material, textures: usize) -> Result<()> {
    let name = &m.name;
    check_rgb(&format!("material `{name}`: base colour"), m.base_color)?;
    check_rgb(&format!("material `{name}`: emission"), m.emission)?;
    check_unit_interval(&format!("material `{name}`: metallic"), m.metallic)?;
    check_unit_interval(&format!("material `{name}`: roughness"), m.roughness)?;
    check_unit_interval(&format!("material `{name}`: transmission"), m.transmission)?;
    if !(m.ior.is_finite() && m.ior > 0.0) {
        return bad(format!(
            "material `{name}`: index of refraction {} must be finite and positive",
            m.ior
        ));
    }
    if let Some(t) = m.base_color_texture
        && (t.texture as usize >= textures || t.texcoord != 0)
    {
        return bad(format!(
            "material `{name}`: texture {} (TEXCOORD_{}) does not exist (the scene has {textures} textures, and only TEXCOORD_0)",
            t.texture, t.texcoord
        ));
    }
    Ok(())
}

/// Accepts a light with a finite position, a unit direction (within 1e-3), finite
/// non-negative intensity or irradiance and cone cosines in [−1, 1].
pub fn check_light(l: &Light) -> Result<()> {
    let name = l.name();
    // Within the span the loader allows, so that distances to it stay finite.
    let position_ok =
        |p: crate::math::Vec3| p.is_finite() && p.abs().max_element() <= MAX_WORLD_COORDINATE;
    let unit = |d: crate::math::Vec3| d.is_finite() && (d.length() - 1.0).abs() <= 1e-3;
    match l {
        Light::Point {
            position,
            intensity,
            ..
        } => {
            if !position_ok(*position) {
                return bad(format!(
                    "light `{name}`: position {position} is not finite or lies beyond \
                     ±{MAX_WORLD_COORDINATE:e} m"
                ));
            }
            check_rgb(&format!("light `{name}`: intensity"), *intensity)
        }
        Light::Spot {
            position,
            direction,
            intensity,
            cos_inner,
            cos_outer,
            ..
        } => {
            if !position_ok(*position) {
                return bad(format!(
                    "light `{name}`: position {position} is not finite or lies beyond \
                     ±{MAX_WORLD_COORDINATE:e} m"
                ));
            }
            if !unit(*direction) {
                return bad(format!("light `{name}`: direction must be unit length"));
            }
            if !(-1.0..=1.0).contains(cos_inner) || !(-1.0..=1.0).contains(cos_outer) {
                return bad(format!("light `{name}`: cone cosines must lie in [-1, 1]"));
            }
            check_rgb(&format!("light `{name}`: intensity"), *intensity)
        }
        Light::Directional {
            direction,
            irradiance,
            ..
        } => {
            if !unit(*direction) {
                return bad(format!("light `{name}`: direction must be unit length"));
            }
            check_rgb(&format!("light `{name}`: irradiance"), *irradiance)
        }
    }
}

/// Accepts a mesh with at least one triangle, finite positions, in-range vertex indices,
/// no zero-area triangle, one material index per triangle below `materials`, and normals
/// and texture coordinates (if present) given per vertex and finite.
pub fn check_mesh(m: &Mesh, materials: usize) -> Result<()> {
    let name = &m.name;
    let n = m.positions.len();
    if m.triangles.is_empty() {
        return bad(format!("mesh `{name}` has no triangles"));
    }
    if let Some(i) = m.positions.iter().position(|p| !p.is_finite()) {
        return bad(format!("mesh `{name}`: position {i} is not finite"));
    }
    if m.triangle_materials.len() != m.triangles.len() {
        return bad(format!(
            "mesh `{name}`: {} material indices for {} triangles",
            m.triangle_materials.len(),
            m.triangles.len()
        ));
    }
    for (t, (tri, &mat)) in m.triangles.iter().zip(&m.triangle_materials).enumerate() {
        if tri.iter().any(|&i| i as usize >= n) {
            return bad(format!(
                "mesh `{name}`: triangle {t} refers to a vertex beyond its {n} positions"
            ));
        }
        if mat as usize >= materials {
            return bad(format!(
                "mesh `{name}`: triangle {t} uses material {mat} (the scene has {materials})"
            ));
        }
        let [a, b, c] = m.corners(t);
        let area2 = (b - a).cross(c - a).length_squared();
        if area2 == 0.0 {
            return bad(format!("mesh `{name}`: triangle {t} has zero area"));
        }
        // Its normal would come out zero, as the loader's degenerate test knows.
        if !area2.is_finite() {
            return bad(format!(
                "mesh `{name}`: triangle {t} is so large that its area overflows"
            ));
        }
    }
    if let Some(normals) = &m.normals
        && (normals.len() != n || normals.iter().any(|v| !v.is_finite()))
    {
        return bad(format!(
            "mesh `{name}`: normals must be finite, one per position"
        ));
    }
    if let Some(uvs) = &m.uvs
        && (uvs.len() != n || uvs.iter().any(|v| !v.is_finite()))
    {
        return bad(format!(
            "mesh `{name}`: texture coordinates must be finite, one per position"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    #[test]
    fn transforms_must_be_finite_and_invertible() {
        assert!(check_transform(&Affine3A::from_rotation_y(0.3)).is_ok());
        let flat = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
        assert!(check_transform(&flat).is_err());
        let nan = Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0));
        assert!(check_transform(&nan).is_err());
        let tiny = Affine3A::from_scale(Vec3::splat(1e-20));
        assert!(check_transform(&tiny).is_err(), "determinant underflows");
        let mut mesh = Mesh {
            positions: vec![crate::math::Vec3::ZERO, crate::math::Vec3::X],
            triangles: vec![[0, 1, 1]],
            ..Mesh::default()
        };
        mesh.update_bounds();
        let far = Affine3A::from_translation(crate::math::Vec3::new(3e38, 0.0, 0.0));
        assert!(check_transform(&far).is_ok(), "finite and invertible");
        assert!(
            check_placement(&mesh, &far).is_err(),
            "but the mesh reaches too far"
        );
        let near = Affine3A::from_translation(crate::math::Vec3::new(1e8, 0.0, 0.0));
        assert!(check_placement(&mesh, &near).is_ok());
    }

    #[test]
    fn materials_lights_and_meshes_are_range_checked() {
        let mut m = Material::diffuse("m", Rgb::splat(0.5));
        assert!(check_material(&m, 0).is_ok());
        m.metallic = 1.5;
        assert!(check_material(&m, 0).is_err());
        m.metallic = 0.0;
        m.emission = Rgb::new(1.0, f32::INFINITY, 0.0);
        assert!(check_material(&m, 0).is_err());

        let spot = Light::Spot {
            name: "s".into(),
            position: Vec3::ZERO,
            direction: Vec3::new(0.0, -2.0, 0.0),
            intensity: Rgb::WHITE,
            cos_inner: 0.9,
            cos_outer: 0.8,
        };
        assert!(check_light(&spot).is_err(), "direction not unit");
        let point = Light::Point {
            name: "p".into(),
            position: Vec3::ZERO,
            intensity: Rgb::new(-1.0, 0.0, 0.0),
        };
        assert!(check_light(&point).is_err());

        let mut mesh = Mesh {
            name: "tri".into(),
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
            triangles: vec![[0, 1, 2]],
            triangle_materials: vec![0],
            ..Default::default()
        };
        assert!(check_mesh(&mesh, 1).is_ok());
        assert!(check_mesh(&mesh, 0).is_err(), "material out of range");
        mesh.positions[2] = Vec3::X * 2.0;
        assert!(check_mesh(&mesh, 1).is_err(), "zero area");
        mesh.triangles[0] = [0, 1, 3];
        assert!(check_mesh(&mesh, 1).is_err(), "vertex out of range");
    }
}
