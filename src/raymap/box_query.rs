//! Box queries: every ray whose indexed segment meets an axis-aligned box, as keys only
//! (the form invalidation of moving objects wants). Same traversal as `range.rs` with the
//! [`Domain::Box`] domain.

use super::RayMap;
use super::build::{Frozen, Lazy};
use super::range::{Domain, RangeQuery, range_search};
use super::scratch::QueryScratch;
use crate::math::Aabb;
use crate::paths::{PathStore, RayKey};

impl RayMap {
    /// Keys of every ray whose indexed segment meets the closed box `aabb` (metres) into
    /// `out` (cleared; unordered). Splits the leaves the query reaches as needed. Parts of
    /// rays outside the root box are not indexed, so they are never found.
    pub fn rays_in_box(
        &mut self,
        store: &PathStore,
        aabb: Aabb,
        scratch: &mut QueryScratch,
        out: &mut Vec<RayKey>,
    ) {
        out.clear();
        let q = RangeQuery::new(Domain::Box { aabb });
        range_search(&mut Lazy::begin(self), store, &q, scratch, |k, _| {
            out.push(k)
        });
    }

    /// Like [`RayMap::rays_in_box`] without modifying the map.
    pub fn rays_in_box_frozen(
        &self,
        store: &PathStore,
        aabb: Aabb,
        scratch: &mut QueryScratch,
        out: &mut Vec<RayKey>,
    ) {
        out.clear();
        let q = RangeQuery::new(Domain::Box { aabb });
        range_search(&mut Frozen(self), store, &q, scratch, |k, _| out.push(k));
    }
}
