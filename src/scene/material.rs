use crate::color::Rgb;

/// A reference from a material to a texture.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureRef {
    /// Index into [`crate::scene::Scene::textures`].
    pub texture: u32,
    /// Which TEXCOORD set the texture uses (only set 0 is loaded).
    pub texcoord: u32,
}

/// A surface material, mapped from glTF's metallic-roughness model.
///
/// The scattering model is a stochastic mix of three ideal lobes:
/// - with weight `transmission`: a smooth dielectric (Fresnel reflection and refraction with
///   `ior`, refraction tinted by the base colour);
/// - of the rest, with weight `metallic`: a perfect mirror tinted by the base colour;
/// - the remainder: Lambertian diffuse with albedo = base colour.
///
/// Roughness is recorded but not modelled: every specular lobe is perfectly smooth. This
/// reproduces the conventions' three canonical cases exactly (diffuse: metallic 0,
/// roughness 1; mirror: metallic 1, roughness 0; glass: transmission 1).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// glTF material name (or `material_<index>`).
    pub name: String,
    /// Base colour factor (linear RGB, dimensionless).
    pub base_color: Rgb,
    /// Base-colour texture multiplied into `base_color`, if any.
    pub base_color_texture: Option<TextureRef>,
    /// Mirror weight in [0, 1].
    pub metallic: f32,
    /// Roughness in [0, 1] (not modelled; see the type docs).
    pub roughness: f32,
    /// Dielectric transmission weight in [0, 1] (KHR_materials_transmission).
    pub transmission: f32,
    /// Index of refraction of the dielectric lobe (KHR_materials_ior, default 1.5).
    pub ior: f32,
    /// Emitted radiance, W·sr⁻¹·m⁻² per channel (emissiveFactor × emissive strength).
    pub emission: Rgb,
    /// Whether the surface emits from both faces (glTF `doubleSided`); scattering is
    /// always two-sided.
    pub double_sided: bool,
}

impl Default for Material {
    /// glTF's default material: white, fully metallic, fully rough; we follow the glTF
    /// default values.
    fn default() -> Self {
        Material {
            name: "default".into(),
            base_color: Rgb::WHITE,
            base_color_texture: None,
            metallic: 1.0,
            roughness: 1.0,
            transmission: 0.0,
            ior: 1.5,
            emission: Rgb::BLACK,
            double_sided: false,
        }
    }
}

impl Material {
    /// A Lambertian material with the given albedo.
    #[must_use]
    pub fn diffuse(name: &str, albedo: Rgb) -> Self {
        Material {
            name: name.into(),
            base_color: albedo,
            metallic: 0.0,
            ..Default::default()
        }
    }

    /// True when the material emits light.
    #[must_use]
    pub fn is_emissive(&self) -> bool {
        self.emission.max_channel() > 0.0
    }

    /// Probability weights of the (dielectric, mirror, diffuse) lobes; they sum to one.
    #[must_use]
    pub fn lobe_weights(&self) -> [f32; 3] {
        let t = self.transmission.clamp(0.0, 1.0);
        let m = (1.0 - t) * self.metallic.clamp(0.0, 1.0);
        [t, m, 1.0 - t - m]
    }

    /// True when every lobe is a delta distribution (no diffuse part).
    #[must_use]
    pub fn is_purely_specular(&self) -> bool {
        self.lobe_weights()[2] <= 0.0
    }
}
