//! Whole-tree invariant checks, for tests (cost: every ray walks the tree).

use std::collections::HashSet;

use super::RayMap;
use super::budget::{NODE_BYTES, REF_BYTES, bytes};
use super::node::{NodeKind, dir_bounds, split_box};
use crate::math::Vec3;
use crate::paths::{PathStore, RayKey};

impl RayMap {
    /// Checks every invariant against `store`, returning the first violation:
    /// - the nodes reachable from the root form a tree (each reached once, none free), every
    ///   other slot is free, and the live-node count matches; depths increase by one and
    ///   stay within `max_depth`;
    /// - spatial children partition the parent box at a plane strictly inside it;
    ///   directional children have the parent's box;
    /// - leaves hold no duplicate key; every live referenced ray's indexed segment meets
    ///   the leaf's *padded* box and lies on the right side of every directional ancestor
    ///   (references to leaves that the segment meets only within the padding are allowed,
    ///   and so are stale keys, which are dropped on the next split or collapse), and its
    ///   segment copy equals the one computed from the store;
    /// - every live indexed ray of the store is referenced by every leaf whose (unpadded)
    ///   box its indexed segment meets, following directional nodes by its direction;
    /// - every node's direction bounds hold the directions of the live rays below it;
    /// - the reference count and [`RayMap::memory_bytes`] match the tree, and the memory is
    ///   within `max(budget, bytes of one leaf holding every referenced key)`.
    pub fn validate(&self, store: &PathStore) -> Result<(), String> {
        let nodes = &self.arena.nodes;
        // Walk the tree; record each leaf's sorted references.
        let mut seen = vec![false; nodes.len()];
        let mut leaves: Vec<(u32, Vec<RayKey>)> = Vec::new();
        let mut refs_total = 0usize;
        let mut stack = vec![0u32];
        let mut reached = 0usize;
        while let Some(i) = stack.pop() {
            let Some(node) = nodes.get(i as usize) else {
                return Err(format!("node {i} out of range"));
            };
            if std::mem::replace(&mut seen[i as usize], true) {
                return Err(format!("node {i} reached twice"));
            }
            reached += 1;
            if node.depth > self.settings.max_depth {
                return Err(format!("node {i} deeper than max_depth"));
            }
            match &node.kind {
                NodeKind::Free => return Err(format!("free node {i} in the tree")),
                NodeKind::Leaf { refs, .. } => {
                    let mut sorted: Vec<RayKey> = refs.iter().map(|r| r.key).collect();
                    sorted.sort_unstable();
                    if sorted.windows(2).any(|w| w[0] == w[1]) {
                        return Err(format!("leaf {i} holds a key twice"));
                    }
                    refs_total += refs.len();
                    leaves.push((i, sorted));
                }
                NodeKind::Spatial {
                    axis,
                    pos,
                    children,
                } => {
                    let a = *axis as usize;
                    let b = node.bounds;
                    if a > 2 || !(*pos > b.min[a] && *pos < b.max[a]) {
                        return Err(format!("node {i}: split plane {pos} not inside its box"));
                    }
                    let (bl, br) = split_box(&b, a, *pos);
                    let (l, r) = self.child_pair(i, *children)?;
                    if l.bounds != bl || r.bounds != br {
                        return Err(format!("node {i}: children do not partition its box"));
                    }
                    stack.extend([*children, children + 1]);
                }
                NodeKind::Directional { axis, children, .. } => {
                    let (l, r) = self.child_pair(i, *children)?;
                    if *axis > 2 || l.bounds != node.bounds || r.bounds != node.bounds {
                        return Err(format!("directional node {i}: children boxes differ"));
                    }
                    stack.extend([*children, children + 1]);
                }
            }
        }
        if reached != self.arena.live {
            return Err(format!(
                "{reached} nodes reachable, {} counted live",
                self.arena.live
            ));
        }
        if let Some(i) =
            (0..nodes.len()).find(|&i| !seen[i] && !matches!(nodes[i].kind, NodeKind::Free))
        {
            return Err(format!("node {i} is live but unreachable"));
        }
        if let Some(&i) = self
            .arena
            .free_list()
            .iter()
            .find(|&&i| seen[i as usize] || seen.get(i as usize + 1).copied().unwrap_or(true))
        {
            return Err(format!("free pair {i} is in the tree"));
        }
        if refs_total != self.ref_total {
            return Err(format!(
                "{refs_total} references, {} counted",
                self.ref_total
            ));
        }
        self.check_leaf_references(store, &leaves)?;
        self.check_coverage(store, &leaves)?;
        self.check_dir_bounds(store, 0)?;
        // Memory accounting and budget.
        let mem = self.memory_bytes();
        if mem != bytes(reached, refs_total) || mem != reached * NODE_BYTES + refs_total * REF_BYTES
        {
            return Err("memory accounting mismatch".into());
        }
        let distinct: HashSet<RayKey> =
            leaves.iter().flat_map(|(_, r)| r.iter().copied()).collect();
        let floor = bytes(1, distinct.len());
        let budget = self.budget;
        if mem > budget.max(floor) {
            return Err(format!(
                "{mem} bytes exceed the budget {budget} (floor {floor})"
            ));
        }
        Ok(())
    }

    /// The two children at `c`, checked to be one level deeper than node `i`.
    fn child_pair(
        &self,
        i: u32,
        c: u32,
    ) -> Result<(&super::node::Node, &super::node::Node), String> {
        let nodes = &self.arena.nodes;
        let (Some(l), Some(r)) = (nodes.get(c as usize), nodes.get(c as usize + 1)) else {
            return Err(format!("node {i}: children {c} out of range"));
        };
        let d = nodes[i as usize].depth + 1;
        if l.depth != d || r.depth != d {
            return Err(format!("node {i}: children depth"));
        }
        Ok((l, r))
    }

    /// Every live reference meets its leaf's padded box and the directional routing, and
    /// its segment copy equals the segment computed from the store.
    fn check_leaf_references(
        &self,
        store: &PathStore,
        leaves: &[(u32, Vec<RayKey>)],
    ) -> Result<(), String> {
        let routes = self.leaf_routes();
        for (leaf, _) in leaves {
            let NodeKind::Leaf { refs, .. } = &self.arena.nodes[*leaf as usize].kind else {
                continue;
            };
            let pb = self.padded(&self.arena.nodes[*leaf as usize].bounds);
            for r in refs {
                let Some(ray) = store.ray(r.key) else {
                    continue;
                };
                let Some(seg) = self.seg(ray) else {
                    return Err(format!("leaf {leaf} references a ray outside the root box"));
                };
                if seg != r.seg {
                    return Err(format!("leaf {leaf}: the copy of {:?} differs", r.key));
                }
                if !seg.overlaps(&pb) {
                    return Err(format!("leaf {leaf} references a ray that misses its box"));
                }
                for &(axis, threshold, right) in routes.get(leaf).into_iter().flatten() {
                    if (ray.dir[axis as usize] >= threshold) != right {
                        return Err(format!(
                            "leaf {leaf} holds a ray on the wrong directional side"
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// For each leaf, the directional decisions on its root path: (axis, threshold, right).
    fn leaf_routes(&self) -> std::collections::HashMap<u32, Vec<(u8, f32, bool)>> {
        let mut out = std::collections::HashMap::new();
        let mut stack = vec![(0u32, Vec::new())];
        while let Some((i, path)) = stack.pop() {
            match self.arena.nodes[i as usize].kind {
                NodeKind::Leaf { .. } => {
                    out.insert(i, path);
                }
                NodeKind::Spatial { children, .. } => {
                    stack.push((children, path.clone()));
                    stack.push((children + 1, path));
                }
                NodeKind::Directional {
                    axis,
                    threshold,
                    children,
                } => {
                    let mut l = path.clone();
                    l.push((axis, threshold, false));
                    let mut r = path;
                    r.push((axis, threshold, true));
                    stack.push((children, l));
                    stack.push((children + 1, r));
                }
                NodeKind::Free => {}
            }
        }
        out
    }

    /// Every live indexed ray is referenced by every leaf its segment meets (unpadded).
    fn check_coverage(
        &self,
        store: &PathStore,
        leaves: &[(u32, Vec<RayKey>)],
    ) -> Result<(), String> {
        let by_leaf: std::collections::HashMap<u32, &Vec<RayKey>> =
            leaves.iter().map(|(i, r)| (*i, r)).collect();
        let mut stack = Vec::new();
        for (key, ray) in store.rays() {
            let Some(seg) = self.seg(ray) else { continue };
            stack.clear();
            stack.push(0u32);
            while let Some(i) = stack.pop() {
                let node = &self.arena.nodes[i as usize];
                match node.kind {
                    NodeKind::Leaf { .. } => {
                        let refs = by_leaf.get(&i).copied();
                        if refs.is_none_or(|r| r.binary_search(&key).is_err()) {
                            return Err(format!(
                                "leaf {i} meets ray {key:?} but does not reference it"
                            ));
                        }
                    }
                    NodeKind::Spatial { children, .. } => {
                        for c in [children, children + 1] {
                            if seg.overlaps(&self.arena.nodes[c as usize].bounds) {
                                stack.push(c);
                            }
                        }
                    }
                    NodeKind::Directional {
                        axis,
                        threshold,
                        children,
                    } => stack.push(children + u32::from(ray.dir[axis as usize] >= threshold)),
                    NodeKind::Free => return Err("free node reached".into()),
                }
            }
        }
        Ok(())
    }

    /// Direction bounds of node `i` hold its live rays; returns nothing or the violation.
    fn check_dir_bounds(&self, store: &PathStore, root: u32) -> Result<(), String> {
        // Post-order: the actual bounds of each subtree, compared with the stored ones.
        let mut actual: Vec<(Vec3, Vec3)> = vec![dir_bounds([]); self.arena.nodes.len()];
        let mut order = Vec::new();
        let mut stack = vec![root];
        while let Some(i) = stack.pop() {
            order.push(i);
            if let Some(c) = self.arena.nodes[i as usize].children() {
                stack.extend([c, c + 1]);
            }
        }
        for &i in order.iter().rev() {
            let node = &self.arena.nodes[i as usize];
            let b = match &node.kind {
                NodeKind::Leaf { refs, .. } => {
                    dir_bounds(refs.iter().filter_map(|r| store.ray(r.key)).map(|r| r.dir))
                }
                _ => match node.children() {
                    Some(c) => {
                        let (l, r) = (actual[c as usize], actual[c as usize + 1]);
                        (l.0.min(r.0), l.1.max(r.1))
                    }
                    None => dir_bounds([]),
                },
            };
            let holds =
                |lo: Vec3, hi: Vec3| lo.cmpge(node.dir_min).all() && hi.cmple(node.dir_max).all();
            if b.0.x <= b.1.x && !holds(b.0, b.1) {
                return Err(format!("node {i}: direction bounds miss a ray below it"));
            }
            actual[i as usize] = b;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::color::Rgb;
    use crate::math::{Aabb, Vec3};
    use crate::paths::{PathStore, StoredRay};
    use crate::raymap::node::NodeKind;
    use crate::raymap::{RayMap, RayMapSettings};

    fn map() -> (PathStore, RayMap) {
        let mut store = PathStore::default();
        let rays: Vec<StoredRay> = (0..100)
            .map(|i| {
                let f = i as f32;
                StoredRay::new(
                    Vec3::new((f * 0.37) % 1.0, (f * 0.61) % 1.0, (f * 0.83) % 1.0),
                    Vec3::new((f * 0.9).cos(), (f * 0.3).sin(), 0.5).normalize(),
                    0.3,
                    Rgb::WHITE,
                )
            })
            .collect();
        store.push_path(0, rays);
        let settings = RayMapSettings {
            max_leaf_rays: 4,
            ..RayMapSettings::default()
        };
        let m = RayMap::build_eager(&store, Aabb::new(Vec3::ZERO, Vec3::ONE), settings);
        (store, m)
    }

    #[test]
    fn a_missing_reference_is_reported() {
        let (store, mut m) = map();
        m.validate(&store).unwrap();
        let leaf = m
            .arena
            .nodes
            .iter_mut()
            .find(|n| matches!(&n.kind, NodeKind::Leaf { refs, .. } if !refs.is_empty()));
        if let Some(n) = leaf
            && let NodeKind::Leaf { refs, .. } = &mut n.kind
        {
            refs.pop();
        }
        m.ref_total -= 1;
        assert!(m.validate(&store).is_err());
    }

    #[test]
    fn a_stale_segment_copy_is_reported() {
        let (store, mut m) = map();
        let leaf = m
            .arena
            .nodes
            .iter_mut()
            .find(|n| matches!(&n.kind, NodeKind::Leaf { refs, .. } if !refs.is_empty()));
        if let Some(n) = leaf
            && let NodeKind::Leaf { refs, .. } = &mut n.kind
        {
            refs[0].seg.t1 *= 0.5;
        }
        assert!(m.validate(&store).unwrap_err().contains("copy"));
    }

    #[test]
    fn wrong_accounting_and_bad_direction_bounds_are_reported() {
        let (store, mut m) = map();
        m.ref_total += 1;
        assert!(m.validate(&store).is_err());
        m.ref_total -= 1;
        m.arena.nodes[0].dir_max = Vec3::ZERO;
        assert!(m.validate(&store).is_err());
    }
}
