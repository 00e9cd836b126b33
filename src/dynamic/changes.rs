//! What differs between the scene a path store was traced in and the edited scene, and
//! the bit-exact comparisons that decide it.

use crate::color::Rgb;
use crate::math::{Aabb, Affine3A, Vec3};
use crate::scene::{Light, LightSet, Material};

/// One object (instance) whose geometry changed: moved, added or removed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectChange {
    /// Index and world bounds (metres) in the traced scene; `None` for an added object.
    pub old: Option<(u32, Aabb)>,
    /// Index in the edited scene; `None` for a removed object.
    pub new: Option<u32>,
}

/// Every change between the traced scene and the edited one, in the terms the update
/// needs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneChanges {
    /// Objects whose geometry changed.
    pub objects: Vec<ObjectChange>,
    /// Indices of materials whose value changed (materials are never removed).
    pub materials: Vec<u32>,
    /// Indices of punctual lights whose value changed.
    pub lights: Vec<u32>,
    /// Index in the edited scene of each instance of the traced scene (`None` when it was
    /// removed); empty when no instance was removed, so indices did not shift.
    pub renumber: Vec<Option<u32>>,
    /// True when instances were added or removed (the top level is rebuilt).
    pub instances_changed: bool,
}

impl SceneChanges {
    /// True when nothing changed.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
            && self.materials.is_empty()
            && self.lights.is_empty()
            && !self.instances_changed
    }
}

fn same_f32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits()
}

fn same_vec3(a: Vec3, b: Vec3) -> bool {
    a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)
}

fn same_rgb(a: Rgb, b: Rgb) -> bool {
    a.0.map(f32::to_bits) == b.0.map(f32::to_bits)
}

/// True when the transforms are equal bit for bit (so −0.0 differs from +0.0: tracing
/// could tell them apart).
#[must_use]
pub fn same_transform(a: &Affine3A, b: &Affine3A) -> bool {
    a.to_cols_array().map(f32::to_bits) == b.to_cols_array().map(f32::to_bits)
}

/// True when the materials scatter and emit identically: every field equal bit for bit
/// (the name is ignored).
#[must_use]
pub fn same_material(a: &Material, b: &Material) -> bool {
    same_rgb(a.base_color, b.base_color)
        && a.base_color_texture == b.base_color_texture
        && same_f32(a.metallic, b.metallic)
        && same_f32(a.roughness, b.roughness)
        && same_f32(a.transmission, b.transmission)
        && same_f32(a.ior, b.ior)
        && same_rgb(a.emission, b.emission)
        && a.double_sided == b.double_sided
}

/// True when two light sets sample the same lights with the same powers, areas and scene
/// sphere, bit for bit (the emitters' positions are not compared: a moved emitter is
/// found from the changed objects).
#[must_use]
pub fn same_light_set(a: &LightSet, b: &LightSet) -> bool {
    let bits = |v: &[Rgb]| -> Vec<[u32; 3]> { v.iter().map(|p| p.0.map(f32::to_bits)).collect() };
    a.lights == b.lights
        && bits(&a.powers) == bits(&b.powers)
        && a.areas
            .iter()
            .map(|x| x.to_bits())
            .eq(b.areas.iter().map(|x| x.to_bits()))
        && a.scene_radius.to_bits() == b.scene_radius.to_bits()
        && a.scene_center.to_array().map(f32::to_bits)
            == b.scene_center.to_array().map(f32::to_bits)
}

/// True when the lights emit identically: same kind, every field equal bit for bit (the
/// name is ignored).
#[must_use]
pub fn same_light(a: &Light, b: &Light) -> bool {
    match (a, b) {
        (
            Light::Point {
                position: p0,
                intensity: i0,
                ..
            },
            Light::Point {
                position: p1,
                intensity: i1,
                ..
            },
        ) => same_vec3(*p0, *p1) && same_rgb(*i0, *i1),
        (
            Light::Spot {
                position: p0,
                direction: d0,
                intensity: i0,
                cos_inner: ci0,
                cos_outer: co0,
                ..
            },
            Light::Spot {
                position: p1,
                direction: d1,
                intensity: i1,
                cos_inner: ci1,
                cos_outer: co1,
                ..
            },
        ) => {
            same_vec3(*p0, *p1)
                && same_vec3(*d0, *d1)
                && same_rgb(*i0, *i1)
                && same_f32(*ci0, *ci1)
                && same_f32(*co0, *co1)
        }
        (
            Light::Directional {
                direction: d0,
                irradiance: e0,
                ..
            },
            Light::Directional {
                direction: d1,
                irradiance: e1,
                ..
            },
        ) => same_vec3(*d0, *d1) && same_rgb(*e0, *e1),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comparisons_are_bitwise() {
        let a = Affine3A::from_translation(Vec3::new(0.0, 1.0, 2.0));
        let b = Affine3A::from_translation(Vec3::new(-0.0, 1.0, 2.0));
        assert!(same_transform(&a, &a));
        assert!(!same_transform(&a, &b), "−0.0 is a different transform");
        let m = Material::diffuse("a", Rgb::splat(0.5));
        let mut renamed = m.clone();
        renamed.name = "b".into();
        assert!(same_material(&m, &renamed));
        renamed.ior = 1.33;
        assert!(!same_material(&m, &renamed));
        let p = Light::Point {
            name: "p".into(),
            position: Vec3::ZERO,
            intensity: Rgb::WHITE,
        };
        let d = Light::Directional {
            name: "p".into(),
            direction: Vec3::NEG_Y,
            irradiance: Rgb::WHITE,
        };
        assert!(same_light(&p, &p.clone()));
        assert!(!same_light(&p, &d));
    }
}
