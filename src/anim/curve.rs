//! Keyframe curves: validation of key times and values, and sampling with glTF's STEP,
//! LINEAR and CUBICSPLINE semantics.

use crate::math::Quat;
use crate::scene::Interpolation;

/// Most numbers per key (a quaternion).
pub(crate) const MAX_WIDTH: usize = 4;

/// Keyframes of one value with `width` numbers per key, validated: at least one key, key
/// times finite and strictly increasing, every number finite.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Curve {
    interpolation: Interpolation,
    /// Key times, seconds.
    times: Vec<f32>,
    /// `width` numbers per key; for cubic splines `3 × width` per key: in-tangent, value,
    /// out-tangent (tangents in value units per second).
    values: Vec<f32>,
    width: usize,
}

/// Where a time falls on the keys.
enum Span {
    /// On key k (or clamped to it, before the first or after the last key).
    Key(usize),
    /// Between keys k and k + 1, at fraction `s` ∈ (0, 1) of an interval of `dt` seconds.
    Between { k: usize, s: f32, dt: f32 },
}

impl Curve {
    /// Validates the keys. Errors are messages naming the offending key.
    pub(crate) fn new(
        interpolation: Interpolation,
        times: Vec<f32>,
        values: Vec<f32>,
        width: usize,
    ) -> Result<Self, String> {
        debug_assert!((1..=MAX_WIDTH).contains(&width));
        // Check the key times.
        if times.is_empty() {
            return Err("no keys".into());
        }
        if let Some(k) = times.iter().position(|t| !t.is_finite()) {
            return Err(format!("key {k}: time {} s is not finite", times[k]));
        }
        if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
            return Err(format!(
                "key {}: time {} s is not after key {k} at {} s (key times must strictly \
                 increase, without duplicates)",
                k + 1,
                times[k + 1],
                times[k]
            ));
        }
        // Check the value count and the values.
        let per_key = match interpolation {
            Interpolation::CubicSpline => 3 * width,
            Interpolation::Step | Interpolation::Linear => width,
        };
        let expected = times.len() * per_key;
        if values.len() != expected {
            let cubic = if interpolation == Interpolation::CubicSpline {
                " × 3 (in-tangent, value, out-tangent)"
            } else {
                ""
            };
            return Err(format!(
                "{} output numbers, expected {expected} ({} keys × {width} components{cubic})",
                values.len(),
                times.len()
            ));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "key {}: output value {} is not finite",
                i / per_key,
                values[i]
            ));
        }
        Ok(Curve {
            interpolation,
            times,
            values,
            width,
        })
    }

    /// Normalises every key value as a quaternion (x, y, z, w), for rotation curves;
    /// tangents are left as they are. A zero quaternion is an error.
    pub(crate) fn normalize_rotation_keys(&mut self) -> Result<(), String> {
        debug_assert_eq!(self.width, 4);
        for k in 0..self.times.len() {
            let at = self.value_offset(k);
            let q = Quat::from_slice(&self.values[at..at + 4]);
            let len = q.length();
            if !(len > 1e-12 && len.is_finite()) {
                let why = if len.is_finite() {
                    "zero length"
                } else {
                    "its length overflows"
                };
                return Err(format!(
                    "key {k}: rotation {:?} is not a valid quaternion ({why})",
                    q.to_array()
                ));
            }
            q.normalize().write_to_slice(&mut self.values[at..at + 4]);
        }
        Ok(())
    }

    /// First and last key time, seconds.
    pub(crate) fn time_range(&self) -> [f32; 2] {
        [self.times[0], self.times[self.times.len() - 1]]
    }

    /// Start of key k's value in `values`.
    fn value_offset(&self, k: usize) -> usize {
        match self.interpolation {
            Interpolation::CubicSpline => (3 * k + 1) * self.width,
            Interpolation::Step | Interpolation::Linear => k * self.width,
        }
    }

    fn key(&self, k: usize) -> &[f32] {
        let at = self.value_offset(k);
        &self.values[at..at + self.width]
    }

    /// In-tangent of key k (cubic splines only).
    fn in_tangent(&self, k: usize) -> &[f32] {
        let at = 3 * k * self.width;
        &self.values[at..at + self.width]
    }

    /// Out-tangent of key k (cubic splines only).
    fn out_tangent(&self, k: usize) -> &[f32] {
        let at = (3 * k + 2) * self.width;
        &self.values[at..at + self.width]
    }

    fn locate(&self, t: f32) -> Span {
        let last = self.times.len() - 1;
        // Hold the end values outside the keys (NaN times hold the first key).
        if t.is_nan() || t <= self.times[0] {
            return Span::Key(0);
        }
        if t >= self.times[last] {
            return Span::Key(last);
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        if self.times[k] == t {
            return Span::Key(k);
        }
        let dt = self.times[k + 1] - self.times[k];
        Span::Between {
            k,
            s: (t - self.times[k]) / dt,
            dt,
        }
    }

    /// The value at time `t` (seconds); the first `width` numbers are used. Before the
    /// first key and after the last the end values hold; on a key its value is returned
    /// exactly.
    pub(crate) fn sample(&self, t: f32) -> [f32; MAX_WIDTH] {
        let mut out = [0.0; MAX_WIDTH];
        let w = self.width;
        match self.locate(t) {
            Span::Key(k) => out[..w].copy_from_slice(self.key(k)),
            Span::Between { k, s, dt } => match self.interpolation {
                Interpolation::Step => out[..w].copy_from_slice(self.key(k)),
                Interpolation::Linear => {
                    let (a, b) = (self.key(k), self.key(k + 1));
                    for c in 0..w {
                        out[c] = a[c] * (1.0 - s) + b[c] * s;
                    }
                }
                Interpolation::CubicSpline => self.hermite(k, s, dt, &mut out),
            },
        }
        out
    }

    /// glTF's cubic spline between keys k and k + 1 at fraction `s`: tangents are scaled
    /// by the key interval `dt` (they are derivatives per second).
    fn hermite(&self, k: usize, s: f32, dt: f32, out: &mut [f32; MAX_WIDTH]) {
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let (v0, b0) = (self.key(k), self.out_tangent(k));
        let (v1, a1) = (self.key(k + 1), self.in_tangent(k + 1));
        for c in 0..self.width {
            out[c] = h00 * v0[c] + h10 * dt * b0[c] + h01 * v1[c] + h11 * dt * a1[c];
        }
    }

    /// The rotation at time `t` (seconds), unit length: STEP holds the previous key,
    /// LINEAR is shortest-path slerp, CUBICSPLINE the normalised cubic of the components.
    pub(crate) fn sample_rotation(&self, t: f32) -> Quat {
        debug_assert_eq!(self.width, 4);
        let quat = |v: &[f32]| Quat::from_slice(v);
        match self.locate(t) {
            Span::Key(k) => quat(self.key(k)),
            Span::Between { k, s, dt } => match self.interpolation {
                Interpolation::Step => quat(self.key(k)),
                Interpolation::Linear => slerp(quat(self.key(k)), quat(self.key(k + 1)), s),
                Interpolation::CubicSpline => {
                    let mut out = [0.0; MAX_WIDTH];
                    self.hermite(k, s, dt, &mut out);
                    // A cubic through opposite keys can pass through zero: hold the key.
                    unit_or(Quat::from_array(out), quat(self.key(k)))
                }
            },
        }
    }
}

/// Spherical linear interpolation from unit quaternion `a` (s = 0) to `b` (s = 1) along
/// the shorter arc; the result is unit length.
#[must_use]
pub(crate) fn slerp(a: Quat, b: Quat, s: f32) -> Quat {
    // q and −q are the same rotation: flip b onto a's hemisphere for the short way.
    let mut d = a.dot(b);
    let b = if d < 0.0 {
        d = -d;
        -b
    } else {
        b
    };
    // Nearly parallel: the sine ratio loses precision, and lerp is as good.
    if d > 0.9995 {
        return (a * (1.0 - s) + b * s).normalize();
    }
    let theta = d.min(1.0).acos();
    let sin = theta.sin();
    let wa = ((1.0 - s) * theta).sin() / sin;
    let wb = (s * theta).sin() / sin;
    (a * wa + b * wb).normalize()
}

/// `q` normalised, or `fallback` when `q` has (nearly) zero length.
fn unit_or(q: Quat, fallback: Quat) -> Quat {
    let len = q.length();
    if len > 1e-12 && len.is_finite() {
        q * (1.0 / len)
    } else {
        fallback
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    fn linear(times: &[f32], values: &[f32], width: usize) -> Curve {
        Curve::new(
            Interpolation::Linear,
            times.to_vec(),
            values.to_vec(),
            width,
        )
        .unwrap()
    }

    #[test]
    fn linear_at_and_between_keys() {
        let c = linear(&[0.0, 1.0, 3.0], &[0.0, 10.0, 20.0, 30.0, -5.0, 0.0], 2);
        assert_eq!(c.sample(0.0)[..2], [0.0, 10.0]);
        assert_eq!(c.sample(1.0)[..2], [20.0, 30.0]);
        assert_eq!(c.sample(3.0)[..2], [-5.0, 0.0]);
        assert_eq!(c.sample(0.5)[..2], [10.0, 20.0]);
        assert_eq!(c.sample(2.0)[..2], [7.5, 15.0]);
        // Outside the keys the end values hold.
        assert_eq!(c.sample(-1.0)[..2], [0.0, 10.0]);
        assert_eq!(c.sample(9.0)[..2], [-5.0, 0.0]);
        assert_eq!(c.sample(f32::NAN)[..2], [0.0, 10.0]);
    }

    #[test]
    fn step_holds_the_previous_key() {
        let c = Curve::new(
            Interpolation::Step,
            vec![0.0, 1.0, 2.0],
            vec![1.0, 2.0, 3.0],
            1,
        )
        .unwrap();
        assert_eq!(c.sample(0.0)[0], 1.0);
        assert_eq!(c.sample(0.999)[0], 1.0);
        assert_eq!(c.sample(1.0)[0], 2.0);
        assert_eq!(c.sample(1.5)[0], 2.0);
        assert_eq!(c.sample(2.5)[0], 3.0);
    }

    #[test]
    fn cubic_spline_matches_the_hermite_formula() {
        // Keys (t, v, in, out): (1, 2, 9, 4) and (3, 6, -2, 9); interval 2 s.
        let c = Curve::new(
            Interpolation::CubicSpline,
            vec![1.0, 3.0],
            vec![9.0, 2.0, 4.0, -2.0, 6.0, 9.0],
            1,
        )
        .unwrap();
        assert_eq!(c.sample(1.0)[0], 2.0);
        assert_eq!(c.sample(3.0)[0], 6.0);
        // s = 0.5: h00 = h01 = 0.5, h10 = 0.125, h11 = −0.125.
        let expected = 0.5 * 2.0 + 0.125 * 2.0 * 4.0 + 0.5 * 6.0 - 0.125 * 2.0 * -2.0;
        assert!((c.sample(2.0)[0] - expected).abs() < 1e-6);
        // The slope at a key is its tangent (per second), not per interval.
        let h = 1e-3;
        let slope = (c.sample(1.0 + h)[0] - c.sample(1.0)[0]) / h;
        assert!((slope - 4.0).abs() < 0.02, "{slope}");
        let slope = (c.sample(3.0)[0] - c.sample(3.0 - h)[0]) / h;
        assert!((slope + 2.0).abs() < 0.02, "{slope}");
    }

    #[test]
    fn cubic_spline_with_matching_tangents_is_linear() {
        // Tangents equal to the secant slope reproduce the straight line.
        let c = Curve::new(
            Interpolation::CubicSpline,
            vec![0.0, 2.0],
            vec![3.0, 0.0, 3.0, 3.0, 6.0, 3.0],
            1,
        )
        .unwrap();
        for t in [0.25f32, 0.5, 1.0, 1.7] {
            assert!((c.sample(t)[0] - 3.0 * t).abs() < 1e-5, "{t}");
        }
    }

    #[test]
    fn validation_errors_name_the_problem() {
        let e = Curve::new(Interpolation::Linear, vec![0.0, 1.0, 1.0], vec![0.0; 3], 1);
        assert!(e.unwrap_err().contains("strictly increase"));
        let e = Curve::new(Interpolation::Linear, vec![0.0, f32::NAN], vec![0.0; 2], 1);
        assert!(e.unwrap_err().contains("not finite"));
        let e = Curve::new(Interpolation::Linear, vec![0.0, 1.0], vec![0.0; 5], 3);
        assert!(e.unwrap_err().contains("expected 6"));
        let e = Curve::new(Interpolation::CubicSpline, vec![0.0, 1.0], vec![0.0; 6], 3);
        assert!(e.unwrap_err().contains("expected 18"));
        let e = Curve::new(Interpolation::Linear, vec![0.0], vec![f32::NAN], 1);
        assert!(e.unwrap_err().contains("not finite"));
        let e = Curve::new(Interpolation::Linear, vec![], vec![], 1);
        assert!(e.unwrap_err().contains("no keys"));
    }

    #[test]
    fn slerp_is_unit_and_takes_the_short_way() {
        let a = Quat::from_rotation_y(0.0);
        let b = Quat::from_rotation_y(1.0);
        // −b is the same rotation; slerp must still go the 1 rad way round.
        for end in [b, -b] {
            for s in [0.0f32, 0.25, 0.5, 0.75, 1.0] {
                let q = slerp(a, end, s);
                assert!((q.length() - 1.0).abs() < 1e-6);
                let angle = (q * Vec3::Z).x.atan2((q * Vec3::Z).z);
                assert!((angle - s).abs() < 1e-5, "s {s}: angle {angle}");
            }
        }
        // Nearly equal rotations go through the lerp branch.
        let c = Quat::from_rotation_y(1e-3);
        assert!((slerp(a, c, 0.5).length() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn rotation_curves_slerp_and_normalise() {
        let q0 = Quat::from_rotation_x(0.0);
        let q1 = Quat::from_rotation_x(2.0) * 3.0;
        let mut values = q0.to_array().to_vec();
        values.extend(q1.to_array());
        let mut c = linear(&[0.0, 2.0], &values, 4);
        c.normalize_rotation_keys().unwrap();
        let q = c.sample_rotation(1.0);
        assert!((q.length() - 1.0).abs() < 1e-6);
        assert!(q.abs_diff_eq(Quat::from_rotation_x(1.0), 1e-6), "{q}");
        assert!(
            c.sample_rotation(2.0)
                .abs_diff_eq(Quat::from_rotation_x(2.0), 1e-6)
        );
        // Cubic rotations are normalised too.
        let mut v = vec![0.0; 4];
        v.extend(q0.to_array());
        v.extend([0.0; 4]);
        v.extend([0.0; 4]);
        v.extend(Quat::from_rotation_x(2.0).to_array());
        v.extend([0.0; 4]);
        let c = Curve::new(Interpolation::CubicSpline, vec![0.0, 1.0], v, 4).unwrap();
        let q = c.sample_rotation(0.3);
        assert!((q.length() - 1.0).abs() < 1e-6);
        let zero = vec![0.0; 4];
        let mut bad = linear(&[0.0], &zero, 4);
        assert!(
            bad.normalize_rotation_keys()
                .unwrap_err()
                .contains("quaternion")
        );
    }
}
