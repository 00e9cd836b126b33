//! The walk of one segment down the tree: every node whose padded box the segment meets,
//! found as the splits placed it (a ray goes to every child whose padded box its indexed
//! segment meets; a directional node sends it to one child by the sign of `d`). Inserts,
//! removals and batch patches all walk this way, so they meet exactly the leaves that
//! reference a ray.
//!
//! # One slab per child
//! A spatial child's padded box equals its parent's on the two axes the split leaves
//! alone, so the segment's parameter interval clipped to the child's box is the parent's
//! interval clipped to the child's slab on the split axis. In floating point too: the
//! child's slab bounds lie inside the parent's and rounding is monotone, so the child's
//! entry and exit parameters on that axis are no wider than the parent's, and the maxima
//! and minima taken by a full clip come out bit for bit the same. One slab per child
//! instead of three is most of what makes batch updates of deep trees cheap.

use super::RayMap;
use super::geometry::{PARALLEL, Seg};
use super::node::NodeKind;

/// A node waiting on the walk stack with the segment's interval clipped to its padded box.
pub(crate) type WalkEntry = (u32, f32, f32);

/// `[ta, tb]` clipped to the slab `[lo, hi]` of one axis (`o`, `d` the ray's components on
/// it, `inv = 1 / d`), exactly as `clip_interval` clips that axis.
#[inline(always)]
pub(crate) fn clip_slab(
    o: f32,
    d: f32,
    inv: f32,
    lo: f32,
    hi: f32,
    ta: f32,
    tb: f32,
) -> Option<(f32, f32)> {
    if d.abs() < PARALLEL {
        return (o >= lo && o <= hi).then_some((ta, tb));
    }
    // min / max rather than a swap on the sign of `d`: the same values, without a branch
    // that batches of mixed directions mispredict.
    let (t_lo, t_hi) = ((lo - o) * inv, (hi - o) * inv);
    let (ta, tb) = (ta.max(t_lo.min(t_hi)), tb.min(t_lo.max(t_hi)));
    (ta <= tb).then_some((ta, tb))
}

impl RayMap {
    /// Calls `visit(i, is_leaf)` for every node the segment reaches, parents before
    /// children (the root always). `stack` is scratch memory.
    pub(crate) fn walk_segment(
        &self,
        seg: &Seg,
        stack: &mut Vec<WalkEntry>,
        mut visit: impl FnMut(u32, bool),
    ) {
        let nodes = &self.arena.nodes;
        stack.clear();
        if !nodes[0].is_interior() {
            visit(0, true);
            return;
        }
        visit(0, false);
        let Some((ta, tb)) = seg.clip(&self.padded(&nodes[0].bounds)) else {
            return;
        };
        stack.push((0, ta, tb));
        let inv = [1.0 / seg.d.x, 1.0 / seg.d.y, 1.0 / seg.d.z];
        // `stack` holds interior nodes already visited; their children are tested here.
        while let Some((i, ta, tb)) = stack.pop() {
            let node = &nodes[i as usize];
            let mut reach = |c: u32, ta: f32, tb: f32, stack: &mut Vec<WalkEntry>| {
                let leaf = !nodes[c as usize].is_interior();
                visit(c, leaf);
                if !leaf {
                    stack.push((c, ta, tb));
                }
            };
            match node.kind {
                NodeKind::Spatial {
                    axis,
                    pos,
                    children,
                } => {
                    let a = axis as usize;
                    let (o, d) = (seg.o[a], seg.d[a]);
                    debug_assert_eq!(nodes[children as usize].bounds.max[a], pos);
                    debug_assert_eq!(nodes[children as usize + 1].bounds.min[a], pos);
                    let (lo, hi) = (node.bounds.min[a], node.bounds.max[a]);
                    let right = clip_slab(o, d, inv[a], pos - self.pad, hi + self.pad, ta, tb);
                    let left = clip_slab(o, d, inv[a], lo - self.pad, pos + self.pad, ta, tb);
                    if let Some((ta, tb)) = left {
                        reach(children, ta, tb, stack);
                    }
                    if let Some((ta, tb)) = right {
                        reach(children + 1, ta, tb, stack);
                    }
                }
                NodeKind::Directional {
                    axis,
                    threshold,
                    children,
                } => {
                    let right = seg.d[axis as usize] >= threshold;
                    reach(children + u32::from(right), ta, tb, stack);
                }
                NodeKind::Leaf { .. } | NodeKind::Free => {
                    debug_assert!(false, "only interior nodes are stacked");
                }
            }
        }
    }

    /// Calls `leaf(node, j)` for every leaf that segment `seg(&items[j])` reaches: the
    /// leaves [`RayMap::walk_segment`] reports, for a whole batch at once. The batch goes
    /// down the tree partitioned node by node, so each node is read once per batch rather
    /// than once per ray.
    pub(crate) fn walk_batch<T>(
        &self,
        items: &[T],
        seg: impl Fn(&T) -> &Seg,
        mut leaf: impl FnMut(u32, u32),
    ) {
        let nodes = &self.arena.nodes;
        if !nodes[0].is_interior() {
            (0..items.len() as u32).for_each(|j| leaf(0, j));
            return;
        }
        let root = self.padded(&nodes[0].bounds);
        let all: Vec<WalkEntry> = (0..items.len() as u32)
            .filter_map(|j| {
                let (ta, tb) = seg(&items[j as usize]).clip(&root)?;
                Some((j, ta, tb))
            })
            .collect();
        // (interior node, the batch entries reaching it: item index and clipped interval)
        let mut stack: Vec<(u32, Vec<WalkEntry>)> = vec![(0, all)];
        let mut spare: Vec<Vec<WalkEntry>> = Vec::new();
        while let Some((i, batch)) = stack.pop() {
            let node = &nodes[i as usize];
            let mut left = spare.pop().unwrap_or_default();
            let mut right = spare.pop().unwrap_or_default();
            let children = match node.kind {
                NodeKind::Spatial {
                    axis,
                    pos,
                    children,
                } => {
                    let a = axis as usize;
                    let (lo, hi) = (node.bounds.min[a], node.bounds.max[a]);
                    let (l_lo, l_hi) = (lo - self.pad, pos + self.pad);
                    let (r_lo, r_hi) = (pos - self.pad, hi + self.pad);
                    // Written unconditionally, kept by advancing the length: no branch on
                    // which side a ray goes.
                    left.resize(batch.len(), (0, 0.0, 0.0));
                    right.resize(batch.len(), (0, 0.0, 0.0));
                    let (mut nl, mut nr) = (0, 0);
                    for &(j, ta, tb) in &batch {
                        let s = seg(&items[j as usize]);
                        let (o, d) = (s.o[a], s.d[a]);
                        let inv = 1.0 / d;
                        let l = clip_slab(o, d, inv, l_lo, l_hi, ta, tb);
                        let r = clip_slab(o, d, inv, r_lo, r_hi, ta, tb);
                        let (la, lb) = l.unwrap_or((ta, tb));
                        left[nl] = (j, la, lb);
                        nl += usize::from(l.is_some());
                        let (ra, rb) = r.unwrap_or((ta, tb));
                        right[nr] = (j, ra, rb);
                        nr += usize::from(r.is_some());
                    }
                    left.truncate(nl);
                    right.truncate(nr);
                    children
                }
                NodeKind::Directional {
                    axis,
                    threshold,
                    children,
                } => {
                    for &e in &batch {
                        if seg(&items[e.0 as usize]).d[axis as usize] >= threshold {
                            right.push(e);
                        } else {
                            left.push(e);
                        }
                    }
                    children
                }
                NodeKind::Leaf { .. } | NodeKind::Free => {
                    debug_assert!(false, "only interior nodes are stacked");
                    continue;
                }
            };
            let mut batch = batch;
            batch.clear();
            spare.push(batch);
            for (c, side) in [(children, left), (children + 1, right)] {
                if side.is_empty() {
                    spare.push(side);
                } else if nodes[c as usize].is_interior() {
                    stack.push((c, side));
                } else {
                    side.iter().for_each(|&(j, _, _)| leaf(c, j));
                    let mut side = side;
                    side.clear();
                    spare.push(side);
                }
            }
        }
    }
}
