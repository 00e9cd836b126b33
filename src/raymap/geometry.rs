//! Ray–domain tests, metric distances and node lower bounds.
//!
//! Every length is in metres. A ray is seen here as a [`Seg`]: origin, unit direction and
//! the *indexed interval* `[t0, t1]` of its parameter (the part of `[0, length + extension]`
//! inside the map's root box, see [`super::RayMap::indexed_interval`]). All query semantics
//! are defined on that interval, so the tree and a brute-force scan agree exactly.

use glam::BVec4A;

use crate::math::{Aabb, Vec3, Vec4};
use crate::paths::StoredRay;

/// Direction components smaller than this are treated as parallel to the slab (the ray
/// moves less than 1e-30 m per metre along that axis).
pub(crate) const PARALLEL: f32 = 1e-30;

/// `a · b` summed in a fixed order (x, y, z) without fused multiply-add, so that the
/// direction-box bound in [`dir_box_all_back`] is provably monotone against it.
#[inline]
#[must_use]
pub(crate) fn dot3(a: Vec3, b: Vec3) -> f32 {
    a.x * b.x + a.y * b.y + a.z * b.z
}

/// Clips the parameter interval `[t0, t1]` of the ray `o + t·d` against the closed box `b`;
/// `None` when the clipped interval is empty.
#[inline]
#[must_use]
pub(crate) fn clip_interval(o: Vec3, d: Vec3, t0: f32, t1: f32, b: &Aabb) -> Option<(f32, f32)> {
    // Every axis is clipped, with selects rather than early exits: the interval only
    // shrinks, so it ends empty exactly when an axis emptied it, with the same bounds
    // otherwise. Scans over many segments (box queries, splits, patches) mispredict far
    // less without a branch per axis.
    let (mut t0, mut t1) = (t0, t1);
    let mut outside = false;
    for a in 0..3 {
        let (oa, da, lo, hi) = (o[a], d[a], b.min[a], b.max[a]);
        let parallel = da.abs() < PARALLEL;
        outside |= parallel & ((oa < lo) | (oa > hi));
        let inv = 1.0 / if parallel { 1.0 } else { da };
        let (ta, tb) = ((lo - oa) * inv, (hi - oa) * inv);
        let swap = ta > tb;
        let (tn, tf) = match (parallel, swap) {
            (true, _) => (f32::NEG_INFINITY, f32::INFINITY),
            (false, false) => (ta, tb),
            (false, true) => (tb, ta),
        };
        t0 = t0.max(tn);
        t1 = t1.min(tf);
    }
    (!outside & (t0 <= t1)).then_some((t0, t1))
}

/// Four segments, component by component in `Vec4` lanes: what the four-at-a-time tests
/// of box and kNN scans compute on.
pub(crate) struct SegLanes {
    /// Origin x, y, z.
    pub o: [Vec4; 3],
    /// Direction x, y, z.
    pub d: [Vec4; 3],
    /// Start of the indexed interval.
    pub t0: Vec4,
    /// End of the indexed interval.
    pub t1: Vec4,
}

impl SegLanes {
    /// Segment `i` in lane `i`.
    #[inline(always)]
    pub(crate) fn new(segs: [&Seg; 4]) -> Self {
        let lanes = |f: fn(&Seg) -> f32| Vec4::new(f(segs[0]), f(segs[1]), f(segs[2]), f(segs[3]));
        SegLanes {
            o: [lanes(|s| s.o.x), lanes(|s| s.o.y), lanes(|s| s.o.z)],
            d: [lanes(|s| s.d.x), lanes(|s| s.d.y), lanes(|s| s.d.z)],
            t0: lanes(|s| s.t0),
            t1: lanes(|s| s.t1),
        }
    }
}

/// Four clips at once: lane `i` of the mask is set when [`Seg::clip`] of segment `i`
/// against `b` is `Some`, and then lane `i` of the vector is that clip's start. The
/// arithmetic of [`clip_interval`], operation for operation (box queries test many
/// segments against one box, most of which miss it).
#[inline(always)]
#[must_use]
pub(crate) fn clip4(segs: &SegLanes, b: &Aabb) -> (u32, Vec4) {
    let (mut t0, mut t1) = (segs.t0, segs.t1);
    let mut outside = BVec4A::splat(false);
    for a in 0..3 {
        let (oa, da) = (segs.o[a], segs.d[a]);
        let (lo, hi) = (Vec4::splat(b.min[a]), Vec4::splat(b.max[a]));
        let parallel = da.abs().cmplt(Vec4::splat(PARALLEL));
        outside |= parallel & (oa.cmplt(lo) | oa.cmpgt(hi));
        let inv = Vec4::ONE / Vec4::select(parallel, Vec4::ONE, da);
        let (ta, tb) = ((lo - oa) * inv, (hi - oa) * inv);
        let swap = ta.cmpgt(tb);
        let tn = Vec4::select(parallel, Vec4::NEG_INFINITY, Vec4::select(swap, tb, ta));
        let tf = Vec4::select(parallel, Vec4::INFINITY, Vec4::select(swap, ta, tb));
        t0 = t0.max(tn);
        t1 = t1.min(tf);
    }
    (!(outside | !t0.cmple(t1)).bitmask() & 0b1111, t0)
}

/// A ray restricted to its indexed interval: `o + t·d` for `t` in `[t0, t1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Seg {
    /// Origin, metres.
    pub o: Vec3,
    /// Unit direction.
    pub d: Vec3,
    /// Start of the indexed interval, metres along `d`.
    pub t0: f32,
    /// End of the indexed interval, metres along `d` (finite inside the map; `∞` for an
    /// escaping ray given no clip box).
    pub t1: f32,
}

impl Seg {
    /// The ray's indexed segment: `[0, length + extension]`, clipped to `clip` when given
    /// (exactly the ray map's `indexed_interval` when `clip` is its root box); `None` when
    /// the interval is empty.
    #[inline(always)]
    #[must_use]
    pub fn of(ray: &StoredRay, extension: f32, clip: Option<&Aabb>) -> Option<Seg> {
        let end = ray.length + extension;
        let (t0, t1) = match clip {
            None => (0.0, end),
            Some(b) => {
                if end.is_finite()
                    && b.contains(ray.origin)
                    && b.contains(ray.origin + ray.dir * end)
                {
                    (0.0, end)
                } else {
                    clip_interval(ray.origin, ray.dir, 0.0, end, b)?
                }
            }
        };
        Some(Seg {
            o: ray.origin,
            d: ray.dir,
            t0,
            t1,
        })
    }

    /// The point at parameter `t`.
    #[inline]
    #[must_use]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }

    /// The part of the interval inside the closed box `b`.
    #[inline]
    #[must_use]
    pub fn clip(&self, b: &Aabb) -> Option<(f32, f32)> {
        clip_interval(self.o, self.d, self.t0, self.t1, b)
    }

    /// True when the segment meets the closed box `b`.
    #[inline]
    #[must_use]
    pub fn overlaps(&self, b: &Aabb) -> bool {
        self.clip(b).is_some()
    }

    /// Distance from `x` to the closest point of the segment.
    #[inline]
    #[must_use]
    pub fn segment_distance(&self, x: Vec3) -> f32 {
        self.closest(x).0
    }

    /// Distance from `x` to the closest point of the segment, and that point's parameter.
    #[inline(always)]
    #[must_use]
    pub fn closest(&self, x: Vec3) -> (f32, f32) {
        let (d2, t) = self.closest_squared(x);
        (d2.sqrt(), t)
    }

    /// [`Seg::closest`] with the distance squared (its square root is that distance, bit
    /// for bit).
    #[inline(always)]
    #[must_use]
    pub fn closest_squared(&self, x: Vec3) -> (f32, f32) {
        let t = dot3(x - self.o, self.d).clamp(self.t0, self.t1);
        ((self.at(t) - x).length_squared(), t)
    }

    /// Distance from `x` to the supporting line and the foot's parameter, defined only when
    /// the foot of the perpendicular lies on the indexed interval (then the distance equals
    /// the segment distance).
    #[inline(always)]
    #[must_use]
    pub fn line_foot(&self, x: Vec3) -> Option<(f32, f32)> {
        let t = dot3(x - self.o, self.d);
        (t >= self.t0 && t <= self.t1).then(|| ((self.at(t) - x).length(), t))
    }

    /// Distance from `x` to where the ray crosses the plane through `x` with unit normal
    /// `n`, defined only when the crossing parameter lies on the indexed interval.
    #[inline]
    #[must_use]
    pub fn plane_distance(&self, x: Vec3, n: Vec3) -> Option<f32> {
        self.plane_crossing(x, n).map(|c| c.0)
    }

    /// [`Seg::plane_distance`] and the crossing's parameter.
    #[inline(always)]
    #[must_use]
    pub fn plane_crossing(&self, x: Vec3, n: Vec3) -> Option<(f32, f32)> {
        self.plane_crossing_squared(x, n)
            .map(|(d2, t)| (d2.sqrt(), t))
    }

    /// [`Seg::plane_crossing`] with the distance squared (its square root is that distance,
    /// bit for bit).
    #[inline(always)]
    #[must_use]
    pub fn plane_crossing_squared(&self, x: Vec3, n: Vec3) -> Option<(f32, f32)> {
        let dn = dot3(self.d, n);
        if dn == 0.0 {
            return None;
        }
        let t = dot3(x - self.o, n) / dn;
        (t >= self.t0 && t <= self.t1).then(|| ((self.at(t) - x).length_squared(), t))
    }

    /// The part of the interval on the front side of the plane through `x` with unit
    /// normal `n`, the closed half-space `(p − x)·n ≥ 0`; `None` when no part is. A
    /// half-ball neighbourhood measures only this part of a ray.
    #[inline]
    #[must_use]
    pub fn front_part(&self, x: Vec3, n: Vec3) -> Option<Seg> {
        let a = dot3(self.o - x, n);
        let b = dot3(self.d, n);
        let (mut ta, mut tb) = (self.t0, self.t1);
        if b == 0.0 {
            if a < 0.0 {
                return None;
            }
        } else {
            let tp = -a / b;
            if b > 0.0 {
                ta = ta.max(tp);
            } else {
                tb = tb.min(tp);
            }
            if ta > tb {
                return None;
            }
        }
        Some(Seg {
            t0: ta,
            t1: tb,
            ..*self
        })
    }
}

/// True when the front-side rule rejects a ray with unit direction `d` at a surface with
/// unit normal `n` (the ray does not arrive from the front, `d·n ≥ 0`).
#[inline]
#[must_use]
pub(crate) fn back_facing(d: Vec3, n: Vec3) -> bool {
    dot3(d, n) >= 0.0
}

/// `b` grown by `pad` on every side.
#[inline]
#[must_use]
pub(crate) fn padded(b: &Aabb, pad: f32) -> Aabb {
    Aabb::new(b.min - Vec3::splat(pad), b.max + Vec3::splat(pad))
}

/// Euclidean distance from `x` to the closed box `b` (0 inside); a lower bound of every
/// metric for any point of a ray inside `b`.
#[inline]
#[must_use]
pub(crate) fn box_distance(x: Vec3, b: &Aabb) -> f32 {
    let d = (b.min - x).max(x - b.max).max(Vec3::ZERO);
    d.length()
}

/// Range of `(p − x)·n` over the points `p` of box `b`, as `(min, max)`.
#[inline]
#[must_use]
fn plane_range(x: Vec3, n: Vec3, b: &Aabb) -> (f32, f32) {
    let lo = b.min - x;
    let hi = b.max - x;
    let mut min = 0.0;
    let mut max = 0.0;
    for a in 0..3 {
        let (p, q) = (lo[a] * n[a], hi[a] * n[a]);
        min += p.min(q);
        max += p.max(q);
    }
    (min, max)
}

/// True when the plane through `x` with normal `n` meets the closed box `b`.
#[inline]
#[must_use]
pub(crate) fn plane_meets_box(x: Vec3, n: Vec3, b: &Aabb) -> bool {
    let (min, max) = plane_range(x, n, b);
    min <= 0.0 && max >= 0.0
}

/// True when the whole box lies strictly behind the plane through `x` with normal `n`.
#[inline]
#[must_use]
pub(crate) fn box_behind(x: Vec3, n: Vec3, b: &Aabb) -> bool {
    plane_range(x, n, b).1 < 0.0
}

/// True when no direction in the box `[dmin, dmax]` has `d·n < 0`, i.e. the minimum of
/// `d·n` over the box is `≥ 0`, so a front-side query with normal `n` can skip it.
///
/// Each term `n_i·dmin_i` (or `n_i·dmax_i` for `n_i < 0`) is ≤ `n_i·d_i` after rounding,
/// and rounded sums are monotone, so the bound is exact against [`dot3`].
#[inline]
#[must_use]
pub(crate) fn dir_box_all_back(n: Vec3, dmin: Vec3, dmax: Vec3) -> bool {
    let pick = |a: usize| if n[a] >= 0.0 { dmin[a] } else { dmax[a] };
    let lo = Vec3::new(pick(0), pick(1), pick(2));
    dot3(lo, n) >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;

    fn seg(o: Vec3, d: Vec3, t1: f32) -> Seg {
        Seg {
            o,
            d: d.normalize(),
            t0: 0.0,
            t1,
        }
    }

    #[test]
    fn four_clips_at_once_equal_one_clip_each() {
        use crate::sampling::{CounterRng, Domain};
        let mut rng = CounterRng::new(Domain::Misc, 5, 0, 0);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 2.0 - 1.0;
        let mut counts = [0usize; 2];
        for i in 0..8_000 {
            let c = v() * 0.5;
            let h = (v().abs() + Vec3::splat(0.05)) * 0.6;
            let b = Aabb::new(c - h, c + h);
            let segs: [Seg; 4] = std::array::from_fn(|j| {
                let mut d = v().normalize_or(Vec3::X);
                // Axis-parallel rays, exactly and within the parallel threshold.
                match (i + j) % 9 {
                    0 => d = Vec3::new(d.x, 0.0, d.z).normalize_or(Vec3::X),
                    1 => d = Vec3::new(-0.0, d.y, 1e-31).normalize_or(Vec3::Y),
                    2 => d = Vec3::Z,
                    _ => {}
                }
                Seg {
                    o: v(),
                    d,
                    t0: if (i + j) % 5 == 0 { 0.7 } else { 0.0 },
                    t1: 0.3 + ((i + j) % 6) as f32 * 0.5,
                }
            });
            let (mask, t_in) = clip4(&SegLanes::new(segs.each_ref()), &b);
            for (lane, s) in segs.iter().enumerate() {
                let met = mask & (1 << lane) != 0;
                let clip = s.clip(&b);
                assert_eq!(met, clip.is_some(), "case {i} lane {lane}: {s:?} {b:?}");
                if let Some((t, _)) = clip {
                    assert_eq!(t, t_in[lane], "case {i} lane {lane}: the same start");
                }
                counts[usize::from(!met)] += 1;
            }
        }
        assert!(
            counts[0] > 2000 && counts[1] > 2000,
            "{counts:?} met / missed"
        );
    }

    #[test]
    fn clip_against_box() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let s = seg(Vec3::new(-1.0, 0.5, 0.5), Vec3::X, 10.0);
        assert_eq!(s.clip(&b), Some((1.0, 2.0)));
        let short = seg(Vec3::new(-1.0, 0.5, 0.5), Vec3::X, 0.5);
        assert_eq!(short.clip(&b), None);
        let parallel_outside = seg(Vec3::new(-1.0, 2.0, 0.5), Vec3::X, 10.0);
        assert_eq!(parallel_outside.clip(&b), None);
        let touching = seg(Vec3::new(-1.0, 1.0, 0.5), Vec3::X, 10.0);
        assert_eq!(touching.clip(&b), Some((1.0, 2.0)));
    }

    #[test]
    fn clip_equals_the_early_exit_slab_test() {
        // The textbook form, which returns as soon as an axis empties the interval.
        fn early_exit(s: &Seg, b: &Aabb) -> Option<(f32, f32)> {
            let (mut t0, mut t1) = (s.t0, s.t1);
            for a in 0..3 {
                let (oa, da, lo, hi) = (s.o[a], s.d[a], b.min[a], b.max[a]);
                if da.abs() < PARALLEL {
                    if oa < lo || oa > hi {
                        return None;
                    }
                    continue;
                }
                let inv = 1.0 / da;
                let (mut tn, mut tf) = ((lo - oa) * inv, (hi - oa) * inv);
                if tn > tf {
                    std::mem::swap(&mut tn, &mut tf);
                }
                t0 = t0.max(tn);
                t1 = t1.min(tf);
                if t0 > t1 {
                    return None;
                }
            }
            Some((t0, t1))
        }
        use crate::sampling::{CounterRng, Domain};
        let mut rng = CounterRng::new(Domain::Misc, 3, 0, 0);
        let b = Aabb::new(Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 2.0, 1.0));
        // Coordinates on the box's planes (origins) or zero (directions), now and then.
        let mut v = |special: [f32; 3], scale: f32| {
            Vec3::ZERO.map(|_| {
                let u = rng.next_f32();
                if u < 0.2 {
                    special[(u * 15.0) as usize % 3]
                } else {
                    (2.0 * rng.next_f32() - 1.0) * scale
                }
            })
        };
        let (mut met, mut missed) = (0, 0);
        for i in 0..20_000 {
            let o = v([-1.0, 1.0, 2.0], 2.5);
            let d = v([0.0, 0.0, 1.0], 1.0);
            if d == Vec3::ZERO {
                continue;
            }
            let t1 = if i % 7 == 0 {
                f32::INFINITY
            } else {
                3.0 * (i % 5) as f32 * 0.3
            };
            let s = Seg {
                o,
                d: d.normalize(),
                t0: if i % 3 == 0 { 0.2 } else { 0.0 },
                t1,
            };
            let expect = early_exit(&s, &b);
            let got = s.clip(&b);
            // Bit for bit, signed zeros included.
            assert_eq!(
                got.map(|(a, c)| (a.to_bits(), c.to_bits())),
                expect.map(|(a, c)| (a.to_bits(), c.to_bits())),
                "{s:?}"
            );
            if expect.is_some() {
                met += 1
            } else {
                missed += 1
            }
        }
        assert!(met > 1000 && missed > 1000, "{met} met, {missed} missed");
    }

    #[test]
    fn metrics_on_a_simple_segment() {
        // Segment from the origin along +x for 2 m; query point above its middle / beyond.
        let s = seg(Vec3::ZERO, Vec3::X, 2.0);
        let x = Vec3::new(1.0, 1.0, 0.0);
        assert!((s.segment_distance(x) - 1.0).abs() < 1e-6);
        assert_eq!(s.line_foot(x).map(|f| f.0), Some(1.0));
        let beyond = Vec3::new(3.0, 1.0, 0.0);
        assert!((s.segment_distance(beyond) - 2f32.sqrt()).abs() < 1e-6);
        assert_eq!(
            s.line_foot(beyond).map(|f| f.0),
            None,
            "foot beyond the end is not counted"
        );
        // Plane x = 1.5 with normal −x: crossing at (1.5, 0, 0).
        let p = Vec3::new(1.5, 0.3, 0.4);
        assert!((s.plane_distance(p, -Vec3::X).unwrap_or(9.0) - 0.5).abs() < 1e-6);
        assert_eq!(s.plane_distance(Vec3::new(2.5, 0.0, 0.0), -Vec3::X), None);
        assert_eq!(
            s.plane_distance(p, Vec3::Y),
            None,
            "parallel ray never crosses"
        );
    }

    /// Whether the segment meets the half-ball of radius `r` at the origin on the side of `n`.
    fn meets_half_ball(s: &Seg, n: Vec3, r: f32) -> bool {
        s.front_part(Vec3::ZERO, n)
            .is_some_and(|f| f.segment_distance(Vec3::ZERO) <= r)
    }

    #[test]
    fn half_ball_needs_the_front_side() {
        // A segment passing 0.5 m below x (behind the normal +y) misses the half-ball.
        let s = seg(Vec3::new(-2.0, -0.5, 0.0), Vec3::X, 4.0);
        assert!(!meets_half_ball(&s, Vec3::Y, 1.0));
        assert!(meets_half_ball(&s, -Vec3::Y, 1.0));
        // A segment crossing the plane inside the ball meets it from either side.
        let c = seg(Vec3::new(0.2, -1.0, 0.0), Vec3::Y, 2.0);
        assert!(meets_half_ball(&c, Vec3::Y, 0.3));
        assert!(!meets_half_ball(&c, Vec3::Y, 0.1));
    }

    #[test]
    fn box_bounds() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        assert_eq!(box_distance(Vec3::splat(0.5), &b), 0.0);
        assert!((box_distance(Vec3::new(2.0, 0.5, 0.5), &b) - 1.0).abs() < 1e-6);
        assert!(plane_meets_box(Vec3::splat(0.5), Vec3::Y, &b));
        assert!(!plane_meets_box(Vec3::new(0.0, 2.0, 0.0), Vec3::Y, &b));
        assert!(box_behind(Vec3::new(0.0, 2.0, 0.0), Vec3::Y, &b));
        assert!(!box_behind(Vec3::new(0.0, 2.0, 0.0), -Vec3::Y, &b));
    }

    #[test]
    fn direction_box_skip_is_exact() {
        // All directions with d_y ≥ 0 are back-facing for the normal +y.
        let (dmin, dmax) = (Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 1.0, 1.0));
        assert!(dir_box_all_back(Vec3::Y, dmin, dmax));
        assert!(!dir_box_all_back(-Vec3::Y, dmin, dmax));
        let tilted = Vec3::new(0.1, 1.0, 0.0).normalize();
        assert!(!dir_box_all_back(tilted, dmin, dmax));
    }

    fn ray(o: Vec3, d: Vec3, length: f32) -> StoredRay {
        StoredRay::new(o, d.normalize(), length, Rgb::WHITE)
    }

    #[test]
    fn interval_extends_and_clips_like_the_ray_map() {
        let b = Aabb::new(Vec3::ZERO, Vec3::splat(2.0));
        let escaping = ray(Vec3::splat(1.0), Vec3::X, f32::INFINITY);
        let s = Seg::of(&escaping, 0.0, Some(&b)).map(|s| (s.t0, s.t1));
        assert_eq!(s, Some((0.0, 1.0)));
        let s = Seg::of(&escaping, 0.0, None).map(|s| (s.t0, s.t1));
        assert_eq!(s, Some((0.0, f32::INFINITY)));
        let inside = ray(Vec3::splat(0.5), Vec3::Y, 0.5);
        let s = Seg::of(&inside, 0.25, Some(&b)).map(|s| (s.t0, s.t1));
        assert_eq!(s, Some((0.0, 0.75)));
        let outside = ray(Vec3::splat(3.0), Vec3::X, 1.0);
        assert_eq!(Seg::of(&outside, 0.0, Some(&b)), None);
    }

    #[test]
    fn seg_of_metrics_and_front_side_rule() {
        let s = Seg::of(&ray(Vec3::ZERO, Vec3::X, 2.0), 0.0, None).unwrap();
        let x = Vec3::new(1.0, 1.0, 0.0);
        assert!((s.segment_distance(x) - 1.0).abs() < 1e-6);
        assert_eq!(s.line_foot(x).map(|f| f.0), Some(1.0));
        assert_eq!(s.line_foot(Vec3::new(3.0, 1.0, 0.0)).map(|f| f.0), None);
        let p = Vec3::new(1.5, 0.3, 0.4);
        assert!((s.plane_distance(p, -Vec3::X).unwrap() - 0.5).abs() < 1e-6);
        assert_eq!(s.plane_distance(p, Vec3::Y), None, "parallel ray");
        assert!(back_facing(Vec3::X, Vec3::X) && !back_facing(Vec3::X, -Vec3::X));
    }
}
