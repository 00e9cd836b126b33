//! Linear scans over every live ray: the reference the tree's answers must equal.
//!
//! They score rays with the same functions the tree uses, so they check traversal,
//! pruning, lazy splits, budgets and deduplication (the test suite also compares the tree
//! with an independent double-precision oracle).

use slotmap::Key;

use super::knn::tie_key;
use super::{KnnQuery, Neighbor, RayMap};
use crate::paths::PathStore;

impl RayMap {
    /// The k nearest rays by scanning every live ray of `store`, ordered by (distance,
    /// hash of the ray's origin and direction, key) exactly as [`RayMap::knn`] orders its
    /// answer.
    pub fn knn_brute_force(&self, store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>) {
        out.clear();
        let mut found: Vec<(f32, u32, u64, Neighbor)> = Vec::new();
        for (key, ray) in store.rays() {
            if let Some(d) = self.knn_score(ray, q)
                && d <= q.max_distance
            {
                let tie = tie_key(ray.origin, ray.dir);
                found.push((d, tie, key.data().as_ffi(), Neighbor { key, distance: d }));
            }
        }
        found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        out.extend(found.iter().take(q.k).map(|f| f.3));
    }
}
