//! Linear scans over every live ray: the reference the tree's answers must equal.
//!
//! They score rays with the same functions the tree uses, so they check traversal,
//! pruning, lazy splits, budgets and deduplication (the test suite also compares the tree
//! with an independent double-precision oracle).

use slotmap::Key;

use super::{KnnQuery, Neighbor, RayMap};
use crate::paths::PathStore;

impl RayMap {
    /// The k nearest rays by scanning every live ray of `store`, ordered by
    /// (distance, key) exactly as [`RayMap::knn`] orders its answer.
    pub fn knn_brute_force(&self, store: &PathStore, q: &KnnQuery, out: &mut Vec<Neighbor>) {
        out.clear();
        for (key, ray) in store.rays() {
            if let Some(d) = self.knn_score(ray, q)
                && d <= q.max_distance
            {
                out.push(Neighbor { key, distance: d });
            }
        }
        out.sort_by(|a, b| {
            a.distance
                .total_cmp(&b.distance)
                .then(a.key.data().as_ffi().cmp(&b.key.data().as_ffi()))
        });
        out.truncate(q.k);
    }
}
