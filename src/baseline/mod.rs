//! Baselines for the ray map: the classic photon map over photon hits (Jensen 2001) and the
//! ray cache of Lastra et al. (2002), behind one query trait ([`NeighbourSearch`]) that
//! the ray map implements too (through [`RayMapSearch`]), so benchmarks and estimators can
//! run all three through the same code.
//!
//! | structure | indexes | kNN ranks by | range region |
//! |---|---|---|---|
//! | [`PhotonMap`] ([`JensenPhotonMap`], [`KiddoPhotonMap`]) | ray end points on surfaces | Euclidean distance to the hit point | ball of radius r |
//! | [`RayCache`] | ray segments, in ≤ 64 LRU spheres | the query's [`Metric`](crate::raymap::Metric) | disc |
//! | [`RayMapSearch`] ([`RayMap`](crate::raymap::RayMap)) | ray segments, lazy kd-tree | the query's metric | disc |
//!
//! All three apply the front-side rule (a ray or photon counts only if `d·n < 0`) during
//! the search and agree with a brute-force scan. Lengths are in metres throughout.

mod jensen;
mod kiddo_map;
mod photon_map;
mod ray_cache;
mod search;

pub use jensen::JensenPhotonMap;
pub use kiddo_map::KiddoPhotonMap;
pub use photon_map::{Photon, PhotonMap, PhotonMapKind, PhotonScratch, collect_photons};
pub use ray_cache::{RayCache, RayCacheSettings, RayCacheStats};
pub use search::{NeighbourSearch, PhotonMapSearch, RayMapSearch};
