use crate::accel::{Hit, SceneAccel};
use crate::color::Rgb;
use crate::math::Ray;
use crate::scene::{LightSet, Scene, SurfaceInteraction};

/// A scene made ready for tracing: the scene, its two-level BVH and its light set.
#[derive(Clone, Debug)]
pub struct PreparedScene {
    /// The scene itself.
    pub scene: Scene,
    /// The ray-intersection accelerator over the scene's instances.
    pub accel: SceneAccel,
    /// Every light with its power-proportional selection distribution.
    pub lights: LightSet,
}

impl PreparedScene {
    /// Builds the BVHs and the light set of `scene`.
    #[must_use]
    pub fn new(scene: Scene) -> Self {
        let accel = Self::build_accel(&scene);
        let lights = LightSet::new(&scene);
        PreparedScene {
            scene,
            accel,
            lights,
        }
    }

    /// The two-level BVH over `scene`'s meshes and instances (instance indices = the
    /// scene's).
    #[must_use]
    pub fn build_accel(scene: &Scene) -> SceneAccel {
        SceneAccel::new(
            scene
                .meshes
                .iter()
                .map(|m| (m.positions.as_slice(), m.triangles.as_slice())),
            scene
                .instances
                .iter()
                .map(|i| (i.mesh, i.world_from_object)),
        )
    }

    /// The closest hit along `ray` and its surface interaction.
    #[must_use]
    pub fn intersect(&self, ray: &Ray) -> Option<(Hit, SurfaceInteraction)> {
        let hit = self.accel.intersect(ray)?;
        let si = self
            .scene
            .interaction(hit.instance, hit.triangle, hit.b1, hit.b2);
        Some((hit, si))
    }

    /// The closest hit of `ray` with instance `instance` alone and its surface
    /// interaction: bit for bit what [`PreparedScene::intersect`] returns when that
    /// instance holds the closest hit. `None` for an instance index out of range.
    #[must_use]
    pub fn intersect_instance(
        &self,
        instance: u32,
        ray: &Ray,
    ) -> Option<(Hit, SurfaceInteraction)> {
        if instance as usize >= self.scene.instances.len() {
            return None;
        }
        let hit = self.accel.intersect_instance(instance as usize, ray)?;
        let si = self
            .scene
            .interaction(hit.instance, hit.triangle, hit.b1, hit.b2);
        Some((hit, si))
    }

    /// Radiance emitted by the surface at `si` towards direction `wo` (unit, pointing away
    /// from the surface), W·sr⁻¹·m⁻².
    #[must_use]
    pub fn emitted(&self, si: &SurfaceInteraction, wo: crate::math::Vec3) -> Rgb {
        let m = &self.scene.materials[si.material as usize];
        if !m.is_emissive() || (!m.double_sided && si.ng.dot(wo) <= 0.0) {
            Rgb::BLACK
        } else {
            m.emission
        }
    }
}
