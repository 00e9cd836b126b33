//! glTF materials → [`Material`], with base-colour textures decoded to linear RGB.

use std::collections::HashMap;

use gltf::json;

use super::{Ctx, data, label};
use crate::color::{Rgb, srgb_to_linear};
use crate::error::Result;
use crate::scene::{Material, Texture, TextureRef};

/// Converts every material of the file, in file order, and decodes the textures they use
/// (each image once). Returns the materials and textures.
pub(crate) fn load_materials(ctx: &mut Ctx<'_>) -> Result<(Vec<Material>, Vec<Texture>)> {
    let mut textures = Vec::new();
    let mut image_to_texture: HashMap<usize, u32> = HashMap::new();
    let mut materials = Vec::with_capacity(ctx.root.materials.len());
    let mut uses_volume = false;
    for (mi, m) in ctx.root.materials.iter().enumerate() {
        let what = label("material", mi, m.name.as_deref());
        let pbr = &m.pbr_metallic_roughness;
        let ext = m.extensions.as_ref();
        uses_volume |= ext.is_some_and(|e| e.volume.is_some());
        // Read the factors, with glTF's defaults for absent extensions.
        let [r, g, b, _alpha] = pbr.base_color_factor.0;
        let transmission = ext
            .and_then(|e| e.transmission.as_ref())
            .map_or(0.0, |t| t.transmission_factor.0);
        let ior = ext.and_then(|e| e.ior.as_ref()).map_or(1.5, |i| i.ior.0);
        let strength = ext
            .and_then(|e| e.emissive_strength.as_ref())
            .map_or(1.0, |s| s.emissive_strength.0);
        let [er, eg, eb] = m.emissive_factor.0;
        let numbers = [
            r,
            g,
            b,
            pbr.metallic_factor.0,
            pbr.roughness_factor.0,
            transmission,
            ior,
            strength,
            er,
            eg,
            eb,
        ];
        if numbers.iter().any(|v| !v.is_finite()) {
            return Err(ctx.invalid(format!("{what} has a non-finite factor")));
        }
        if strength < 0.0 || er < 0.0 || eg < 0.0 || eb < 0.0 {
            return Err(ctx.invalid(format!("{what} has a negative emission")));
        }
        let emission = Rgb::new(er, eg, eb) * strength;
        if !emission.is_finite() {
            return Err(ctx.invalid(format!(
                "{what}: emission {:?} × strength {strength} overflows",
                [er, eg, eb]
            )));
        }
        // A zero IOR is glTF's marker for "no refraction"; treat it as air.
        let ior = if ior == 0.0 { 1.0 } else { ior };
        if ior < 1.0 {
            return Err(ctx.invalid(format!("{what} has ior {ior} (must be at least 1)")));
        }
        // Decode the base-colour texture.
        let base_color_texture = match &pbr.base_color_texture {
            Some(info) => {
                if info.tex_coord != 0 {
                    ctx.warnings.push(format!(
                        "{what}: baseColorTexture uses TEXCOORD_{}, only TEXCOORD_0 is loaded",
                        info.tex_coord
                    ));
                }
                let ti = info.index.value();
                let image = ctx
                    .root
                    .textures
                    .get(ti)
                    .map(|t| t.source.value())
                    .ok_or_else(|| ctx.invalid(format!("{what}: texture {ti} does not exist")))?;
                let texture = match image_to_texture.get(&image) {
                    Some(&t) => t,
                    None => {
                        textures.push(decode_image(ctx, image, &what)?);
                        let t = (textures.len() - 1) as u32;
                        image_to_texture.insert(image, t);
                        t
                    }
                };
                Some(TextureRef {
                    texture,
                    texcoord: info.tex_coord,
                })
            }
            None => None,
        };
        materials.push(Material {
            name: m.name.clone().unwrap_or_else(|| format!("material_{mi}")),
            base_color: Rgb::new(r, g, b).map(|c| c.clamp(0.0, 1.0)),
            base_color_texture,
            metallic: pbr.metallic_factor.0.clamp(0.0, 1.0),
            roughness: pbr.roughness_factor.0.clamp(0.0, 1.0),
            transmission: transmission.clamp(0.0, 1.0),
            ior,
            emission,
            double_sided: m.double_sided,
        });
    }
    if uses_volume {
        ctx.warnings
            .push("KHR_materials_volume is ignored: transmission is rendered thin-walled".into());
    }
    Ok((materials, textures))
}

/// Reads and decodes image `index` (PNG or JPEG), converting sRGB texels to linear RGB.
fn decode_image(ctx: &Ctx<'_>, index: usize, user: &str) -> Result<Texture> {
    let image: &json::Image = ctx
        .root
        .images
        .get(index)
        .ok_or_else(|| ctx.invalid(format!("{user}: image {index} does not exist")))?;
    let what = format!(
        "{} (used by {user})",
        label("image", index, image.name.as_deref())
    );
    // Fetch the encoded bytes from a buffer view, a data URI or a file.
    let owned;
    let bytes: &[u8] = match (&image.buffer_view, &image.uri) {
        (Some(view), _) => ctx.buffers.view(view.value())?.0,
        (None, Some(uri)) => {
            owned =
                data::read_uri(ctx.base, uri).map_err(|e| ctx.invalid(format!("{what}: {e}")))?;
            &owned
        }
        (None, None) => return Err(ctx.invalid(format!("{what} has neither uri nor bufferView"))),
    };
    // Decode, then convert sRGB to linear (alpha is ignored).
    let decoded = ::image::load_from_memory(bytes)
        .map_err(|e| ctx.invalid(format!("{what}: cannot decode: {e}")))?;
    let rgb = decoded.to_rgb32f();
    let (width, height) = (rgb.width() as usize, rgb.height() as usize);
    let texels = rgb
        .pixels()
        .map(|p| Rgb::new(p.0[0], p.0[1], p.0[2]).map(|c| srgb_to_linear(c.clamp(0.0, 1.0))))
        .collect();
    if width == 0 || height == 0 {
        return Err(ctx.invalid(format!("{what} is empty")));
    }
    Ok(Texture {
        width,
        height,
        texels,
    })
}
