//! Resource limits of one load, so that a small hostile file cannot make the loader take
//! unbounded memory or time: a byte budget for everything read and decoded, and caps on
//! texels per image, instances and triangles.

use std::cell::Cell;

/// Upper bounds on what loading one glTF file may take. The defaults admit large real
/// assets on a desktop machine while keeping what a hostile file of a few kilobytes can
/// make the loader and the BVH builds take to a couple of GiB; raise them for bigger
/// scenes (`--max-load-bytes`, `--max-texels`, `--max-instances`, `--max-triangles`,
/// `--max-emissive-triangles` on the command line).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoadLimits {
    /// Bytes read and decoded for one file, summed: the file itself, its buffers (files
    /// and data URIs), every accessor as decoded (an accessor used by several primitives
    /// counts each time it is decoded), the triangles built from the indices, the meshes
    /// as stored, and every texture as stored (12 bytes a texel). Default 1 GiB.
    pub max_decoded_bytes: u64,
    /// Texels (width × height) of one image. Default 2²⁶ = 8192 × 8192.
    pub max_texels: u64,
    /// Mesh instances the scene places (node occurrences with a mesh). Default 2²¹ =
    /// 2,097,152.
    pub max_instances: usize,
    /// Triangles over the scene's distinct meshes (an instanced mesh counts once).
    /// Default 2²² = 4,194,304: building the BVHs takes about 350 bytes a triangle at
    /// its peak, so the default keeps the mesh BVHs' build under about 1.5 GB.
    pub max_triangles: usize,
    /// Emissive triangles as placed: each instance of a mesh counts its emissive
    /// triangles, as each becomes a light. Default 2²⁰ = 1,048,576.
    pub max_emissive_triangles: usize,
}

impl Default for LoadLimits {
    fn default() -> Self {
        Self {
            max_decoded_bytes: 1 << 30,
            max_texels: 1 << 26,
            max_instances: 1 << 21,
            max_triangles: 1 << 22,
            max_emissive_triangles: 1 << 20,
        }
    }
}

/// The part of [`LoadLimits::max_decoded_bytes`] a load has spent so far.
#[derive(Debug)]
pub(crate) struct ByteBudget {
    limit: u64,
    spent: Cell<u64>,
}

impl ByteBudget {
    /// A budget of `limit` bytes, none spent.
    pub(crate) fn new(limit: u64) -> Self {
        Self {
            limit,
            spent: Cell::new(0),
        }
    }

    /// Bytes not yet spent.
    pub(crate) fn left(&self) -> u64 {
        self.limit - self.spent.get()
    }

    /// Spends `bytes` on `what`.
    ///
    /// # Errors
    /// A message naming `what`, the bytes it needs and the limit, when they do not fit.
    pub(crate) fn spend(&self, bytes: u64, what: &str) -> Result<(), String> {
        if bytes > self.left() {
            return Err(format!(
                "{what} needs {bytes} bytes, more than the {} bytes left of the load limit of \
                 {} bytes (LoadLimits::max_decoded_bytes, --max-load-bytes)",
                self.left(),
                self.limit
            ));
        }
        self.spent.set(self.spent.get() + bytes);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_is_cumulative() {
        let b = ByteBudget::new(100);
        b.spend(60, "a").unwrap();
        assert_eq!(b.left(), 40);
        let e = b.spend(41, "accessor 3").unwrap_err();
        assert!(
            e.contains("accessor 3") && e.contains("--max-load-bytes"),
            "{e}"
        );
        assert_eq!(b.left(), 40, "a refused spend costs nothing");
        b.spend(40, "b").unwrap();
        assert!(b.spend(1, "c").is_err());
    }
}
