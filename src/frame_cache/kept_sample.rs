//! What a frame keeps of each pixel sample, so the next frame recomputes only the terms an
//! edit reached.

use super::exact_sum::ExactSum;
use crate::color::Rgb;
use crate::math::Vec3;

/// The camera side of one pixel sample, 128 bytes: its first diffuse point, the terms of its
/// radiance, and the regions its density estimates gathered from.
///
/// Radiance = `emitted + direct + weight × (caustic + global)`, where `global` is the
/// exact sum of the indirect rays counted within `radius`, divided by π·radius².
#[derive(Debug, Default)]
#[repr(C)]
pub(crate) struct KeptSample {
    /// The indirect estimate's ray sum, units of the frame's quantum (each ray's power ×
    /// the estimator's per-ray weight).
    pub global: ExactSum,
    /// The first diffuse point, metres (unused without [`HIT`]).
    pub p: Vec3,
    /// Its unit normal on the side of the viewer.
    pub n: Vec3,
    /// Chain throughput × the diffuse BSDF value there, sr⁻¹.
    pub weight: Rgb,
    /// Emission seen along the camera path, W·sr⁻¹·m⁻².
    pub emitted: Rgb,
    /// Direct light by the shadow ray, times the chain throughput, W·sr⁻¹·m⁻².
    pub direct: Rgb,
    /// The caustic irradiance, W·m⁻².
    pub caustic: Rgb,
    /// Where the shadow ray ends (the sampled light point), or its direction with
    /// [`SHADOW_TO_INFINITY`], metres.
    pub shadow_end: Vec3,
    /// The indirect estimate's radius, metres (0: no estimate).
    pub radius: f32,
    /// The caustic estimate's reach: the k-th caustic ray's score, or its radius cap when
    /// fewer rays lie within it, metres. A changed caustic ray scoring at most this
    /// changes the estimate.
    pub caustic_reach: f32,
    /// Material of the diffuse point (or, with [`MET_SURFACE`], of the first surface met).
    pub material: u32,
    /// [`HIT`], [`CHAIN`], [`SHADOW_RAY`], [`SHADOW_TO_INFINITY`], [`MET_SURFACE`].
    pub flags: u32,
}

const _: () = assert!(std::mem::size_of::<KeptSample>() <= 128);

/// The camera path found a diffuse point.
pub(crate) const HIT: u32 = 1;
/// The camera path bounced off a specular surface (its later segments are not kept, so
/// any geometric or material edit re-traces it).
pub(crate) const CHAIN: u32 = 2;
/// A shadow ray was cast (its result decides `direct`).
pub(crate) const SHADOW_RAY: u32 = 4;
/// The shadow ray is unbounded (a directional light); `shadow_end` is its direction.
pub(crate) const SHADOW_TO_INFINITY: u32 = 8;
/// The camera path met a surface but found no diffuse point there (a black or purely
/// specular first surface it stopped at); `material` is that surface's, so that an edit of
/// it re-traces the sample.
pub(crate) const MET_SURFACE: u32 = 16;

impl KeptSample {
    /// The sample's radiance, W·sr⁻¹·m⁻², from its terms and the global estimate `global`
    /// (W·m⁻²).
    #[inline]
    #[must_use]
    pub fn radiance(&self, global: Rgb) -> Rgb {
        let mut l = self.emitted + self.direct;
        if self.flags & HIT != 0 {
            l += self.weight * (self.caustic + global);
        }
        l
    }

    /// True when the camera path found a diffuse point.
    #[inline]
    #[must_use]
    pub fn hit(&self) -> bool {
        self.flags & HIT != 0
    }
}
