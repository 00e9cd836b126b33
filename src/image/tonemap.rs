//! Display transform for 8-bit output: exposure, tone map, sRGB encoding.
//!
//! Input is linear RGB radiance (W·sr⁻¹·m⁻² per channel); output is sRGB-encoded 8-bit.
//! The pipeline, per channel `c`:
//! 1. non-finite `c` → 0;
//! 2. exposure: `c · 2^exposure_ev`; negative (and NaN) results → 0;
//! 3. tone map `c` → `[0, 1]` ([`ToneMap`]);
//! 4. sRGB OETF ([`srgb_oetf`]) and rounding to 0‥255.

use serde::{Deserialize, Serialize};

/// Tone-mapping operator applied per channel to exposed linear radiance `c ≥ 0`
/// (W·sr⁻¹·m⁻² scaled by the exposure; 1.0 maps to display white for [`ToneMap::Clamp`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToneMap {
    /// `min(c, 1)`: clip to `[0, 1]`, like most renderers' LDR output (the default).
    #[default]
    Clamp,
    /// Reinhard: `c / (1 + c)`.
    Reinhard,
    /// ACES filmic curve, Narkowicz's fit:
    /// `clamp(c (2.51 c + 0.03) / (c (2.43 c + 0.59) + 0.14), 0, 1)`.
    /// Applied to `c` as is, without the 0.6 pre-exposure of the original post
    /// (set `exposure_ev = log2(0.6) ≈ −0.737` to reproduce it).
    Aces,
}

impl ToneMap {
    /// Maps one exposed linear channel value `c` (W·sr⁻¹·m⁻² × 2^ev) to `[0, 1]`;
    /// negative and NaN input give 0, `+∞` gives 1.
    pub fn apply(self, c: f64) -> f64 {
        // `!(c > 0)` also catches NaN; huge values saturate every curve, so cap them to
        // keep the rational ACES fit finite.
        let c = if c > 0.0 { c.min(1e30) } else { 0.0 };
        let v = match self {
            ToneMap::Clamp => c,
            ToneMap::Reinhard => c / (1.0 + c),
            ToneMap::Aces => (c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14),
        };
        v.clamp(0.0, 1.0)
    }
}

/// How to turn linear radiance (W·sr⁻¹·m⁻² per channel) into 8-bit display values.
/// Ignored by the EXR writer, which stores radiance unchanged.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ToneMapOptions {
    /// Exposure in stops: radiance is multiplied by `2^exposure_ev` before tone mapping
    /// (0 = unchanged).
    pub exposure_ev: f32,
    /// Tone-mapping operator applied after exposure.
    pub tone_map: ToneMap,
}

impl ToneMapOptions {
    /// Maps one linear channel value (W·sr⁻¹·m⁻²) to an 8-bit sRGB code value:
    /// non-finite → 0, exposure, tone map, [`srgb_oetf`], round to nearest.
    pub fn encode(&self, c: f32) -> u8 {
        let c = if c.is_finite() { f64::from(c) } else { 0.0 };
        let scale = f64::from(self.exposure_ev).exp2();
        let v = srgb_oetf(self.tone_map.apply(c * scale));
        // v is in [0, 1], so the rounded value is in [0, 255].
        (v * 255.0).round().clamp(0.0, 255.0) as u8
    }

    /// Encodes a linear RGB pixel (W·sr⁻¹·m⁻² per channel) with [`Self::encode`].
    pub fn encode_rgb(&self, rgb: [f32; 3]) -> [u8; 3] {
        rgb.map(|c| self.encode(c))
    }
}

/// sRGB opto-electronic transfer function (IEC 61966-2-1) for a display-linear value
/// `v` in `[0, 1]` (dimensionless): `12.92 v` for `v ≤ 0.0031308`, else
/// `1.055 v^(1/2.4) − 0.055`.
pub fn srgb_oetf(v: f64) -> f64 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_is_default_and_clips() {
        let o = ToneMapOptions::default();
        assert_eq!(o.tone_map, ToneMap::Clamp);
        assert_eq!(o.encode(0.0), 0);
        assert_eq!(o.encode(1.0), 255);
        assert_eq!(o.encode(7.5), 255);
        assert_eq!(o.encode(-3.0), 0);
    }

    #[test]
    fn non_finite_is_black() {
        for tm in [ToneMap::Clamp, ToneMap::Reinhard, ToneMap::Aces] {
            let o = ToneMapOptions {
                exposure_ev: 0.0,
                tone_map: tm,
            };
            assert_eq!(o.encode(f32::NAN), 0);
            assert_eq!(o.encode(f32::INFINITY), 0);
            assert_eq!(o.encode(f32::NEG_INFINITY), 0);
        }
    }

    #[test]
    fn srgb_known_values() {
        assert_eq!(srgb_oetf(0.0), 0.0);
        assert!((srgb_oetf(1.0) - 1.0).abs() < 1e-12);
        // 18% grey → ~0.4613 → code 118
        assert!((srgb_oetf(0.18) - 0.461_356).abs() < 1e-5);
        assert_eq!(ToneMapOptions::default().encode(0.18), 118);
        // continuity at the knee
        let k = 0.003_130_8;
        assert!((12.92 * k - (1.055 * f64::powf(k, 1.0 / 2.4) - 0.055)).abs() < 1e-6);
    }

    #[test]
    fn exposure_doubles_per_stop() {
        let o = ToneMapOptions {
            exposure_ev: 1.0,
            tone_map: ToneMap::Clamp,
        };
        assert_eq!(o.encode(0.09), ToneMapOptions::default().encode(0.18));
        assert_eq!(o.encode(0.5), 255);
    }

    #[test]
    fn reinhard_and_aces_formulas() {
        assert!((ToneMap::Reinhard.apply(1.0) - 0.5).abs() < 1e-12);
        assert!((ToneMap::Reinhard.apply(3.0) - 0.75).abs() < 1e-12);
        assert_eq!(ToneMap::Reinhard.apply(f64::INFINITY), 1.0);
        let x: f64 = 0.5;
        let want = (x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14);
        assert!((ToneMap::Aces.apply(x) - want).abs() < 1e-12);
        assert_eq!(ToneMap::Aces.apply(0.0), 0.0);
        assert_eq!(ToneMap::Aces.apply(1e6), 1.0);
        assert_eq!(ToneMap::Aces.apply(f64::INFINITY), 1.0);
        assert_eq!(ToneMap::Aces.apply(f64::NAN), 0.0);
    }

    #[test]
    fn curves_are_monotone() {
        for tm in [ToneMap::Clamp, ToneMap::Reinhard, ToneMap::Aces] {
            let mut prev = 0.0;
            for i in 0..2000 {
                let v = tm.apply(f64::from(i) * 0.01);
                assert!(v >= prev, "{tm:?} at {i}");
                prev = v;
            }
        }
    }

    #[test]
    fn options_serde_snake_case() {
        let o = ToneMapOptions {
            exposure_ev: -1.5,
            tone_map: ToneMap::Aces,
        };
        let s = serde_json::to_string(&o).unwrap();
        assert_eq!(s, r#"{"exposure_ev":-1.5,"tone_map":"aces"}"#);
        let back: ToneMapOptions = serde_json::from_str(&s).unwrap();
        assert_eq!(back, o);
    }
}
