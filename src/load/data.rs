//! Binary data: buffers (GLB chunk, data URIs, external files), buffer views and accessors.
//!
//! Every byte range is checked against the data it points into before it is read, so a
//! malformed file yields an [`Error::Buffer`] or [`Error::InvalidScene`] and never a panic.
//! Accessors are decoded here rather than with the `gltf` crate's reader, which panics on
//! unexpected component types and silently misreads bad sparse indices.

use std::path::Path;

use gltf::json;
use gltf::json::accessor::{ComponentType, Type};
use gltf::json::validation::Checked;

use super::file_access::{AssetAccess, ReadError};
use super::limits::ByteBudget;
use crate::error::{Error, Result};
use crate::math::{Vec2, Vec3};

/// The loaded buffers of one glTF file, each exactly `byteLength` bytes long, with every
/// buffer view checked to lie inside its buffer.
pub(crate) struct BufferSet<'a> {
    /// The glTF file (for error messages).
    path: &'a Path,
    root: &'a json::Root,
    data: Vec<Vec<u8>>,
    /// What the load may still read and decode.
    budget: &'a ByteBudget,
}

/// Reads the bytes behind `uri`: a base64 `data:` URI, or a file relative to the scene that
/// `access` allows; the bytes are spent from `budget`. Errors are plain messages; the caller
/// adds the context.
pub(crate) fn read_uri(
    access: &AssetAccess,
    budget: &ByteBudget,
    uri: &str,
) -> std::result::Result<Vec<u8>, String> {
    // Decode embedded data.
    if let Some(rest) = uri.strip_prefix("data:") {
        let Some((_, payload)) = rest.split_once(";base64,") else {
            return Err("data URI is not base64-encoded (`;base64,` missing)".into());
        };
        // The decoded size, from above: 3 bytes per 4 characters.
        budget.spend(payload.len() as u64 / 4 * 3 + 3, "a data URI")?;
        return base64_decode(payload).map_err(|e| format!("invalid base64 in data URI: {e}"));
    }
    // Read an external file the rule allows, within what the budget has left.
    let (_, bytes) = access.read(uri, budget.left()).map_err(|e| match e {
        ReadError::Refused(m) => m,
        ReadError::TooLarge { .. } => format!(
            "cannot read `{uri}`: {e} (what is left of LoadLimits::max_decoded_bytes, \
             --max-load-bytes)"
        ),
        other => format!("cannot read `{uri}`: {other}"),
    })?;
    budget.spend(bytes.len() as u64, &format!("`{uri}`"))?;
    Ok(bytes)
}

/// Decodes standard or URL-safe base64; padding is optional, ASCII whitespace ignored.
pub(crate) fn base64_decode(s: &str) -> std::result::Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(s.len() / 4 * 3 + 3);
    let mut acc: u32 = 0;
    let mut bits = 0u32;
    let mut padding = 0usize;
    for (pos, c) in s.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' => {
                padding += 1;
                continue;
            }
            b' ' | b'\t' | b'\r' | b'\n' => continue,
            _ => {
                return Err(format!(
                    "unexpected character {:?} at offset {pos}",
                    c as char
                ));
            }
        };
        if padding > 0 {
            return Err(format!("data after padding at offset {pos}"));
        }
        acc = (acc << 6) | u32::from(v);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    if bits >= 6 {
        return Err("truncated input (a lone trailing character)".into());
    }
    Ok(out)
}

/// Size in bytes of one component.
fn component_size(ct: ComponentType) -> usize {
    match ct {
        ComponentType::I8 | ComponentType::U8 => 1,
        ComponentType::I16 | ComponentType::U16 => 2,
        ComponentType::U32 | ComponentType::F32 => 4,
    }
}

/// The glTF name of an accessor type.
fn type_name(ty: Type) -> &'static str {
    match ty {
        Type::Scalar => "SCALAR",
        Type::Vec2 => "VEC2",
        Type::Vec3 => "VEC3",
        Type::Vec4 => "VEC4",
        Type::Mat2 => "MAT2",
        Type::Mat3 => "MAT3",
        Type::Mat4 => "MAT4",
    }
}

/// Components per element of a non-matrix accessor type.
fn type_components(ty: Type) -> Option<usize> {
    match ty {
        Type::Scalar => Some(1),
        Type::Vec2 => Some(2),
        Type::Vec3 => Some(3),
        Type::Vec4 => Some(4),
        Type::Mat2 | Type::Mat3 | Type::Mat4 => None,
    }
}

/// One component at the start of `b` (little endian), as a number: raw for integers unless
/// `normalized`, in which case mapped to [0, 1] or [−1, 1] as glTF specifies.
fn decode_component(b: &[u8], ct: ComponentType, normalized: bool) -> f64 {
    match ct {
        ComponentType::I8 => {
            let v = f64::from(b[0] as i8);
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        ComponentType::U8 => {
            let v = f64::from(b[0]);
            if normalized { v / 255.0 } else { v }
        }
        ComponentType::I16 => {
            let v = f64::from(i16::from_le_bytes([b[0], b[1]]));
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        ComponentType::U16 => {
            let v = f64::from(u16::from_le_bytes([b[0], b[1]]));
            if normalized { v / 65535.0 } else { v }
        }
        ComponentType::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
        ComponentType::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
    }
}

/// `a + b` in u64, `None` on overflow.
fn add(a: u64, b: u64) -> Option<u64> {
    a.checked_add(b)
}

impl<'a> BufferSet<'a> {
    /// Loads every buffer of `root` (`blob` is the GLB binary chunk) and checks that every
    /// buffer view lies inside its buffer.
    pub(crate) fn load(
        path: &'a Path,
        access: &AssetAccess,
        budget: &'a ByteBudget,
        root: &'a json::Root,
        mut blob: Option<Vec<u8>>,
    ) -> Result<Self> {
        let err = |index: usize, message: String| Error::Buffer {
            path: path.to_path_buf(),
            index,
            message,
        };
        let mut data = Vec::with_capacity(root.buffers.len());
        for (index, buffer) in root.buffers.iter().enumerate() {
            // Fetch the bytes from the GLB chunk, a data URI or a file.
            let mut bytes = match &buffer.uri {
                None if index == 0 => blob.take().ok_or_else(|| {
                    err(index, "no `uri` and no GLB binary chunk to refer to".into())
                })?,
                None => {
                    return Err(err(
                        index,
                        "no `uri` (only buffer 0 may use the GLB chunk)".into(),
                    ));
                }
                Some(uri) => read_uri(access, budget, uri).map_err(|m| err(index, m))?,
            };
            // Check the declared length against the data.
            let length = buffer.byte_length.0;
            if (bytes.len() as u64) < length {
                return Err(err(
                    index,
                    format!(
                        "byteLength is {length} but the data holds only {} bytes",
                        bytes.len()
                    ),
                ));
            }
            bytes.truncate(length as usize);
            data.push(bytes);
        }
        let set = BufferSet {
            path,
            root,
            data,
            budget,
        };
        // Check every buffer view range.
        for (vi, view) in root.buffer_views.iter().enumerate() {
            let bi = view.buffer.value();
            let len = set.data.get(bi).map_or(0, |d| d.len() as u64);
            let start = view.byte_offset.map_or(0, |o| o.0);
            let end = add(start, view.byte_length.0);
            if end.is_none_or(|e| e > len) {
                return Err(err(
                    bi,
                    format!(
                        "bufferView {vi} covers bytes {start}..{} but buffer {bi} has only {len} bytes",
                        end.map_or_else(|| "overflow".to_string(), |e| e.to_string())
                    ),
                ));
            }
        }
        Ok(set)
    }

    fn buffer_err(&self, index: usize, message: String) -> Error {
        Error::Buffer {
            path: self.path.to_path_buf(),
            index,
            message,
        }
    }

    fn invalid(&self, what: String) -> Error {
        Error::InvalidScene {
            path: self.path.to_path_buf(),
            what,
        }
    }

    /// The bytes of buffer view `vi` (already range-checked at load), its buffer index and
    /// its byte stride (`None` when tightly packed).
    pub(crate) fn view(&self, vi: usize) -> Result<(&[u8], usize, Option<usize>)> {
        let view = self
            .root
            .buffer_views
            .get(vi)
            .ok_or_else(|| self.invalid(format!("bufferView {vi} does not exist")))?;
        let bi = view.buffer.value();
        let start = view.byte_offset.map_or(0, |o| o.0) as usize;
        let end = start + view.byte_length.0 as usize;
        let bytes = self
            .data
            .get(bi)
            .and_then(|d| d.get(start..end))
            .ok_or_else(|| self.buffer_err(bi, format!("bufferView {vi} is out of range")))?;
        let stride = view.byte_stride.map(|s| s.0).filter(|&s| s != 0);
        Ok((bytes, bi, stride))
    }

    /// Checks that `count` elements of `elem` bytes, `stride` apart, starting at `offset`,
    /// fit in buffer view `vi`; returns the view bytes.
    fn element_range(
        &self,
        what: &str,
        vi: usize,
        offset: u64,
        count: u64,
        elem: usize,
        stride: usize,
    ) -> Result<&[u8]> {
        let (bytes, bi, _) = self.view(vi)?;
        let end = (count.saturating_sub(1))
            .checked_mul(stride as u64)
            .and_then(|x| add(x, offset))
            .and_then(|x| add(x, elem as u64));
        match end {
            Some(e) if e <= bytes.len() as u64 => Ok(bytes),
            _ => Err(self.buffer_err(
                bi,
                format!(
                    "{what}: {count} elements of {elem} bytes (stride {stride}) from byte {offset} \
                     need {} bytes, but bufferView {vi} has {}",
                    end.map_or_else(|| "more than 2^64".to_string(), |e| e.to_string()),
                    bytes.len()
                ),
            )),
        }
    }

    /// Decodes accessor `ai` into `count × components` numbers converted by `conv`
    /// (sparse substitution applied). `what` names the accessor's use for error messages.
    fn read_numbers<T: Copy + Default>(
        &self,
        ai: usize,
        what: &str,
        conv: fn(f64) -> T,
    ) -> Result<(Vec<T>, usize, ComponentType)> {
        let acc = self
            .root
            .accessors
            .get(ai)
            .ok_or_else(|| self.invalid(format!("{what}: accessor {ai} does not exist")))?;
        let what = format!("accessor {ai} ({what})");
        let (Checked::Valid(ty), Checked::Valid(ct)) = (acc.type_, acc.component_type) else {
            return Err(self.invalid(format!("{what}: invalid type or componentType")));
        };
        let ct = ct.0;
        let n = type_components(ty).ok_or_else(|| {
            self.invalid(format!(
                "{what}: matrix type {} is not readable here",
                type_name(ty)
            ))
        })?;
        let count = acc.count.0;
        if count == 0 {
            return Err(self.invalid(format!("{what}: count is 0 (glTF requires at least 1)")));
        }
        let csize = component_size(ct);
        let elem = csize * n;
        // The decoded numbers are spent before anything is allocated: a sparse accessor
        // without a buffer view has no data to bound its count, and an accessor used by
        // many primitives is decoded for each.
        let decoded = count.saturating_mul((n * std::mem::size_of::<T>()) as u64);
        self.budget
            .spend(decoded, &format!("{what} ({count} elements)"))
            .map_err(|m| self.invalid(m))?;
        // Check the dense base range (absent: zeros, allowed for sparse accessors).
        let dense = match acc.buffer_view {
            Some(vi) => {
                let vi = vi.value();
                let (_, _, stride) = self.view(vi)?;
                let stride = stride.unwrap_or(elem);
                if stride < elem {
                    return Err(self.invalid(format!(
                        "{what}: bufferView {vi} byteStride {stride} is smaller than the \
                         {elem}-byte element"
                    )));
                }
                let offset = acc.byte_offset.map_or(0, |o| o.0);
                let bytes = self.element_range(&what, vi, offset, count, elem, stride)?;
                Some((bytes, offset as usize, stride))
            }
            None if acc.sparse.is_none() => {
                return Err(self.invalid(format!("{what}: neither bufferView nor sparse")));
            }
            None => None,
        };
        // Check the sparse index and value ranges.
        let sparse = match &acc.sparse {
            Some(sparse) => {
                let scount = sparse.count.0;
                if scount == 0 || scount > count {
                    return Err(self.invalid(format!(
                        "{what}: sparse count {scount} must be between 1 and the accessor \
                         count {count}"
                    )));
                }
                let Checked::Valid(ict) = sparse.indices.component_type else {
                    return Err(self.invalid(format!("{what}: invalid sparse index componentType")));
                };
                let ict = ict.0;
                if !matches!(
                    ict,
                    ComponentType::U8 | ComponentType::U16 | ComponentType::U32
                ) {
                    return Err(
                        self.invalid(format!("{what}: sparse indices must be unsigned integers"))
                    );
                }
                let isz = component_size(ict);
                let ioff = sparse.indices.byte_offset.0;
                let ibytes = self.element_range(
                    &format!("{what} sparse indices"),
                    sparse.indices.buffer_view.value(),
                    ioff,
                    scount,
                    isz,
                    isz,
                )?;
                let voff = sparse.values.byte_offset.0;
                let vbytes = self.element_range(
                    &format!("{what} sparse values"),
                    sparse.values.buffer_view.value(),
                    voff,
                    scount,
                    elem,
                    elem,
                )?;
                Some((
                    scount as usize,
                    ict,
                    isz,
                    ibytes,
                    ioff as usize,
                    vbytes,
                    voff as usize,
                ))
            }
            None => None,
        };
        // Decode the base values: every range is now known to fit in real data.
        let mut out = vec![T::default(); count as usize * n];
        if let Some((bytes, offset, stride)) = dense {
            for (i, dst) in out.chunks_exact_mut(n).enumerate() {
                let at = offset + i * stride;
                for (c, d) in dst.iter_mut().enumerate() {
                    *d = conv(decode_component(
                        &bytes[at + c * csize..],
                        ct,
                        acc.normalized,
                    ));
                }
            }
        }
        // Substitute the sparse values.
        if let Some((scount, ict, isz, ibytes, ioff, vbytes, voff)) = sparse {
            let mut previous: Option<u64> = None;
            for k in 0..scount {
                let target = decode_component(&ibytes[ioff + k * isz..], ict, false) as u64;
                if target >= count || previous.is_some_and(|p| target <= p) {
                    return Err(self.invalid(format!(
                        "{what}: sparse index {target} at position {k} is out of range or not \
                         strictly increasing (accessor count {count})"
                    )));
                }
                previous = Some(target);
                let at = voff + k * elem;
                for c in 0..n {
                    out[target as usize * n + c] = conv(decode_component(
                        &vbytes[at + c * csize..],
                        ct,
                        acc.normalized,
                    ));
                }
            }
        }
        Ok((out, n, ct))
    }

    /// Reads a numeric accessor that must have `want` components per element.
    fn read_f32(&self, ai: usize, want: Type, what: &str) -> Result<Vec<f32>> {
        let (values, n, _) = self.read_numbers(ai, what, |v| v as f32)?;
        let expected = type_components(want).unwrap_or(0);
        if n != expected {
            let ty = self.root.accessors.get(ai).map(|a| a.type_);
            let got = match ty {
                Some(Checked::Valid(t)) => type_name(t),
                _ => "?",
            };
            return Err(self.invalid(format!(
                "accessor {ai} ({what}): type {got}, expected {}",
                type_name(want)
            )));
        }
        Ok(values)
    }

    /// Reads a VEC3 accessor (positions, normals, morph displacements).
    pub(crate) fn read_vec3(&self, ai: usize, what: &str) -> Result<Vec<Vec3>> {
        let v = self.read_f32(ai, Type::Vec3, what)?;
        Ok(v.chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect())
    }

    /// Reads a VEC2 accessor (texture coordinates; normalized integers map to [0, 1]).
    pub(crate) fn read_vec2(&self, ai: usize, what: &str) -> Result<Vec<Vec2>> {
        let v = self.read_f32(ai, Type::Vec2, what)?;
        Ok(v.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect())
    }

    /// Reads a SCALAR, VEC2, VEC3 or VEC4 accessor as f32 (normalized integers mapped as
    /// glTF specifies); returns the numbers and the components per element.
    pub(crate) fn read_floats(&self, ai: usize, what: &str) -> Result<(Vec<f32>, usize)> {
        let (values, n, _) = self.read_numbers(ai, what, |v| v as f32)?;
        Ok((values, n))
    }

    /// Reads a SCALAR accessor as f32 (animation key times).
    pub(crate) fn read_scalar(&self, ai: usize, what: &str) -> Result<Vec<f32>> {
        self.read_f32(ai, Type::Scalar, what)
    }

    /// Reads an index accessor: SCALAR of u8, u16 or u32.
    pub(crate) fn read_indices(&self, ai: usize, what: &str) -> Result<Vec<u32>> {
        let (values, n, ct) = self.read_numbers(ai, what, |v| v as u32)?;
        if n != 1
            || !matches!(
                ct,
                ComponentType::U8 | ComponentType::U16 | ComponentType::U32
            )
        {
            return Err(self.invalid(format!(
                "accessor {ai} ({what}): indices must be SCALAR unsigned byte, short or int"
            )));
        }
        Ok(values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference encoder for the round trip.
    fn encode(data: &[u8]) -> String {
        const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        let mut s = String::new();
        for c in data.chunks(3) {
            let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
            let v = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
            for k in 0..4 {
                if k <= c.len() {
                    s.push(A[(v >> (18 - 6 * k) & 63) as usize] as char);
                } else {
                    s.push('=');
                }
            }
        }
        s
    }

    #[test]
    fn base64_round_trip_all_lengths() {
        let data: Vec<u8> = (0..=255u8).collect();
        for len in 0..40 {
            let enc = encode(&data[..len]);
            assert_eq!(base64_decode(&enc).unwrap(), &data[..len], "{enc}");
            assert_eq!(
                base64_decode(enc.trim_end_matches('=')).unwrap(),
                &data[..len]
            );
        }
        assert_eq!(base64_decode("SGVsbG8=").unwrap(), b"Hello");
    }

    #[test]
    fn base64_rejects_garbage() {
        assert!(base64_decode("SGV*bG8=").is_err());
        assert!(base64_decode("SGVsbG8=AA").is_err());
        assert!(base64_decode("A").is_err());
    }

    #[test]
    fn data_uris_spend_the_budget() {
        let dir = tempfile::tempdir().unwrap();
        let access = AssetAccess::new(&dir.path().join("x.gltf"), None).unwrap();
        let budget = ByteBudget::new(1 << 20);
        assert_eq!(
            read_uri(
                &access,
                &budget,
                "data:application/octet-stream;base64,AAEC"
            )
            .unwrap(),
            [0, 1, 2]
        );
        assert!(budget.left() < 1 << 20);
        assert!(read_uri(&access, &budget, "data:,abc").is_err());
        assert!(read_uri(&access, &budget, "http://example.com/a.bin").is_err());
        let small = ByteBudget::new(4);
        let e = read_uri(
            &access,
            &small,
            "data:application/octet-stream;base64,AAECAwQFBgc=",
        )
        .unwrap_err();
        assert!(e.contains("load limit"), "{e}");
    }

    #[test]
    fn normalized_components() {
        assert_eq!(decode_component(&[255], ComponentType::U8, true), 1.0);
        assert_eq!(decode_component(&[0x80], ComponentType::I8, true), -1.0);
        assert_eq!(
            decode_component(&[0xff, 0xff], ComponentType::U16, true),
            1.0
        );
        assert_eq!(
            decode_component(&[0xff, 0xff], ComponentType::U16, false),
            65535.0
        );
        assert_eq!(
            decode_component(&0xdead_beefu32.to_le_bytes(), ComponentType::U32, false),
            f64::from(0xdead_beefu32)
        );
    }
}
