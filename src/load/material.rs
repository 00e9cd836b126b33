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

/// Bytes a stored texel takes (three f32).
const TEXEL_BYTES: u64 = std::mem::size_of::<Rgb>() as u64;

/// Reads and decodes image `index` (PNG or JPEG), converting sRGB texels to linear RGB.
///
/// The header's size is checked against [`crate::load::LoadLimits::max_texels`] and the
/// stored texels are spent from the load's byte budget before anything is decoded, so a
/// small file that claims a huge image (a decompression bomb) costs nothing.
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
            owned = data::read_uri(ctx.access, ctx.budget, uri)
                .map_err(|e| ctx.invalid(format!("{what}: {e}")))?;
            &owned
        }
        (None, None) => return Err(ctx.invalid(format!("{what} has neither uri nor bufferView"))),
    };
    // Read the header's size and check it before decoding.
    let decode_error = |e: ::image::ImageError| {
        // The decoders' messages may end in a newline; the error is one line.
        ctx.invalid(format!(
            "{what}: cannot decode: {}",
            e.to_string().trim_end()
        ))
    };
    let reader = || {
        ::image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| ctx.invalid(format!("{what}: cannot read: {e}")))
    };
    let (width, height) = reader()?.into_dimensions().map_err(decode_error)?;
    let texels = u64::from(width) * u64::from(height);
    if texels == 0 {
        return Err(ctx.invalid(format!("{what} is empty")));
    }
    if texels > ctx.limits.max_texels {
        return Err(ctx.invalid(format!(
            "{what} is {width} × {height} = {texels} texels, more than the limit of {} \
             (LoadLimits::max_texels, --max-texels)",
            ctx.limits.max_texels
        )));
    }
    ctx.budget
        .spend(
            texels * TEXEL_BYTES,
            &format!("{what} ({width} × {height})"),
        )
        .map_err(|m| ctx.invalid(m))?;
    // Decode, held to the size the header claimed (4 channels of f32 at most).
    let mut limits = ::image::Limits::default();
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    limits.max_alloc = Some(texels * 16 + (1 << 20));
    let mut reader = reader()?;
    reader.limits(limits);
    let decoded = reader.decode().map_err(decode_error)?;
    // Convert sRGB to linear (alpha is ignored). 8-bit images go through a table, without
    // a float copy of the image; the values equal the float path's bit for bit.
    let texels = if decoded.color().bytes_per_pixel() == decoded.color().channel_count() {
        let table = eight_bit_table(decoded.color());
        let rgb = decoded.into_rgb8();
        rgb.pixels()
            .map(|p| {
                Rgb::new(
                    table[p.0[0] as usize],
                    table[p.0[1] as usize],
                    table[p.0[2] as usize],
                )
            })
            .collect()
    } else {
        // 16-bit and float images pass through an f32 copy while they convert.
        ctx.budget
            .spend(texels * TEXEL_BYTES, &format!("{what}: its float copy"))
            .map_err(|m| ctx.invalid(m))?;
        let rgb = decoded.into_rgb32f();
        rgb.pixels()
            .map(|p| Rgb::new(p.0[0], p.0[1], p.0[2]).map(|c| srgb_to_linear(c.clamp(0.0, 1.0))))
            .collect()
    };
    Ok(Texture {
        width: width as usize,
        height: height as usize,
        texels,
    })
}

/// Linear values of the 256 sRGB-encoded 8-bit levels of an image of `color`, computed
/// through the image crate's own float conversion from that layout (grey and colour
/// layouts round differently), so that they equal the float path bit for bit.
fn eight_bit_table(color: ::image::ColorType) -> [f32; 256] {
    use ::image::{DynamicImage, ImageBuffer};
    let ramp = match color {
        ::image::ColorType::L8 => DynamicImage::ImageLuma8(ImageBuffer::from_fn(256, 1, |x, _| {
            ::image::Luma([x as u8])
        })),
        ::image::ColorType::La8 => {
            DynamicImage::ImageLumaA8(ImageBuffer::from_fn(256, 1, |x, _| {
                ::image::LumaA([x as u8, 255])
            }))
        }
        ::image::ColorType::Rgba8 => {
            DynamicImage::ImageRgba8(ImageBuffer::from_fn(256, 1, |x, _| {
                ::image::Rgba([x as u8, x as u8, x as u8, 255])
            }))
        }
        _ => DynamicImage::ImageRgb8(ImageBuffer::from_fn(256, 1, |x, _| {
            ::image::Rgb([x as u8; 3])
        })),
    };
    let float = ramp.into_rgb32f();
    std::array::from_fn(|v| srgb_to_linear(float.get_pixel(v as u32, 0).0[0].clamp(0.0, 1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::image::DynamicImage;

    /// The table used for 8-bit images equals the float conversion for every level, in
    /// every 8-bit layout and channel.
    #[test]
    fn eight_bit_table_matches_the_float_path() {
        let level = |x: u32, c: u32| ((x * 7 + c * 85) % 256) as u8;
        let rgb = ::image::RgbImage::from_fn(256, 1, |x, _| {
            ::image::Rgb([level(x, 0), level(x, 1), level(x, 2)])
        });
        let images = [
            DynamicImage::ImageRgb8(rgb.clone()),
            DynamicImage::ImageRgba8(DynamicImage::ImageRgb8(rgb).to_rgba8()),
            DynamicImage::ImageLuma8(::image::GrayImage::from_fn(256, 1, |x, _| {
                ::image::Luma([x as u8])
            })),
            DynamicImage::ImageLumaA8(::image::GrayAlphaImage::from_fn(256, 1, |x, _| {
                ::image::LumaA([x as u8, 9])
            })),
        ];
        for image in images {
            let table = eight_bit_table(image.color());
            let eight = image.to_rgb8();
            let float = image.to_rgb32f();
            for (a, b) in eight.pixels().zip(float.pixels()) {
                for c in 0..3 {
                    assert_eq!(
                        table[a.0[c] as usize].to_bits(),
                        srgb_to_linear(b.0[c].clamp(0.0, 1.0)).to_bits(),
                        "{:?} level {}",
                        image.color(),
                        a.0[c]
                    );
                }
            }
        }
    }
}
