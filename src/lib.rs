//! # raymap
//!
//! A global-illumination engine that keeps photon paths as sequences of rays and answers
//! ray-proximity queries over them with a lazily built kd-tree (a *ray map*).
//!
//! ## Conventions
//! - Lengths in metres, angles in radians, time in seconds; right-handed, +Y up (as glTF).
//! - Cameras look down their node's −Z axis.
//! - Colour is linear RGB with Rec.709 primaries; radiance in W·sr⁻¹·m⁻² per channel,
//!   power (flux) in W per channel.
//! - Transforms are named for both frames: `world_from_object` maps object-space points
//!   into world space.
//! - BSDF directions `wo` (towards the viewer) and `wi` (towards the light) both point away
//!   from the surface and are unit length.
//!
//! ## Pipeline
//! `load` (glTF) → [`scene::Scene`] → [`accel::SceneAccel`] (two-level BVH) →
//! [`render`] (reference path tracer) → [`image`] (EXR / PNG); photon paths
//! ([`photon`] → [`paths::PathStore`]) indexed by the ray map ([`raymap`]); [`anim`]
//! changes a scene over time (glTF animations, `animations/*.json` files); edits of a live
//! scene are brought up to date incrementally by [`dynamic`] behind the [`engine::Engine`]
//! facade.
#![warn(missing_docs)]

pub mod accel;
pub mod anim;
pub mod baseline;
pub mod color;
pub mod dynamic;
pub mod engine;
pub mod error;
pub mod estimate;
pub mod frame_cache;
pub mod image;
pub mod load;
pub mod math;
pub mod paths;
pub mod photon;
pub mod raymap;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod shading;

pub use engine::{Engine, EngineSettings};
pub use error::{Error, Result};
