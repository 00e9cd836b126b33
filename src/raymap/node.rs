//! Tree nodes and the node arena.
//!
//! Nodes live in one `Vec`; the two children of an interior node are always allocated as
//! a pair at `children` and `children + 1` (left, right). Freed pairs go to a free list and
//! are reused before the arena grows.

use super::leaf_ray::LeafRay;
use crate::math::{Aabb, Vec3};

/// What a node is.
#[derive(Clone, Debug, Default)]
pub(crate) enum NodeKind {
    /// A leaf holding references to every ray whose indexed segment meets its (padded) box.
    Leaf {
        /// Referenced rays with their segments (no duplicate keys; stale keys allowed until
        /// the next split).
        refs: Vec<LeafRay>,
        /// A split was tried and refused (no plane separates the rays); cleared whenever
        /// the references change.
        settled: bool,
        /// An upper bound of how many of `refs` are known stale: rays removed by batch
        /// patches that left the leaf unfiltered (deferred or lazy, see `patch.rs`; the
        /// removal walk's counts). Zero after any split, collapse or filter that drops
        /// them.
        stale: u32,
    },
    /// A spatial split: left child is `[min, pos]` on `axis`, right is `[pos, max]`.
    Spatial {
        /// Split axis (0 = x, 1 = y, 2 = z).
        axis: u8,
        /// Plane position, metres.
        pos: f32,
        /// Index of the left child; the right child follows it.
        children: u32,
    },
    /// A directional split: left child holds the rays with `d[axis] < threshold`, right
    /// child the others; both children have the parent's box.
    Directional {
        /// Direction component tested (0 = x, 1 = y, 2 = z).
        axis: u8,
        /// Threshold on the unit direction component.
        threshold: f32,
        /// Index of the left child; the right child follows it.
        children: u32,
    },
    /// An unused arena slot (on the free list).
    #[default]
    Free,
}

/// One node of the ray map.
#[derive(Clone, Debug)]
pub(crate) struct Node {
    /// The node's box, metres (children of a spatial split partition it).
    pub bounds: Aabb,
    /// Per-component minimum of the unit directions of the rays below (conservative).
    pub dir_min: Vec3,
    /// Per-component maximum of the unit directions of the rays below (conservative).
    pub dir_max: Vec3,
    /// Leaf, interior or free.
    pub kind: NodeKind,
    /// Query epoch of the last `&mut` visit (the LRU clock).
    pub last_visit: u32,
    /// Depth below the root (root = 0).
    pub depth: u32,
}

impl Node {
    /// A free arena slot.
    pub fn free() -> Self {
        Node {
            bounds: Aabb::EMPTY,
            dir_min: Vec3::splat(f32::INFINITY),
            dir_max: Vec3::splat(f32::NEG_INFINITY),
            kind: NodeKind::Free,
            last_visit: 0,
            depth: 0,
        }
    }

    /// A leaf over `refs` with direction bounds `dir`.
    pub fn leaf(
        bounds: Aabb,
        dir: (Vec3, Vec3),
        refs: Vec<LeafRay>,
        depth: u32,
        epoch: u32,
    ) -> Self {
        Node {
            bounds,
            dir_min: dir.0,
            dir_max: dir.1,
            kind: NodeKind::Leaf {
                refs,
                settled: false,
                stale: 0,
            },
            last_visit: epoch,
            depth,
        }
    }

    /// The index of the left child of an interior node.
    #[inline]
    pub fn children(&self) -> Option<u32> {
        match self.kind {
            NodeKind::Spatial { children, .. } | NodeKind::Directional { children, .. } => {
                Some(children)
            }
            NodeKind::Leaf { .. } | NodeKind::Free => None,
        }
    }

    /// True for spatial and directional nodes.
    #[inline]
    pub fn is_interior(&self) -> bool {
        self.children().is_some()
    }

    /// Grows the direction bounds to hold `d`.
    #[inline]
    pub fn grow_dir(&mut self, d: Vec3) {
        self.dir_min = self.dir_min.min(d);
        self.dir_max = self.dir_max.max(d);
    }
}

/// Direction bounds of a set of unit directions: `(min, max)` per component; the empty
/// set gives `(+∞, −∞)`.
pub(crate) fn dir_bounds(dirs: impl IntoIterator<Item = Vec3>) -> (Vec3, Vec3) {
    dirs.into_iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), d| (lo.min(d), hi.max(d)),
    )
}

/// The two halves of `b` cut by the plane `pos` on `axis`.
pub(crate) fn split_box(b: &Aabb, axis: usize, pos: f32) -> (Aabb, Aabb) {
    let mut left = *b;
    let mut right = *b;
    left.max[axis] = pos;
    right.min[axis] = pos;
    (left, right)
}

/// The node arena: nodes, the free list of child pairs and the live-node count.
#[derive(Clone, Debug, Default)]
pub(crate) struct Arena {
    /// Every slot; index 0 is the root.
    pub nodes: Vec<Node>,
    /// Left indices of free child pairs.
    free_pairs: Vec<u32>,
    /// Number of slots that are not [`NodeKind::Free`].
    pub live: usize,
}

impl Arena {
    /// An arena holding only `root`.
    pub fn with_root(root: Node) -> Self {
        Arena {
            nodes: vec![root],
            free_pairs: Vec::new(),
            live: 1,
        }
    }

    /// Reserves two adjacent slots (still marked free) and returns the first index.
    pub fn alloc_pair(&mut self) -> u32 {
        if let Some(i) = self.free_pairs.pop() {
            return i;
        }
        let i = self.nodes.len() as u32;
        self.nodes.push(Node::free());
        self.nodes.push(Node::free());
        i
    }

    /// Returns the pair at `i` to the free list (the caller already emptied both slots).
    pub fn free_pair(&mut self, i: u32) {
        self.nodes[i as usize] = Node::free();
        self.nodes[i as usize + 1] = Node::free();
        self.free_pairs.push(i);
    }

    /// The free list, for validation.
    pub fn free_list(&self) -> &[u32] {
        &self.free_pairs
    }
}
