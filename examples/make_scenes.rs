//! Generates the bundled scenes in `scenes/`.
//!
//! ```text
//! cargo run --release --example make_scenes -- scenes/
//! ```
//!
//! Writes `cornell-box.gltf`, `cornell-glass.gltf`, `cornell-shelves.gltf`,
//! `cornell-plates.gltf`, `furnished-room.gltf`, `open-hall.gltf` (buffers embedded as
//! base64 data URIs) and `large-room.glb` (binary glTF) into the given directory (default
//! `scenes/`).
//! Output is deterministic: the same bytes on every run. Every file is written to a
//! temporary file first and then renamed into place.
//!
//! Conventions (README, Conventions): metres, +Y up, right-handed, cameras look down −Z,
//! front faces wound counter-clockwise seen from the side the normal points to.
//! Uses only serde_json, glam and std.

use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use serde_json::{Value, json};

// ---------------------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------------------

/// An indexed triangle list with per-vertex normals, in object space.
#[derive(Clone, Debug, Default)]
struct Geometry {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    indices: Vec<u32>,
}

impl Geometry {
    fn push_vertex(&mut self, p: DVec3, n: DVec3) -> u32 {
        let n = n.normalize();
        self.positions.push(p.as_vec3().to_array());
        self.normals.push(n.as_vec3().to_array());
        (self.positions.len() - 1) as u32
    }

    /// Appends a planar quad. `corners` are given in cyclic order (either direction); the
    /// winding is chosen so that the front face (counter-clockwise) faces `normal`.
    fn push_quad(&mut self, corners: [DVec3; 4], normal: DVec3) {
        let [a, b, c, d] = corners;
        let geometric = (b - a).cross(c - a);
        let corners = if geometric.dot(normal) >= 0.0 {
            [a, b, c, d]
        } else {
            [a, d, c, b]
        };
        let base = self.positions.len() as u32;
        for p in corners {
            self.push_vertex(p, normal);
        }
        self.indices
            .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }

    /// Checks the invariants every generated mesh must satisfy; panics with `name` otherwise.
    /// `min_dot`: lower bound of the cosine between the geometric (winding) normal and the
    /// mean of the three vertex normals.
    fn validate(&self, name: &str, min_dot: f32) {
        let n = self.positions.len();
        assert_eq!(n, self.normals.len(), "{name}: normal count");
        assert!(
            self.indices.len().is_multiple_of(3),
            "{name}: index count not a multiple of 3"
        );
        assert!(!self.indices.is_empty(), "{name}: empty mesh");
        for (i, nrm) in self.normals.iter().enumerate() {
            let len = glam::Vec3::from_array(*nrm).length();
            assert!(
                (len - 1.0).abs() < 1e-5,
                "{name}: normal {i} has length {len}"
            );
        }
        for p in &self.positions {
            assert!(
                p.iter().all(|c| c.is_finite()),
                "{name}: non-finite position"
            );
        }
        for (t, tri) in self.indices.chunks_exact(3).enumerate() {
            assert!(
                tri.iter().all(|&i| (i as usize) < n),
                "{name}: triangle {t} index out of range"
            );
            let [a, b, c] =
                [0, 1, 2].map(|k| glam::Vec3::from_array(self.positions[tri[k] as usize]));
            let cross = (b - a).cross(c - a);
            let scale = (b - a).length().max((c - a).length()).max((c - b).length());
            assert!(
                cross.length() > 1e-6 * scale * scale && cross.length() > 0.0,
                "{name}: triangle {t} is degenerate"
            );
            let mean: glam::Vec3 = tri
                .iter()
                .map(|&i| glam::Vec3::from_array(self.normals[i as usize]))
                .sum();
            let dot = cross.normalize().dot(mean.normalize());
            assert!(
                dot > min_dot,
                "{name}: triangle {t} winding/normal mismatch (cos {dot})"
            );
        }
    }
}

/// Geodesic icosphere centred at the origin: `subdivisions` times 4-way split of an
/// icosahedron, vertices projected to the sphere, smooth normals. 20·4^s triangles.
fn icosphere(radius: f64, subdivisions: u32) -> Geometry {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut verts: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|v| DVec3::from_array(*v).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        // Lookup only (never iterated), so the HashMap does not affect determinism.
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, verts: &mut Vec<DVec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *midpoint.entry(key).or_insert_with(|| {
                verts.push(((verts[a as usize] + verts[b as usize]) * 0.5).normalize());
                (verts.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut verts);
            let bc = mid(b, c, &mut verts);
            let ca = mid(c, a, &mut verts);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    let mut g = Geometry::default();
    for v in &verts {
        g.push_vertex(*v * radius, *v);
    }
    g.indices = faces.into_iter().flatten().collect();
    g
}

/// Torus around the +Y axis (ring in the XZ plane) with major radius `major` and tube
/// radius `minor`; `nu` segments around the ring, `nv` around the tube; smooth normals.
/// The unit cube [−½, ½]³ with flat faces, counter-clockwise seen from outside (scale it
/// with the node transform).
fn cube() -> Geometry {
    let mut g = Geometry::default();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut n = DVec3::ZERO;
            n[axis] = sign;
            // u × v = n keeps the quad counter-clockwise seen from outside.
            let mut u = DVec3::ZERO;
            u[(axis + 1) % 3] = 1.0;
            let v = n.cross(u);
            let c = 0.5 * n;
            let b = g.positions.len() as u32;
            for (du, dv) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                g.push_vertex(c + du * u + dv * v, n);
            }
            g.indices
                .extend_from_slice(&[b, b + 1, b + 2, b, b + 2, b + 3]);
        }
    }
    g
}

fn torus(major: f64, minor: f64, nu: u32, nv: u32) -> Geometry {
    let mut g = Geometry::default();
    for i in 0..nu {
        let u = 2.0 * PI * i as f64 / nu as f64;
        let (su, cu) = u.sin_cos();
        for j in 0..nv {
            let v = 2.0 * PI * j as f64 / nv as f64;
            let (sv, cv) = v.sin_cos();
            let n = DVec3::new(cv * cu, sv, cv * su);
            let p = DVec3::new(
                (major + minor * cv) * cu,
                minor * sv,
                (major + minor * cv) * su,
            );
            g.push_vertex(p, n);
        }
    }
    let idx = |i: u32, j: u32| (i % nu) * nv + (j % nv);
    for i in 0..nu {
        for j in 0..nv {
            // ∂P/∂v × ∂P/∂u points outwards, hence this order.
            let (a, b, c, d) = (idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j));
            g.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    g
}

/// The axis-aligned box [`min`, `max`] with flat faces, counter-clockwise seen from outside:
/// the unit cube moved and scaled in object space, for a mesh whose node pivot is not the
/// box centre (a door turning about its hinge).
fn cuboid(min: DVec3, max: DVec3) -> Geometry {
    let mut g = cube();
    let (size, centre) = (max - min, (min + max) * 0.5);
    for p in &mut g.positions {
        let q = DVec3::from_array(p.map(f64::from)) * size + centre;
        *p = q.as_vec3().to_array();
    }
    g
}

/// Horizontal grid at height `y` facing +Y over [x0,x1]×[z0,z1] with `nx`×`nz` quads, split
/// into two index lists as a checkerboard of `cell`×`cell` quads (shared vertices).
fn checker_grid(
    (x0, x1): (f64, f64),
    (z0, z1): (f64, f64),
    y: f64,
    (nx, nz): (u32, u32),
    cell: u32,
) -> (Geometry, Vec<u32>, Vec<u32>) {
    let mut g = Geometry::default();
    for i in 0..=nx {
        let x = x0 + (x1 - x0) * i as f64 / nx as f64;
        for j in 0..=nz {
            let z = z0 + (z1 - z0) * j as f64 / nz as f64;
            g.push_vertex(DVec3::new(x, y, z), DVec3::Y);
        }
    }
    let v = |i: u32, j: u32| i * (nz + 1) + j;
    let (mut light, mut dark) = (Vec::new(), Vec::new());
    for i in 0..nx {
        for j in 0..nz {
            let tris = [
                v(i, j),
                v(i, j + 1),
                v(i + 1, j + 1),
                v(i, j),
                v(i + 1, j + 1),
                v(i + 1, j),
            ];
            if (i / cell + j / cell).is_multiple_of(2) {
                light.extend_from_slice(&tris);
            } else {
                dark.extend_from_slice(&tris);
            }
        }
    }
    g.indices = light.iter().chain(dark.iter()).copied().collect();
    (g, light, dark)
}

// ---------------------------------------------------------------------------------------
// glTF document builder
// ---------------------------------------------------------------------------------------

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;

#[derive(Clone, Copy, PartialEq, Eq)]
enum IndexType {
    /// u16 when every index fits, u32 otherwise.
    Smallest,
    U32,
}

/// Accessors of one uploaded vertex set.
#[derive(Clone, Copy)]
struct Vertices {
    position: usize,
    normal: usize,
    count: usize,
}

/// One primitive: vertices, index accessor, triangle count.
#[derive(Clone, Copy)]
struct Prim {
    vertices: Vertices,
    indices: usize,
    triangles: usize,
}

#[derive(Default)]
struct Doc {
    bin: Vec<u8>,
    buffer_views: Vec<Value>,
    accessors: Vec<Value>,
    materials: Vec<Value>,
    meshes: Vec<Value>,
    mesh_triangles: Vec<usize>,
    nodes: Vec<Value>,
    node_children: Vec<Vec<usize>>,
    node_mesh: Vec<Option<usize>>,
    cameras: Vec<Value>,
}

fn f32_json(v: f32) -> Value {
    json!(v as f64)
}

impl Doc {
    fn push_view(&mut self, bytes: &[u8], target: u32) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.buffer_views.push(json!({
            "buffer": 0,
            "byteOffset": offset,
            "byteLength": bytes.len(),
            "target": target,
        }));
        self.buffer_views.len() - 1
    }

    fn push_vec3(&mut self, data: &[[f32; 3]], with_bounds: bool) -> usize {
        let bytes: Vec<u8> = data
            .iter()
            .flatten()
            .flat_map(|c| c.to_le_bytes())
            .collect();
        let view = self.push_view(&bytes, ARRAY_BUFFER);
        let mut acc = json!({
            "bufferView": view,
            "componentType": FLOAT,
            "count": data.len(),
            "type": "VEC3",
        });
        if with_bounds {
            let mut min = [f32::INFINITY; 3];
            let mut max = [f32::NEG_INFINITY; 3];
            for p in data {
                for k in 0..3 {
                    min[k] = min[k].min(p[k]);
                    max[k] = max[k].max(p[k]);
                }
            }
            acc["min"] = Value::Array(min.iter().map(|&v| f32_json(v)).collect());
            acc["max"] = Value::Array(max.iter().map(|&v| f32_json(v)).collect());
        }
        self.accessors.push(acc);
        self.accessors.len() - 1
    }

    fn push_vertices(&mut self, g: &Geometry) -> Vertices {
        let position = self.push_vec3(&g.positions, true);
        let normal = self.push_vec3(&g.normals, false);
        Vertices {
            position,
            normal,
            count: g.positions.len(),
        }
    }

    fn push_indices(&mut self, vertices: Vertices, indices: &[u32], kind: IndexType) -> Prim {
        assert!(indices.len().is_multiple_of(3) && !indices.is_empty());
        assert!(indices.iter().all(|&i| (i as usize) < vertices.count));
        let max = indices.iter().copied().max().unwrap_or(0);
        let use_u16 = kind == IndexType::Smallest && max < u16::MAX as u32;
        let (bytes, component): (Vec<u8>, u32) = if use_u16 {
            (
                indices
                    .iter()
                    .flat_map(|&i| (i as u16).to_le_bytes())
                    .collect(),
                UNSIGNED_SHORT,
            )
        } else {
            (
                indices.iter().flat_map(|&i| i.to_le_bytes()).collect(),
                UNSIGNED_INT,
            )
        };
        let view = self.push_view(&bytes, ELEMENT_ARRAY_BUFFER);
        self.accessors.push(json!({
            "bufferView": view,
            "componentType": component,
            "count": indices.len(),
            "type": "SCALAR",
        }));
        Prim {
            vertices,
            indices: self.accessors.len() - 1,
            triangles: indices.len() / 3,
        }
    }

    /// Uploads a validated geometry as a single primitive.
    fn push_geometry(&mut self, name: &str, g: &Geometry, kind: IndexType, min_dot: f32) -> Prim {
        g.validate(name, min_dot);
        let v = self.push_vertices(g);
        self.push_indices(v, &g.indices, kind)
    }

    fn material(&mut self, m: Value) -> usize {
        self.materials.push(m);
        self.materials.len() - 1
    }

    fn mesh(&mut self, name: &str, prims: &[(Prim, usize)]) -> usize {
        let primitives: Vec<Value> = prims
            .iter()
            .map(|(p, material)| {
                json!({
                    "attributes": { "POSITION": p.vertices.position, "NORMAL": p.vertices.normal },
                    "indices": p.indices,
                    "material": material,
                    "mode": 4,
                })
            })
            .collect();
        self.meshes
            .push(json!({ "name": name, "primitives": primitives }));
        self.mesh_triangles
            .push(prims.iter().map(|(p, _)| p.triangles).sum());
        self.meshes.len() - 1
    }

    fn node(&mut self, node: Value) -> usize {
        assert!(node["name"].is_string(), "every node must be named");
        let mesh = node["mesh"].as_u64().map(|m| m as usize);
        self.nodes.push(node);
        self.node_children.push(Vec::new());
        self.node_mesh.push(mesh);
        self.nodes.len() - 1
    }

    fn mesh_node(&mut self, name: &str, mesh: usize, trs: Trs) -> usize {
        let mut n = json!({ "name": name, "mesh": mesh });
        trs.write(&mut n);
        self.node(n)
    }

    fn add_child(&mut self, parent: usize, child: usize) {
        self.node_children[parent].push(child);
        self.nodes[parent]["children"] = json!(self.node_children[parent]);
    }

    fn camera(&mut self, name: &str, yfov: f64, aspect: f64, trs: Trs) -> usize {
        self.cameras.push(json!({
            "name": name,
            "type": "perspective",
            "perspective": { "yfov": yfov, "aspectRatio": aspect, "znear": 0.01, "zfar": 100.0 },
        }));
        let mut n = json!({ "name": name, "camera": self.cameras.len() - 1 });
        trs.write(&mut n);
        self.node(n)
    }

    /// Triangles in the scene, counting every instance (walks the node hierarchy).
    fn scene_triangles(&self, roots: &[usize]) -> usize {
        let mut stack = roots.to_vec();
        let mut total = 0;
        while let Some(n) = stack.pop() {
            if let Some(m) = self.node_mesh[n] {
                total += self.mesh_triangles[m];
            }
            stack.extend_from_slice(&self.node_children[n]);
        }
        total
    }

    /// Builds the glTF JSON. `uri`: the buffer's data URI (None for GLB).
    fn json(
        &self,
        scene_name: &str,
        roots: &[usize],
        extensions: &[&str],
        uri: Option<String>,
    ) -> Value {
        let mut buffer = json!({ "byteLength": self.bin.len() });
        if let Some(uri) = uri {
            buffer["uri"] = json!(uri);
        }
        let mut doc = json!({
            "asset": { "version": "2.0", "generator": "raymap examples/make_scenes.rs" },
            "scene": 0,
            "scenes": [ { "name": scene_name, "nodes": roots } ],
            "nodes": self.nodes,
            "meshes": self.meshes,
            "materials": self.materials,
            "cameras": self.cameras,
            "accessors": self.accessors,
            "bufferViews": self.buffer_views,
            "buffers": [ buffer ],
        });
        if !extensions.is_empty() {
            doc["extensionsUsed"] = json!(extensions);
        }
        doc
    }
}

/// Node transform (translation, rotation, scale); identity parts are omitted.
#[derive(Clone, Copy)]
struct Trs {
    t: DVec3,
    r: DQuat,
    s: DVec3,
}

impl Trs {
    fn at(t: [f64; 3]) -> Self {
        Trs {
            t: DVec3::from_array(t),
            r: DQuat::IDENTITY,
            s: DVec3::ONE,
        }
    }
    fn rot(mut self, r: DQuat) -> Self {
        self.r = r;
        self
    }
    fn scale(mut self, s: f64) -> Self {
        self.s = DVec3::splat(s);
        self
    }
    fn scale3(mut self, s: [f64; 3]) -> Self {
        self.s = DVec3::from_array(s);
        self
    }
    fn write(&self, node: &mut Value) {
        if self.t != DVec3::ZERO {
            node["translation"] = json!(self.t.to_array());
        }
        if self.r != DQuat::IDENTITY {
            let r = self.r.normalize();
            node["rotation"] = json!([r.x, r.y, r.z, r.w]);
        }
        if self.s != DVec3::ONE {
            node["scale"] = json!(self.s.to_array());
        }
    }
}

fn diffuse(name: &str, rgb: [f64; 3]) -> Value {
    json!({
        "name": name,
        "doubleSided": true,
        "pbrMetallicRoughness": {
            "baseColorFactor": [rgb[0], rgb[1], rgb[2], 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
    })
}

fn emissive(name: &str, rgb: [f64; 3], strength: f64) -> Value {
    json!({
        "name": name,
        "doubleSided": false,
        "pbrMetallicRoughness": {
            "baseColorFactor": [0.0, 0.0, 0.0, 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
        "emissiveFactor": rgb,
        "extensions": { "KHR_materials_emissive_strength": { "emissiveStrength": strength } },
    })
}

/// Smooth dielectric (KHR_materials_transmission + KHR_materials_ior). Single-sided: the
/// mesh is closed and its orientation tells inside from outside.
fn glass(name: &str) -> Value {
    json!({
        "name": name,
        "doubleSided": false,
        "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 0.0,
        },
        "extensions": {
            "KHR_materials_transmission": { "transmissionFactor": 1.0 },
            "KHR_materials_ior": { "ior": 1.5 },
        },
    })
}

/// Perfect mirror tinted by baseColor.
fn mirror(name: &str) -> Value {
    json!({
        "name": name,
        "doubleSided": true,
        "pbrMetallicRoughness": {
            "baseColorFactor": [0.95, 0.95, 0.95, 1.0],
            "metallicFactor": 1.0,
            "roughnessFactor": 0.0,
        },
    })
}

// ---------------------------------------------------------------------------------------
// Output
// ---------------------------------------------------------------------------------------

fn base64(data: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

fn glb(json_text: &str, bin: &[u8]) -> Vec<u8> {
    let mut json_chunk = json_text.as_bytes().to_vec();
    while !json_chunk.len().is_multiple_of(4) {
        json_chunk.push(b' ');
    }
    let mut bin_chunk = bin.to_vec();
    while !bin_chunk.len().is_multiple_of(4) {
        bin_chunk.push(0);
    }
    let total = 12 + 8 + json_chunk.len() + 8 + bin_chunk.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_chunk.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&json_chunk);
    out.extend_from_slice(&(bin_chunk.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&bin_chunk);
    out
}

fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

struct Built {
    doc: Doc,
    name: &'static str,
    roots: Vec<usize>,
    extensions: Vec<&'static str>,
}

fn write_gltf(dir: &Path, file: &str, b: &Built) -> std::io::Result<usize> {
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64(&b.doc.bin)
    );
    let doc = b.doc.json(b.name, &b.roots, &b.extensions, Some(uri));
    let mut text = serde_json::to_string_pretty(&doc).map_err(std::io::Error::other)?;
    text.push('\n');
    write_atomic(&dir.join(file), text.as_bytes())?;
    Ok(text.len())
}

fn write_glb(dir: &Path, file: &str, b: &Built) -> std::io::Result<usize> {
    let doc = b.doc.json(b.name, &b.roots, &b.extensions, None);
    let text = serde_json::to_string(&doc).map_err(std::io::Error::other)?;
    let bytes = glb(&text, &b.doc.bin);
    write_atomic(&dir.join(file), &bytes)?;
    Ok(bytes.len())
}

// ---------------------------------------------------------------------------------------
// Scenes
// ---------------------------------------------------------------------------------------

/// The reference Cornell box (/work/shared/reference/cornell_box/scene.gltf), copied
/// value for value: vertex positions and normals (f32), quads as [0,1,2, 0,2,3].
mod cornell {
    pub type Quads = &'static [[[f32; 3]; 4]];
    pub struct Part {
        pub name: &'static str,
        /// Index into MATERIAL_NAMES order: green, light, red, white.
        pub material: usize,
        pub positions: Quads,
        pub normals: Quads,
    }

    const UP: [[f32; 3]; 4] = [[0.0, 1.0, 0.0]; 4];
    const UP_NEG0: [[f32; 3]; 4] = [[-0.0, 1.0, -0.0]; 4];
    const DOWN: [[f32; 3]; 4] = [[0.0, -1.0, 0.0]; 4];
    const DOWN_NEG0: [[f32; 3]; 4] = [[-0.0, -1.0, -0.0]; 4];

    pub const GREEN: usize = 0;
    pub const LIGHT: usize = 1;
    pub const RED: usize = 2;
    pub const WHITE: usize = 3;

    pub const BOX: &[Part] = &[
        Part {
            name: "floor",
            material: WHITE,
            positions: &[[
                [-0.278, 0.0, 0.0],
                [0.278, 0.0, 0.0],
                [0.278, 0.0, -0.5592],
                [-0.278, 0.0, -0.5592],
            ]],
            normals: &[UP_NEG0],
        },
        Part {
            name: "ceiling",
            material: WHITE,
            positions: &[
                [
                    [-0.278, 0.5488, -0.227],
                    [0.278, 0.5488, -0.227],
                    [0.278, 0.5488, 0.0],
                    [-0.278, 0.5488, 0.0],
                ],
                [
                    [-0.278, 0.5488, -0.5592],
                    [0.278, 0.5488, -0.5592],
                    [0.278, 0.5488, -0.332],
                    [-0.278, 0.5488, -0.332],
                ],
                [
                    [-0.278, 0.5488, -0.332],
                    [-0.065, 0.5488, -0.332],
                    [-0.065, 0.5488, -0.227],
                    [-0.278, 0.5488, -0.227],
                ],
                [
                    [0.065, 0.5488, -0.332],
                    [0.278, 0.5488, -0.332],
                    [0.278, 0.5488, -0.227],
                    [0.065, 0.5488, -0.227],
                ],
            ],
            normals: &[DOWN, DOWN, DOWN, DOWN],
        },
        Part {
            name: "back_wall",
            material: WHITE,
            positions: &[[
                [-0.278, 0.0, -0.5592],
                [0.278, 0.0, -0.5592],
                [0.278, 0.5488, -0.5592],
                [-0.278, 0.5488, -0.5592],
            ]],
            normals: &[[[0.0, 0.0, 1.0]; 4]],
        },
        Part {
            name: "left_wall_red",
            material: RED,
            positions: &[[
                [-0.278, 0.5488, -0.5592],
                [-0.278, 0.5488, 0.0],
                [-0.278, 0.0, 0.0],
                [-0.278, 0.0, -0.5592],
            ]],
            normals: &[[[1.0, -0.0, -0.0]; 4]],
        },
        Part {
            name: "right_wall_green",
            material: GREEN,
            positions: &[[
                [0.278, 0.0, -0.5592],
                [0.278, 0.0, 0.0],
                [0.278, 0.5488, 0.0],
                [0.278, 0.5488, -0.5592],
            ]],
            normals: &[[[-1.0, 0.0, 0.0]; 4]],
        },
        Part {
            name: "ceiling_light",
            material: LIGHT,
            positions: &[[
                [-0.065, 0.5487, -0.332],
                [0.065, 0.5487, -0.332],
                [0.065, 0.5487, -0.227],
                [-0.065, 0.5487, -0.227],
            ]],
            normals: &[DOWN],
        },
    ];

    pub const BLOCKS: &[Part] = &[
        Part {
            name: "short_block",
            material: WHITE,
            positions: &[
                [
                    [0.148, 0.165, -0.065],
                    [0.196, 0.165, -0.225],
                    [0.038, 0.165, -0.272],
                    [-0.012, 0.165, -0.114],
                ],
                [
                    [-0.012, -0.0005, -0.114],
                    [0.038, -0.0005, -0.272],
                    [0.196, -0.0005, -0.225],
                    [0.148, -0.0005, -0.065],
                ],
                [
                    [0.148, -0.0005, -0.065],
                    [0.196, -0.0005, -0.225],
                    [0.196, 0.165, -0.225],
                    [0.148, 0.165, -0.065],
                ],
                [
                    [0.196, -0.0005, -0.225],
                    [0.038, -0.0005, -0.272],
                    [0.038, 0.165, -0.272],
                    [0.196, 0.165, -0.225],
                ],
                [
                    [0.038, -0.0005, -0.272],
                    [-0.012, -0.0005, -0.114],
                    [-0.012, 0.165, -0.114],
                    [0.038, 0.165, -0.272],
                ],
                [
                    [-0.012, -0.0005, -0.114],
                    [0.148, -0.0005, -0.065],
                    [0.148, 0.165, -0.065],
                    [-0.012, 0.165, -0.114],
                ],
            ],
            normals: &[
                UP,
                DOWN_NEG0,
                [[0.95782626, -0.0, 0.28734788]; 4],
                [[0.2851209, 0.0, -0.95849156]; 4],
                [[-0.9534001, 0.0, -0.30170888]; 4],
                [[-0.2928258, 0.0, 0.9561658]; 4],
            ],
        },
        Part {
            name: "tall_block",
            material: WHITE,
            positions: &[
                [
                    [-0.145, 0.33, -0.247],
                    [0.013, 0.33, -0.296],
                    [-0.036, 0.33, -0.456],
                    [-0.194, 0.33, -0.406],
                ],
                [
                    [-0.194, -0.0005, -0.406],
                    [-0.036, -0.0005, -0.456],
                    [0.013, -0.0005, -0.296],
                    [-0.145, -0.0005, -0.247],
                ],
                [
                    [-0.145, -0.0005, -0.247],
                    [0.013, -0.0005, -0.296],
                    [0.013, 0.33, -0.296],
                    [-0.145, 0.33, -0.247],
                ],
                [
                    [0.013, -0.0005, -0.296],
                    [-0.036, -0.0005, -0.456],
                    [-0.036, 0.33, -0.456],
                    [0.013, 0.33, -0.296],
                ],
                [
                    [-0.036, -0.0005, -0.456],
                    [-0.194, -0.0005, -0.406],
                    [-0.194, 0.33, -0.406],
                    [-0.036, 0.33, -0.456],
                ],
                [
                    [-0.194, -0.0005, -0.406],
                    [-0.145, -0.0005, -0.247],
                    [-0.145, 0.33, -0.247],
                    [-0.194, 0.33, -0.406],
                ],
            ],
            normals: &[
                UP,
                DOWN_NEG0,
                [[0.29620907, -0.0, 0.9551231]; 4],
                [[0.9561658, 0.0, -0.2928258]; 4],
                [[-0.30170888, 0.0, -0.9534001]; 4],
                [[-0.95564896, 0.0, 0.29450816]; 4],
            ],
        },
    ];

    pub fn geometry(part: &Part) -> super::Geometry {
        let mut g = super::Geometry::default();
        for (q, (ps, ns)) in part.positions.iter().zip(part.normals).enumerate() {
            g.positions.extend_from_slice(ps);
            g.normals.extend_from_slice(ns);
            let b = 4 * q as u32;
            g.indices
                .extend_from_slice(&[b, b + 1, b + 2, b, b + 2, b + 3]);
        }
        g
    }

    /// Camera of the reference: at (0, 0.273, 0.8), identity rotation, square aspect.
    pub const CAMERA_T: [f64; 3] = [0.0, 0.273, 0.8];
    pub const CAMERA_YFOV: f64 = 0.6860478808414068;
}

/// Box materials in the reference order (green, light, red, white), then the box parts.
fn cornell_shell(doc: &mut Doc, with_blocks: bool) -> Vec<usize> {
    let green = doc.material(diffuse("green", [0.105421, 0.37798, 0.076425]));
    let light = doc.material(emissive(
        "light",
        [1.0, 0.7058823529411765, 0.23529411764705882],
        17.0,
    ));
    let red = doc.material(diffuse("red", [0.570068, 0.0430135, 0.0443706]));
    let white = doc.material(diffuse("white", [0.885809, 0.698859, 0.666422]));
    let mats = [green, light, red, white];
    let parts = cornell::BOX
        .iter()
        .chain(if with_blocks { cornell::BLOCKS } else { &[] });
    let mut roots = Vec::new();
    for part in parts {
        let g = cornell::geometry(part);
        // The reference blocks' faces are not exactly planar: allow some tolerance.
        let prim = doc.push_geometry(part.name, &g, IndexType::U32, 0.99);
        let mesh = doc.mesh(part.name, &[(prim, mats[part.material])]);
        roots.push(doc.node(json!({ "name": part.name, "mesh": mesh })));
    }
    roots
}

fn cornell_camera(doc: &mut Doc) -> usize {
    let trs = Trs::at(cornell::CAMERA_T);
    let cam = doc.camera("camera", cornell::CAMERA_YFOV, 1.0, trs);
    // The reference spells out the identity rotation; keep it.
    doc.nodes[cam]["rotation"] = json!([0.0, 0.0, 0.0, 1.0]);
    cam
}

fn cornell_box() -> Built {
    let mut doc = Doc::default();
    let mut roots = cornell_shell(&mut doc, true);
    roots.push(cornell_camera(&mut doc));
    Built {
        doc,
        name: "cornell_box",
        roots,
        extensions: vec!["KHR_materials_emissive_strength"],
    }
}

fn cornell_glass() -> Built {
    let mut doc = Doc::default();
    let mut roots = cornell_shell(&mut doc, false);
    let glass_mat = doc.material(glass("glass"));
    let mirror_mat = doc.material(mirror("mirror"));

    // One sphere vertex set shared by both meshes (different materials).
    const RADIUS: f64 = 0.09;
    let sphere = icosphere(RADIUS, 4);
    let prim = doc.push_geometry("sphere", &sphere, IndexType::Smallest, 0.99);
    // The icosphere has a vertex at its south pole: centre at y = radius rests it on the floor.
    let bottom = sphere
        .positions
        .iter()
        .map(|p| p[1])
        .fold(f32::INFINITY, f32::min) as f64;
    let glass_mesh = doc.mesh("glass_sphere", &[(prim, glass_mat)]);
    let mirror_mesh = doc.mesh("mirror_sphere", &[(prim, mirror_mat)]);
    // Mirror sphere back left, glass sphere front right (as in Jensen's caustic box); both
    // within reach of the light's cone so the glass throws a caustic onto the floor.
    roots.push(doc.mesh_node(
        "mirror_sphere",
        mirror_mesh,
        Trs::at([-0.12, -bottom, -0.36]),
    ));
    roots.push(doc.mesh_node("glass_sphere", glass_mesh, Trs::at([0.11, -bottom, -0.19])));
    roots.push(cornell_camera(&mut doc));
    Built {
        doc,
        name: "cornell_glass",
        roots,
        extensions: vec![
            "KHR_materials_emissive_strength",
            "KHR_materials_ior",
            "KHR_materials_transmission",
        ],
    }
}

/// The Cornell box without its blocks, with `nodes` (name, transform) instancing one unit
/// cube mesh of a diffuse 0.8 grey material `material`.
fn cornell_with_cubes(name: &'static str, material: &str, nodes: Vec<(&str, Trs)>) -> Built {
    let mut doc = Doc::default();
    let mut roots = cornell_shell(&mut doc, false);
    let white = doc.material(diffuse(material, [0.8, 0.8, 0.8]));
    let prim = doc.push_geometry("cube", &cube(), IndexType::Smallest, 0.99);
    let mesh = doc.mesh("cube", &[(prim, white)]);
    for (node, trs) in nodes {
        roots.push(doc.mesh_node(node, mesh, trs));
    }
    roots.push(cornell_camera(&mut doc));
    Built {
        doc,
        name,
        roots,
        extensions: vec!["KHR_materials_emissive_strength"],
    }
}

/// The Cornell box without its blocks, with two thin floating shelves and a floating cube:
/// surfaces that end in mid-air, whose convex edges have nothing beyond them.
fn cornell_shelves() -> Built {
    let nodes = [
        ("low_shelf", [-0.07, 0.09, -0.28], [0.26, 0.012, 0.20]),
        ("high_shelf", [0.10, 0.43, -0.25], [0.18, 0.012, 0.14]),
        ("floating_cube", [0.12, 0.16, -0.18], [0.09, 0.09, 0.09]),
    ];
    cornell_with_cubes(
        "cornell_shelves",
        "shelf_white",
        nodes
            .into_iter()
            .map(|(n, t, s)| (n, Trs::at(t).scale3(s)))
            .collect(),
    )
}

/// The Cornell box without its blocks, with two 2 mm plates floating in it: a panel facing
/// the camera and a plate tilted towards it. Their faces end in edges with nothing beyond
/// them, and the plates are too thin for their side faces to fill a gather region that
/// hangs over an edge.
fn cornell_plates() -> Built {
    cornell_with_cubes(
        "cornell_plates",
        "plate_white",
        vec![
            (
                "panel",
                Trs::at([-0.08, 0.30, -0.32]).scale3([0.20, 0.16, 0.002]),
            ),
            // Tilted 35° about x so that its top faces both the light and the camera.
            (
                "tilted_plate",
                Trs::at([0.10, 0.12, -0.22])
                    .rot(DQuat::from_rotation_x(35f64.to_radians()))
                    .scale3([0.20, 0.002, 0.16]),
            ),
        ],
    )
}

fn large_room() -> Built {
    let mut doc = Doc::default();
    let mut roots = Vec::new();

    // Room: x ∈ [−3, 3], y ∈ [0, 3], z ∈ [−7, 0]; open front (+Z) towards the camera. The
    // floor extends to z = 1 so that the bottom of the image sees floor, not background.
    const X: f64 = 3.0;
    const H: f64 = 3.0;
    const ZB: f64 = -7.0;
    const ZF: f64 = 0.0;

    let floor_light = doc.material(diffuse("floor_light", [0.75, 0.74, 0.70]));
    let floor_dark = doc.material(diffuse("floor_dark", [0.22, 0.22, 0.24]));
    let white = doc.material(diffuse("wall_white", [0.80, 0.80, 0.78]));
    let left = doc.material(diffuse("wall_red", [0.65, 0.22, 0.18]));
    let right = doc.material(diffuse("wall_blue", [0.22, 0.40, 0.65]));
    let light = doc.material(emissive("ceiling_light", [1.0, 0.9, 0.75], 10.0));
    let glass_mat = doc.material(glass("glass"));
    let mirror_mat = doc.material(mirror("mirror"));
    let clay = doc.material(diffuse("clay", [0.80, 0.50, 0.28]));
    let teal = doc.material(diffuse("teal", [0.15, 0.55, 0.55]));
    let red = doc.material(diffuse("torus_red", [0.75, 0.12, 0.10]));
    let blue = doc.material(diffuse("torus_blue", [0.12, 0.25, 0.75]));
    let gold = doc.material(diffuse("torus_gold", [0.85, 0.62, 0.15]));
    let smalls = [
        doc.material(diffuse("small_red", [0.8, 0.15, 0.15])),
        doc.material(diffuse("small_green", [0.2, 0.7, 0.2])),
        doc.material(diffuse("small_blue", [0.2, 0.3, 0.8])),
        doc.material(diffuse("small_white", [0.9, 0.9, 0.9])),
    ];
    let crossing_mat = doc.material(diffuse("crossing", [0.9, 0.35, 0.65]));

    // Tessellated checkerboard floor: 0.1 m quads, 0.5 m checks; two primitives sharing
    // one vertex set.
    let (floor, light_idx, dark_idx) = checker_grid((-X, X), (ZB, 1.0), 0.0, (60, 80), 5);
    floor.validate("floor", 0.999);
    let fv = doc.push_vertices(&floor);
    let p_light = doc.push_indices(fv, &light_idx, IndexType::Smallest);
    let p_dark = doc.push_indices(fv, &dark_idx, IndexType::Smallest);
    let floor_mesh = doc.mesh("floor", &[(p_light, floor_light), (p_dark, floor_dark)]);
    roots.push(doc.node(json!({ "name": "floor", "mesh": floor_mesh })));

    let v = DVec3::new;
    let quads: [(&str, [DVec3; 4], DVec3, usize); 5] = [
        (
            "ceiling",
            [v(-X, H, ZB), v(X, H, ZB), v(X, H, ZF), v(-X, H, ZF)],
            DVec3::NEG_Y,
            white,
        ),
        (
            "back_wall",
            [v(-X, 0.0, ZB), v(X, 0.0, ZB), v(X, H, ZB), v(-X, H, ZB)],
            DVec3::Z,
            white,
        ),
        (
            "left_wall",
            [v(-X, 0.0, ZB), v(-X, 0.0, ZF), v(-X, H, ZF), v(-X, H, ZB)],
            DVec3::X,
            left,
        ),
        (
            "right_wall",
            [v(X, 0.0, ZB), v(X, 0.0, ZF), v(X, H, ZF), v(X, H, ZB)],
            DVec3::NEG_X,
            right,
        ),
        // 1.6 m × 1.0 m panel 1 cm below the ceiling, emitting downwards.
        (
            "ceiling_light",
            [
                v(-0.8, H - 0.01, -4.0),
                v(0.8, H - 0.01, -4.0),
                v(0.8, H - 0.01, -3.0),
                v(-0.8, H - 0.01, -3.0),
            ],
            DVec3::NEG_Y,
            light,
        ),
    ];
    for (name, corners, normal, material) in quads {
        let mut g = Geometry::default();
        g.push_quad(corners, normal);
        let prim = doc.push_geometry(name, &g, IndexType::Smallest, 0.999);
        let mesh = doc.mesh(name, &[(prim, material)]);
        roots.push(doc.node(json!({ "name": name, "mesh": mesh })));
    }

    // Unit icosphere, subdivision 5 (20480 triangles), shared by four meshes; each big
    // sphere node scales it to its radius. Sphere centre at y = r rests it on the floor
    // (the icosphere has a vertex at each pole).
    let big = doc.push_geometry("big_sphere", &icosphere(1.0, 5), IndexType::Smallest, 0.99);
    let clay_mesh = doc.mesh("sphere_clay", &[(big, clay)]);
    let teal_mesh = doc.mesh("sphere_teal", &[(big, teal)]);
    let mirror_mesh = doc.mesh("mirror_sphere", &[(big, mirror_mat)]);
    let glass_mesh = doc.mesh("glass_sphere", &[(big, glass_mat)]);
    let big_spheres: [(&str, usize, f64, f64, f64); 6] = [
        ("sphere_clay_0", clay_mesh, -1.6, -5.2, 0.5),
        ("mirror_sphere", mirror_mesh, 0.0, -5.3, 0.55),
        ("sphere_teal_0", teal_mesh, 1.6, -5.2, 0.5),
        ("sphere_teal_1", teal_mesh, -1.5, -3.4, 0.4),
        ("glass_sphere", glass_mesh, 0.3, -2.6, 0.45),
        ("sphere_clay_1", clay_mesh, 1.6, -3.4, 0.4),
    ];
    for (name, mesh, x, z, r) in big_spheres {
        roots.push(doc.mesh_node(name, mesh, Trs::at([x, r, z]).scale(r)));
    }

    // Tori (axis +Y); standing ones are turned 90° about X, then about Y.
    let torus_red = {
        let p = doc.push_geometry(
            "torus_red",
            &torus(0.3, 0.1, 64, 32),
            IndexType::Smallest,
            0.99,
        );
        doc.mesh("torus_red", &[(p, red)])
    };
    let torus_blue = {
        let p = doc.push_geometry(
            "torus_blue",
            &torus(0.2, 0.07, 48, 24),
            IndexType::Smallest,
            0.99,
        );
        doc.mesh("torus_blue", &[(p, blue)])
    };
    let torus_gold = {
        let p = doc.push_geometry(
            "torus_gold",
            &torus(0.25, 0.05, 64, 24),
            IndexType::Smallest,
            0.99,
        );
        doc.mesh("torus_gold", &[(p, gold)])
    };
    let standing = |yaw: f64| DQuat::from_rotation_y(yaw) * DQuat::from_rotation_x(PI / 2.0);
    let tori: [(&str, usize, Trs); 8] = [
        ("torus_red_0", torus_red, Trs::at([-1.2, 0.1, -1.2])),
        (
            "torus_red_1",
            torus_red,
            Trs::at([2.3, 0.4, -6.2]).rot(standing(0.6)),
        ),
        (
            "torus_red_2",
            torus_red,
            Trs::at([-2.3, 0.4, -6.0]).rot(standing(-0.5)),
        ),
        (
            "torus_blue_0",
            torus_blue,
            Trs::at([-2.4, 0.27, -2.2]).rot(standing(0.4)),
        ),
        ("torus_blue_1", torus_blue, Trs::at([2.4, 0.07, -1.8])),
        // Non-uniform scale: an elliptical ring lying on the floor.
        (
            "torus_blue_stretched",
            torus_blue,
            Trs::at([-0.9, 0.07, -6.3])
                .scale3([1.6, 1.0, 1.0])
                .rot(DQuat::from_rotation_y(0.3)),
        ),
        (
            "torus_gold_0",
            torus_gold,
            Trs::at([0.9, 0.3, -4.3]).rot(standing(0.9)),
        ),
        ("torus_gold_1", torus_gold, Trs::at([-0.8, 0.05, -4.2])),
    ];
    for (name, mesh, trs) in tori {
        roots.push(doc.mesh_node(name, mesh, trs));
    }

    // A 4×4 grid of small spheres (unit icosphere, subdivision 3) under a group node; four
    // colour meshes share one vertex set, each instanced four times.
    let small = doc.push_geometry(
        "small_sphere",
        &icosphere(1.0, 3),
        IndexType::Smallest,
        0.98,
    );
    let small_meshes: Vec<usize> = [
        "small_sphere_red",
        "small_sphere_green",
        "small_sphere_blue",
        "small_sphere_white",
    ]
    .iter()
    .zip(smalls)
    .map(|(name, m)| doc.mesh(name, &[(small, m)]))
    .collect();
    let group = doc.node(json!({ "name": "small_spheres", "translation": [1.0, 0.0, -1.0] }));
    roots.push(group);
    const SMALL_R: f64 = 0.1;
    for i in 0..4u32 {
        for j in 0..4u32 {
            let (x, z) = (-0.45 + 0.3 * i as f64, -0.45 + 0.3 * j as f64);
            let mesh = small_meshes[((i + j) % 4) as usize];
            let child = doc.mesh_node(
                &format!("small_sphere_{i}_{j}"),
                mesh,
                Trs::at([x, SMALL_R, z]).scale(SMALL_R),
            );
            doc.add_child(group, child);
        }
    }

    // Floating sphere, to be animated across the room.
    let crossing = doc.mesh("crossing_sphere", &[(small, crossing_mat)]);
    roots.push(doc.mesh_node(
        "crossing_sphere",
        crossing,
        Trs::at([-2.0, 1.0, -2.5]).scale(0.15),
    ));

    let cam_trs = Trs::at([0.0, 1.6, 3.0]).rot(DQuat::from_rotation_x(-0.12));
    roots.push(doc.camera("camera", 0.9, 1.5, cam_trs));

    Built {
        doc,
        name: "large_room",
        roots,
        extensions: vec![
            "KHR_materials_emissive_strength",
            "KHR_materials_ior",
            "KHR_materials_transmission",
        ],
    }
}

/// Axis-aligned rectangles, corners in cyclic order: in the plane x = `x`, y = `y` or z = `z`.
fn x_rect(x: f64, (y0, y1): (f64, f64), (z0, z1): (f64, f64)) -> [DVec3; 4] {
    let v = DVec3::new;
    [v(x, y0, z0), v(x, y0, z1), v(x, y1, z1), v(x, y1, z0)]
}

fn y_rect(y: f64, (x0, x1): (f64, f64), (z0, z1): (f64, f64)) -> [DVec3; 4] {
    let v = DVec3::new;
    [v(x0, y, z0), v(x1, y, z0), v(x1, y, z1), v(x0, y, z1)]
}

fn z_rect(z: f64, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> [DVec3; 4] {
    let v = DVec3::new;
    [v(x0, y0, z), v(x1, y0, z), v(x1, y1, z), v(x0, y1, z)]
}

/// A mesh and its root node, named the same, per entry: planar quads in world coordinates
/// (corners, the normal their front faces point to), one material.
type QuadPart<'a> = (&'a str, Vec<([DVec3; 4], DVec3)>, usize);

fn quad_parts(doc: &mut Doc, roots: &mut Vec<usize>, parts: Vec<QuadPart>) {
    for (name, quads, material) in parts {
        let mut g = Geometry::default();
        for (corners, normal) in quads {
            g.push_quad(corners, normal);
        }
        let prim = doc.push_geometry(name, &g, IndexType::Smallest, 0.999);
        let mesh = doc.mesh(name, &[(prim, material)]);
        roots.push(doc.node(json!({ "name": name, "mesh": mesh })));
    }
}

/// A group node `name` placed by `trs`, with one child `<name>_<part>` per box: the unit
/// cube mesh `mesh` at `centre`, scaled to `size`, in the group's frame.
fn box_group(
    doc: &mut Doc,
    name: &str,
    trs: Trs,
    mesh: usize,
    boxes: Vec<(String, [f64; 3], [f64; 3])>,
) -> usize {
    let mut n = json!({ "name": name });
    trs.write(&mut n);
    let group = doc.node(n);
    for (part, centre, size) in boxes {
        let child = doc.mesh_node(
            &format!("{name}_{part}"),
            mesh,
            Trs::at(centre).scale3(size),
        );
        doc.add_child(group, child);
    }
    group
}

/// Four legs `leg_0` … `leg_3` of `size`, centred at (±`dx`, `size`.y / 2, ±`dz`).
fn legs(dx: f64, dz: f64, size: [f64; 3]) -> Vec<(String, [f64; 3], [f64; 3])> {
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .enumerate()
        .map(|(k, (sx, sz))| (format!("leg_{k}"), [sx * dx, size[1] / 2.0, sz * dz], size))
        .collect()
}

fn furnished_room() -> Built {
    let mut doc = Doc::default();
    let mut roots = Vec::new();

    // Room: x ∈ [−2.5, 2.5], y ∈ [0, 2.7], z ∈ [−4, 0], closed on every side. The back
    // wall has a doorway, x ∈ [1, 1.92], y ∈ [0, 2.02], into a closed corridor behind it
    // (x ∈ [0.6, 2.3], y ∈ [0, 2.3], z ∈ [−5.5, −4]; open only towards the doorway, where
    // the back wall closes it), so every light path stays inside.
    const X: f64 = 2.5;
    const H: f64 = 2.7;
    const ZB: f64 = -4.0;
    const ZF: f64 = 0.0;
    const DOORWAY_X: (f64, f64) = (1.0, 1.92);
    const DOORWAY_H: f64 = 2.02;
    const CORRIDOR_X: (f64, f64) = (0.6, 2.3);
    const CORRIDOR_H: f64 = 2.3;
    const CORRIDOR_Z: f64 = -5.5;

    let floor = doc.material(diffuse("floor_wood", [0.55, 0.40, 0.28]));
    let white = doc.material(diffuse("wall_white", [0.80, 0.80, 0.76]));
    let sage = doc.material(diffuse("wall_sage", [0.52, 0.62, 0.50]));
    let corridor = doc.material(diffuse("corridor_grey", [0.60, 0.60, 0.60]));
    let light = doc.material(emissive("ceiling_light", [1.0, 0.92, 0.8], 12.0));
    let door_wood = doc.material(diffuse("door_wood", [0.45, 0.28, 0.16]));
    let table_wood = doc.material(diffuse("table_wood", [0.50, 0.32, 0.18]));
    let chair_wood = doc.material(diffuse("chair_wood", [0.65, 0.48, 0.30]));
    let shelf_white = doc.material(diffuse("shelf_white", [0.85, 0.85, 0.82]));
    let sofa_fabric = doc.material(diffuse("sofa_fabric", [0.22, 0.32, 0.60]));

    let (dx0, dx1) = DOORWAY_X;
    let (cz, cx) = ((CORRIDOR_Z, ZB), CORRIDOR_X);
    quad_parts(
        &mut doc,
        &mut roots,
        vec![
            (
                "floor",
                vec![(y_rect(0.0, (-X, X), (ZB, ZF)), DVec3::Y)],
                floor,
            ),
            (
                "ceiling",
                vec![(y_rect(H, (-X, X), (ZB, ZF)), DVec3::NEG_Y)],
                white,
            ),
            (
                "front_wall",
                vec![(z_rect(ZF, (-X, X), (0.0, H)), DVec3::NEG_Z)],
                white,
            ),
            // Three pieces around the doorway.
            (
                "back_wall",
                vec![
                    (z_rect(ZB, (-X, dx0), (0.0, H)), DVec3::Z),
                    (z_rect(ZB, (dx1, X), (0.0, H)), DVec3::Z),
                    (z_rect(ZB, (dx0, dx1), (DOORWAY_H, H)), DVec3::Z),
                ],
                white,
            ),
            (
                "left_wall",
                vec![(x_rect(-X, (0.0, H), (ZB, ZF)), DVec3::X)],
                sage,
            ),
            (
                "right_wall",
                vec![(x_rect(X, (0.0, H), (ZB, ZF)), DVec3::NEG_X)],
                white,
            ),
            // Floor, ceiling, end and sides, facing inwards.
            (
                "corridor",
                vec![
                    (y_rect(0.0, cx, cz), DVec3::Y),
                    (y_rect(CORRIDOR_H, cx, cz), DVec3::NEG_Y),
                    (z_rect(CORRIDOR_Z, cx, (0.0, CORRIDOR_H)), DVec3::Z),
                    (x_rect(cx.0, (0.0, CORRIDOR_H), cz), DVec3::X),
                    (x_rect(cx.1, (0.0, CORRIDOR_H), cz), DVec3::NEG_X),
                ],
                corridor,
            ),
            // 1.2 m × 0.8 m panel 1 cm below the ceiling, emitting downwards.
            (
                "ceiling_light",
                vec![(y_rect(H - 0.01, (-0.6, 0.6), (-2.4, -1.6)), DVec3::NEG_Y)],
                light,
            ),
        ],
    );

    // The door: 0.9 × 2.0 × 0.04 m, modelled about its hinge (the node's translation) on
    // the room side of the doorway's right jamb, 1 cm clear of the jambs and the floor. It
    // spans x ∈ [−0.9, 0] and z ∈ [−0.04, 0] in its own frame, so a positive turn about Y
    // swings it into the room.
    let door_box = cuboid(DVec3::new(-0.9, 0.0, -0.04), DVec3::new(0.0, 2.0, 0.0));
    let door_prim = doc.push_geometry("door", &door_box, IndexType::Smallest, 0.99);
    let door_mesh = doc.mesh("door", &[(door_prim, door_wood)]);
    roots.push(doc.mesh_node("door", door_mesh, Trs::at([dx1 - 0.01, 0.01, ZB + 0.02])));

    // Furniture: boxes, instances of one unit cube scaled by their nodes, one mesh per
    // material, grouped per piece.
    let unit = doc.push_geometry("cube", &cube(), IndexType::Smallest, 0.99);
    let table_mesh = doc.mesh("table", &[(unit, table_wood)]);
    let chair_mesh = doc.mesh("chair", &[(unit, chair_wood)]);
    let shelf_mesh = doc.mesh("shelf", &[(unit, shelf_white)]);
    let sofa_mesh = doc.mesh("sofa", &[(unit, sofa_fabric)]);

    // Table: 1.4 × 0.8 m top, 0.75 m high.
    let mut table = vec![("top".to_owned(), [0.0, 0.73, 0.0], [1.4, 0.04, 0.8])];
    table.extend(legs(0.63, 0.33, [0.06, 0.71, 0.06]));
    roots.push(box_group(
        &mut doc,
        "table",
        Trs::at([-0.3, 0.0, -2.2]),
        table_mesh,
        table,
    ));

    // Chairs: 0.42 m seat 0.45 m high, back at the seat's −Z edge (the sitter faces +Z).
    let chairs: [(&str, [f64; 3], f64); 4] = [
        ("chair_0", [-0.75, 0.0, -1.55], PI),
        ("chair_1", [0.2, 0.0, -1.45], PI - 0.35),
        ("chair_2", [-0.3, 0.0, -2.85], 0.0),
        ("chair_3", [-1.3, 0.0, -2.2], PI / 2.0),
    ];
    for (name, at, yaw) in chairs {
        let mut parts = vec![
            ("seat".to_owned(), [0.0, 0.43, 0.0], [0.42, 0.04, 0.42]),
            ("back".to_owned(), [0.0, 0.70, -0.19], [0.42, 0.5, 0.04]),
        ];
        parts.extend(legs(0.18, 0.18, [0.04, 0.41, 0.04]));
        let trs = Trs::at(at).rot(DQuat::from_rotation_y(yaw));
        roots.push(box_group(&mut doc, name, trs, chair_mesh, parts));
    }

    // Tall shelf against the left wall, facing into the room: 1.0 m wide, 2.0 m high,
    // 0.38 m deep (front +Z in its own frame, turned to face +X), five boards.
    let mut shelf = vec![
        ("side_0".to_owned(), [-0.49, 1.0, 0.0], [0.02, 2.0, 0.38]),
        ("side_1".to_owned(), [0.49, 1.0, 0.0], [0.02, 2.0, 0.38]),
        ("back".to_owned(), [0.0, 1.0, -0.18], [0.96, 2.0, 0.02]),
    ];
    for (k, y) in [0.06, 0.52, 0.98, 1.44, 1.99].into_iter().enumerate() {
        shelf.push((format!("board_{k}"), [0.0, y, 0.01], [0.96, 0.02, 0.36]));
    }
    let shelf_trs = Trs::at([-X + 0.195, 0.0, -3.3]).rot(DQuat::from_rotation_y(PI / 2.0));
    roots.push(box_group(&mut doc, "shelf", shelf_trs, shelf_mesh, shelf));

    // Sofa against the right wall, facing into the room: 2.0 m long, 0.9 m deep; seat,
    // back and two arms.
    let sofa = vec![
        ("seat".to_owned(), [0.0, 0.21, 0.1], [1.6, 0.42, 0.7]),
        ("back".to_owned(), [0.0, 0.425, -0.35], [1.6, 0.85, 0.2]),
        ("arm_0".to_owned(), [-0.9, 0.31, 0.0], [0.2, 0.62, 0.9]),
        ("arm_1".to_owned(), [0.9, 0.31, 0.0], [0.2, 0.62, 0.9]),
    ];
    let sofa_trs = Trs::at([X - 0.455, 0.0, -1.5]).rot(DQuat::from_rotation_y(-PI / 2.0));
    roots.push(box_group(&mut doc, "sofa", sofa_trs, sofa_mesh, sofa));

    // Camera near the front wall, looking into the room, pitched down a little: it sees
    // the whole back wall with the door, the table and chairs, the shelf and the sofa.
    let cam_trs = Trs::at([0.0, 1.55, -0.15]).rot(DQuat::from_rotation_x(-0.15));
    roots.push(doc.camera("camera", 1.0, 1.5, cam_trs));

    Built {
        doc,
        name: "furnished_room",
        roots,
        extensions: vec!["KHR_materials_emissive_strength"],
    }
}

fn open_hall() -> Built {
    let mut doc = Doc::default();
    let mut roots = Vec::new();

    // Hall: x ∈ [−15, 15], y ∈ [0, 8], z ∈ [−20, 0], closed on every side.
    const X: f64 = 15.0;
    const H: f64 = 8.0;
    const ZB: f64 = -20.0;
    const ZF: f64 = 0.0;

    let floor = doc.material(diffuse("floor_concrete", [0.50, 0.50, 0.48]));
    let wall = doc.material(diffuse("wall_white", [0.75, 0.74, 0.70]));
    let ceiling = doc.material(diffuse("ceiling_white", [0.80, 0.80, 0.80]));
    let pillar_mat = doc.material(diffuse("pillar_grey", [0.60, 0.58, 0.55]));
    let crate_mat = doc.material(diffuse("crate_wood", [0.62, 0.42, 0.22]));
    let light = doc.material(emissive("ceiling_light", [1.0, 0.95, 0.85], 15.0));

    let mut parts: Vec<QuadPart> = vec![
        (
            "floor",
            vec![(y_rect(0.0, (-X, X), (ZB, ZF)), DVec3::Y)],
            floor,
        ),
        (
            "ceiling",
            vec![(y_rect(H, (-X, X), (ZB, ZF)), DVec3::NEG_Y)],
            ceiling,
        ),
        (
            "wall_west",
            vec![(x_rect(-X, (0.0, H), (ZB, ZF)), DVec3::X)],
            wall,
        ),
        (
            "wall_east",
            vec![(x_rect(X, (0.0, H), (ZB, ZF)), DVec3::NEG_X)],
            wall,
        ),
        (
            "wall_north",
            vec![(z_rect(ZB, (-X, X), (0.0, H)), DVec3::Z)],
            wall,
        ),
        (
            "wall_south",
            vec![(z_rect(ZF, (-X, X), (0.0, H)), DVec3::NEG_Z)],
            wall,
        ),
    ];
    // Three 2 m × 3 m panels 1 cm below the ceiling along the hall's middle, emitting
    // downwards.
    let names = ["ceiling_light_0", "ceiling_light_1", "ceiling_light_2"];
    for (name, x) in names.into_iter().zip([-9.0, 0.0, 9.0]) {
        let panel = y_rect(H - 0.01, (x - 1.0, x + 1.0), (-11.5, -8.5));
        parts.push((name, vec![(panel, DVec3::NEG_Y)], light));
    }
    quad_parts(&mut doc, &mut roots, parts);

    // A 4 × 2 grid of 0.6 m square pillars from floor to ceiling, and the crate: one unit
    // cube vertex set, scaled by the nodes.
    let unit = doc.push_geometry("cube", &cube(), IndexType::Smallest, 0.99);
    let pillar_mesh = doc.mesh("pillar", &[(unit, pillar_mat)]);
    let crate_mesh = doc.mesh("crate", &[(unit, crate_mat)]);
    for (i, x) in [-7.5, -2.5, 2.5, 7.5].into_iter().enumerate() {
        for (j, z) in [-6.5, -13.5].into_iter().enumerate() {
            roots.push(doc.mesh_node(
                &format!("pillar_{i}_{j}"),
                pillar_mesh,
                Trs::at([x, H / 2.0, z]).scale3([0.6, H, 0.6]),
            ));
        }
    }
    // A 0.3 m crate on the floor, meant to be animated.
    roots.push(doc.mesh_node("crate", crate_mesh, Trs::at([-9.0, 0.15, -13.0]).scale(0.3)));

    // Camera at the west end, looking along +X across the hall (turned −90° about Y),
    // pitched down a little.
    let cam_rot = DQuat::from_rotation_y(-PI / 2.0) * DQuat::from_rotation_x(-0.08);
    let cam_trs = Trs::at([-14.5, 1.7, -10.0]).rot(cam_rot);
    roots.push(doc.camera("camera", 0.9, 1.5, cam_trs));

    Built {
        doc,
        name: "open_hall",
        roots,
        extensions: vec!["KHR_materials_emissive_strength"],
    }
}

fn main() {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "scenes/".to_owned()),
    );
    if let Err(e) = run(&dir) {
        eprintln!("make_scenes: {}: {e}", dir.display());
        std::process::exit(1);
    }
}

/// Output file name, scene builder, binary (GLB) or not.
type SceneSpec = (&'static str, fn() -> Built, bool);

fn run(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let scenes: [SceneSpec; 7] = [
        ("cornell-box.gltf", cornell_box, false),
        ("cornell-glass.gltf", cornell_glass, false),
        ("cornell-shelves.gltf", cornell_shelves, false),
        ("cornell-plates.gltf", cornell_plates, false),
        ("large-room.glb", large_room, true),
        ("furnished-room.gltf", furnished_room, false),
        ("open-hall.gltf", open_hall, false),
    ];
    for (file, build, binary) in scenes {
        let built = build();
        let bytes = if binary {
            write_glb(dir, file, &built)?
        } else {
            write_gltf(dir, file, &built)?
        };
        eprintln!(
            "{}: {} triangles (all instances), {} meshes, {} nodes, {} bytes",
            dir.join(file).display(),
            built.doc.scene_triangles(&built.roots),
            built.doc.meshes.len(),
            built.doc.nodes.len(),
            bytes
        );
    }
    Ok(())
}
