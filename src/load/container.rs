//! The file container: `.gltf` JSON or `.glb` binary, parsed into the glTF JSON tree and
//! validated (indices in range, required extensions supported).

use std::path::Path;

use gltf::json;
use gltf::json::validation::{Error as ValidationError, Validate};

use super::limits::ByteBudget;
use crate::error::{Error, Result};

/// glTF extensions raymap can honour when a file lists them in `extensionsRequired`.
pub const SUPPORTED_REQUIRED_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_transmission",
    "KHR_materials_ior",
    "KHR_materials_emissive_strength",
    // Accepted and ignored: transmission is rendered thin-walled.
    "KHR_materials_volume",
];

/// Extensions raymap reads (or deliberately ignores) when a file merely uses them.
pub(crate) const KNOWN_EXTENSIONS: &[&str] = SUPPORTED_REQUIRED_EXTENSIONS;

/// Most validation problems quoted in one error message.
const MAX_REPORTED: usize = 5;

/// A parsed, validated glTF document and its GLB binary chunk, if any.
pub(crate) struct Document {
    /// The JSON tree; every index in it is in range.
    pub root: json::Root,
    /// The GLB `BIN` chunk.
    pub blob: Option<Vec<u8>>,
}

fn parse_error(path: &Path, message: impl Into<String>) -> Error {
    Error::GltfParse {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads a little-endian u32 at `at`, if the bytes are there.
fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    let b = bytes.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Splits a GLB container into its JSON chunk and optional BIN chunk.
fn split_glb<'b>(path: &Path, bytes: &'b [u8]) -> Result<(&'b [u8], Option<&'b [u8]>)> {
    // Check the 12-byte header.
    let (Some(version), Some(length)) = (u32_at(bytes, 4), u32_at(bytes, 8)) else {
        return Err(parse_error(
            path,
            format!(
                "truncated GLB: {} bytes, the header alone needs 12",
                bytes.len()
            ),
        ));
    };
    if version != 2 {
        return Err(parse_error(
            path,
            format!("GLB version {version} is not supported (expected 2)"),
        ));
    }
    let length = length as usize;
    if length > bytes.len() {
        return Err(parse_error(
            path,
            format!(
                "truncated GLB: the header declares {length} bytes but the file has {}",
                bytes.len()
            ),
        ));
    }
    if length < 12 {
        return Err(parse_error(
            path,
            format!("GLB header declares an impossible length {length}"),
        ));
    }
    // Walk the chunks: JSON first, then the first BIN chunk; others are ignored.
    let body = &bytes[..length];
    let mut at = 12;
    let mut json_chunk = None;
    let mut bin_chunk = None;
    while at < body.len() {
        let (Some(len), Some(kind)) = (u32_at(body, at), u32_at(body, at + 4)) else {
            return Err(parse_error(
                path,
                format!("truncated GLB chunk header at byte {at}"),
            ));
        };
        let start = at + 8;
        let end = start
            .checked_add(len as usize)
            .filter(|&e| e <= body.len())
            .ok_or_else(|| {
                parse_error(
                    path,
                    format!(
                        "truncated GLB: chunk at byte {at} declares {len} bytes, only {} remain",
                        body.len() - start
                    ),
                )
            })?;
        let data = &body[start..end];
        match &kind.to_le_bytes() {
            b"JSON" if json_chunk.is_none() && bin_chunk.is_none() => json_chunk = Some(data),
            b"BIN\0" if json_chunk.is_some() && bin_chunk.is_none() => bin_chunk = Some(data),
            _ if json_chunk.is_none() => {
                return Err(parse_error(
                    path,
                    "GLB: the first chunk is not a JSON chunk",
                ));
            }
            _ => {}
        }
        at = end;
    }
    let json_chunk = json_chunk.ok_or_else(|| parse_error(path, "GLB has no JSON chunk"))?;
    Ok((json_chunk, bin_chunk))
}

/// Parses `bytes` (the content of `path`) and validates it: unsupported required
/// extensions give [`Error::UnsupportedExtension`], anything else malformed
/// [`Error::GltfParse`].
///
/// The parsed document is spent from `budget` before it is built: 256 bytes for every
/// `{` and `[` of the JSON (a parsed glTF object takes about that much, and a few bytes of
/// `{},` would otherwise make a node of 240 bytes) plus twice the JSON's length for the
/// numbers and strings.
pub(crate) fn parse(path: &Path, bytes: &[u8], budget: &ByteBudget) -> Result<Document> {
    if bytes.is_empty() {
        return Err(parse_error(path, "the file is empty"));
    }
    // A .glb that is not one would otherwise be reported as malformed JSON.
    let named_glb = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    if named_glb && !bytes.starts_with(b"glTF") && !bytes.trim_ascii_start().starts_with(b"{") {
        return Err(parse_error(
            path,
            "not a GLB file: it does not start with the GLB magic `glTF`",
        ));
    }
    // Separate the JSON from the binary chunk.
    let (json_bytes, blob) = if bytes.starts_with(b"glTF") {
        let (j, b) = split_glb(path, bytes)?;
        (j, b.map(<[u8]>::to_vec))
    } else {
        (bytes, None)
    };
    // Tolerate a UTF-8 byte-order mark and NUL padding.
    let json_bytes = json_bytes
        .strip_prefix(b"\xEF\xBB\xBF")
        .unwrap_or(json_bytes);
    let end = json_bytes
        .iter()
        .rposition(|&b| b != 0)
        .map_or(0, |i| i + 1);
    let json_bytes = &json_bytes[..end];
    let containers = json_bytes
        .iter()
        .filter(|&&b| b == b'{' || b == b'[')
        .count() as u64;
    budget
        .spend(
            containers * 256 + json_bytes.len() as u64 * 2,
            &format!("the parsed JSON ({containers} objects and arrays)"),
        )
        .map_err(|what| Error::InvalidScene {
            path: path.to_path_buf(),
            what,
        })?;
    let root: json::Root =
        json::deserialize::from_slice(json_bytes).map_err(|e| parse_error(path, e.to_string()))?;
    // Refuse required extensions we cannot honour.
    if let Some(ext) = root
        .extensions_required
        .iter()
        .find(|e| !SUPPORTED_REQUIRED_EXTENSIONS.contains(&e.as_str()))
    {
        return Err(Error::UnsupportedExtension {
            path: path.to_path_buf(),
            extension: ext.clone(),
        });
    }
    validate(path, &root)?;
    Ok(Document { root, blob })
}

/// Runs the `gltf` crate's validation (index ranges, required fields) after the checks its
/// own hooks assume.
fn validate(path: &Path, root: &json::Root) -> Result<()> {
    // glTF 2.x only: a later major version may change what any field means.
    let major = root.asset.version.split('.').next().unwrap_or("");
    if major != "2" {
        return Err(parse_error(
            path,
            format!(
                "asset.version \"{}\": only glTF 2.x is supported",
                root.asset.version
            ),
        ));
    }
    // The crate's primitive hook indexes `accessors[POSITION]` unchecked: check it first.
    for (mi, mesh) in root.meshes.iter().enumerate() {
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            for (semantic, index) in &prim.attributes {
                if index.value() >= root.accessors.len() {
                    let name = match semantic {
                        json::validation::Checked::Valid(s) => s.to_string(),
                        json::validation::Checked::Invalid => "?".into(),
                    };
                    return Err(parse_error(
                        path,
                        format!(
                            "meshes[{mi}].primitives[{pi}].attributes[\"{name}\"]: accessor {} \
                             out of range ({} accessors)",
                            index.value(),
                            root.accessors.len()
                        ),
                    ));
                }
            }
        }
    }
    // Collect every problem except the required extensions we already accepted.
    let mut problems = Vec::new();
    root.validate(root, json::Path::new, &mut |p, e| {
        let p = p();
        if !(e == ValidationError::Unsupported && p.as_str().starts_with("extensionsRequired")) {
            problems.push(format!("{p}: {e}"));
        }
    });
    if problems.is_empty() {
        return Ok(());
    }
    let more = problems.len().saturating_sub(MAX_REPORTED);
    problems.truncate(MAX_REPORTED);
    let mut message = format!("invalid glTF: {}", problems.join("; "));
    if more > 0 {
        message.push_str(&format!(" (and {more} more)"));
    }
    Err(parse_error(path, message))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parses with a budget no test file reaches.
    fn parse(path: &Path, bytes: &[u8]) -> Result<Document> {
        super::parse(path, bytes, &ByteBudget::new(1 << 30))
    }

    #[test]
    fn the_parsed_json_is_spent_first() {
        // A few bytes per object would make a node of hundreds of bytes each.
        let nodes = "{},".repeat(100_000);
        let json = format!(
            r#"{{"asset": {{"version": "2.0"}}, "nodes": [{}{{}}]}}"#,
            nodes
        );
        let small = ByteBudget::new(1 << 20);
        let e = super::parse(Path::new("t.gltf"), json.as_bytes(), &small)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("objects and arrays") && e.contains("--max-load-bytes"),
            "{e}"
        );
        assert!(parse(Path::new("t.gltf"), json.as_bytes()).is_ok());
    }

    const MINIMAL: &str = r#"{"asset":{"version":"2.0"}}"#;

    fn glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
        let pad = |v: &[u8], fill: u8| {
            let mut v = v.to_vec();
            while !v.len().is_multiple_of(4) {
                v.push(fill);
            }
            v
        };
        let j = pad(json, b' ');
        let mut body = Vec::new();
        body.extend((j.len() as u32).to_le_bytes());
        body.extend(b"JSON");
        body.extend(&j);
        if let Some(b) = bin {
            let b = pad(b, 0);
            body.extend((b.len() as u32).to_le_bytes());
            body.extend(b"BIN\0");
            body.extend(&b);
        }
        let mut out = b"glTF".to_vec();
        out.extend(2u32.to_le_bytes());
        out.extend((12 + body.len() as u32).to_le_bytes());
        out.extend(body);
        out
    }

    #[test]
    fn glb_chunks_are_split() {
        let bytes = glb(MINIMAL.as_bytes(), Some(&[1, 2, 3]));
        let doc = parse(Path::new("t.glb"), &bytes).unwrap();
        assert_eq!(doc.blob.as_deref(), Some(&[1u8, 2, 3, 0][..]));
    }

    #[test]
    fn every_truncation_of_a_glb_is_a_clean_error() {
        let bytes = glb(MINIMAL.as_bytes(), Some(&[1, 2, 3, 4]));
        for n in 0..bytes.len() {
            let r = parse(Path::new("t.glb"), &bytes[..n]);
            assert!(matches!(r, Err(Error::GltfParse { .. })), "length {n}");
        }
    }

    #[test]
    fn other_major_versions_are_refused() {
        let json = r#"{"asset":{"version":"3.0"}}"#;
        let e = parse(Path::new("t.gltf"), json.as_bytes())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("only glTF 2.x"), "{e}");
        assert!(
            parse(
                Path::new("t.gltf"),
                r#"{"asset":{"version":"2.1"}}"#.as_bytes()
            )
            .is_ok()
        );
    }

    #[test]
    fn bad_headers() {
        let mut bytes = glb(MINIMAL.as_bytes(), None);
        bytes[4] = 1;
        let e = parse(Path::new("t.glb"), &bytes).err().unwrap().to_string();
        assert!(e.contains("version 1"), "{e}");
        let mut bytes = glb(MINIMAL.as_bytes(), None);
        bytes[8..12].copy_from_slice(&3u32.to_le_bytes());
        assert!(parse(Path::new("t.glb"), &bytes).is_err());
    }

    #[test]
    fn out_of_range_position_accessor_does_not_panic() {
        let json = r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":7}}]}]}"#;
        let e = parse(Path::new("t.gltf"), json.as_bytes()).err().unwrap();
        assert!(matches!(e, Error::GltfParse { .. }));
        assert!(e.to_string().contains("POSITION"), "{e}");
    }

    #[test]
    fn empty_files_and_glbs_without_magic_say_so() {
        let msg = |name: &str, bytes: &[u8]| match parse(Path::new(name), bytes) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{name} parsed"),
        };
        assert!(msg("a.gltf", b"").contains("the file is empty"));
        assert!(msg("a.glb", b"").contains("the file is empty"));
        assert!(msg("a.glb", b"GLTF\x02\0\0\0").contains("GLB magic"));
        // JSON in a file named .glb is still read as JSON.
        assert!(!msg("a.glb", b"{\"asset\": 3}").contains("GLB magic"));
    }

    #[test]
    fn volume_is_accepted_when_required() {
        let json = r#"{"asset":{"version":"2.0"},"extensionsUsed":["KHR_materials_volume"],
            "extensionsRequired":["KHR_materials_volume"]}"#;
        assert!(parse(Path::new("t.gltf"), json.as_bytes()).is_ok());
        let json =
            r#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_draco_mesh_compression"]}"#;
        let e = parse(Path::new("t.gltf"), json.as_bytes()).err().unwrap();
        assert!(
            matches!(e, Error::UnsupportedExtension { ref extension, .. } if extension == "KHR_draco_mesh_compression")
        );
    }

    #[test]
    fn validation_errors_name_the_path() {
        let json = r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[3]}]}"#;
        let e = parse(Path::new("t.gltf"), json.as_bytes())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("scenes[0].nodes[0]"), "{e}");
    }
}
