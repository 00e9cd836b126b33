//! Random numbers and sampling warps.
//!
//! Every random number in raymap comes from [`CounterRng`], a counter-based generator keyed
//! by (seed, stream, bounce): the numbers a photon path or a pixel sample sees depend only
//! on its key, never on thread scheduling or on what other paths did.

mod distribution;
mod rng;
mod warp;

pub use distribution::Distribution1D;
pub use rng::{CounterRng, Domain};
pub use warp::*;
