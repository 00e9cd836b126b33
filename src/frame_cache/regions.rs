//! The reverse query: which kept samples' gather regions a changed ray meets.
//!
//! A frame's changed rays are a few per cent of all; finding, for each, the samples whose
//! estimate it enters costs what those rays touch instead of a query per pixel. The
//! samples stay in tile order, so runs of them lie close together on screen and, mostly,
//! on one surface: leaves of [`LEAF`] consecutive samples get the box around their gather
//! balls (point ± radius) and the bounds of their normals, and a BVH over the leaves'
//! boxes (built by our PLOC, `accel/ploc.rs`) groups them in space. A changed ray's
//! indexed segment descends the nodes whose box it meets and that hold a normal it
//! arrives against (front-side estimates count only rays with d·n < 0: a ray leaving a
//! wall skips the wall's samples), and every sample of the leaves it reaches is offered to
//! an exact test, with its ball copied into a compact array so the test reads 32 bytes
//! per sample. The hierarchy is built afresh for every frame that has changed rays.
//!
//! Measured on the block slide (256², 4 spp, 100k photons, about 85,000 changed rays per
//! frame): joining runs of consecutive leaves level by level instead of the BVH spans
//! bands of the screen, and so the depth of the room, at every level; sorting the samples
//! along a Morton curve mixes the normals of surfaces meeting at creases (25 % more pairs
//! offered); dropping the samples that take no part from the runs breaks the runs' hold on
//! one surface (33 % more pairs).

use rayon::prelude::*;

use obvhs::BvhBuildParams;
use obvhs::bvh2::Bvh2;

use crate::accel::ploc;
use crate::math::{Aabb, Vec3};
use crate::raymap::geometry::{Seg, clip_interval};

/// Samples per leaf.
const LEAF: usize = 8;

/// A sample's gather ball: point and normal as the estimate sees them, radius (metres).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ball {
    pub p: Vec3,
    pub n: Vec3,
    pub r: f32,
}

/// A node: the box around its balls and the bounds of their normals.
#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    n_min: Vec3,
    n_max: Vec3,
    /// The range of n·p over the balls (meaningful when all normals are equal).
    off_min: f32,
    off_max: f32,
    /// The largest Σ|nᵢ·pᵢ| over the balls: the scale of n·p's rounding error.
    off_scale: f32,
}

impl Node {
    const EMPTY: Node = Node {
        bounds: Aabb::EMPTY,
        n_min: Vec3::splat(f32::INFINITY),
        n_max: Vec3::splat(f32::NEG_INFINITY),
        off_min: f32::INFINITY,
        off_max: f32::NEG_INFINITY,
        off_scale: 0.0,
    };

    fn join(self, o: Node) -> Node {
        Node {
            bounds: self.bounds.union(o.bounds),
            n_min: self.n_min.min(o.n_min),
            n_max: self.n_max.max(o.n_max),
            off_min: self.off_min.min(o.off_min),
            off_max: self.off_max.max(o.off_max),
            off_scale: self.off_scale.max(o.off_scale),
        }
    }

    /// For a leaf whose balls all share one normal n, under the tangent-plane metric: true
    /// when the part of the segment between the planes n·x = `off_min` and n·x =
    /// `off_max` (where it crosses every ball's own plane) meets the box, widened by a
    /// rounding margin. A ray counted for a ball crosses that ball's plane within r of its
    /// point, inside the box; any other leaf may count, and answers true.
    #[inline]
    fn plane_crossing_may_count(&self, s: &Seg) -> bool {
        if self.n_min != self.n_max {
            return true;
        }
        let n = self.n_min;
        let dn = s.d.dot(n);
        if dn >= 0.0 {
            return false;
        }
        let on = s.o.dot(n);
        let (ta, tb) = ((self.off_max - on) / dn, (self.off_min - on) / dn);
        let (lo, hi) = (ta.min(tb), ta.max(tb));
        // The exact test divides (x − o)·n by d·n: its numerator and this one's differ by
        // rounding of the order of ε·Σ|nᵢ|(|xᵢ| + |oᵢ|), which the division by a small
        // |d·n| magnifies; and both quotients round relative to t.
        let scale = self.off_scale + (n.abs() * s.o.abs()).element_sum();
        let margin = 16.0 * f32::EPSILON * scale / -dn + 1e-4 * (1.0 + lo.abs().max(hi.abs()));
        let (t0, t1) = (s.t0.max(lo - margin), s.t1.min(hi + margin));
        t0 <= t1 && clip_interval(s.o, s.d, t0, t1, &self.bounds).is_some()
    }

    /// True when the segment meets the box and some normal in the bounds has d·n < 0.
    #[inline]
    fn may_count(&self, s: &Seg) -> bool {
        !self.bounds.is_empty()
            && arrives_against(s.d, self.n_min, self.n_max)
            && clip_interval(s.o, s.d, s.t0, s.t1, &self.bounds).is_some()
    }
}

/// A BVH over the leaves of a set of samples' gather balls.
pub(crate) struct BallHierarchy {
    /// Leaf `i` holds samples `LEAF·i ..`: its box and normal bounds.
    leaves: Vec<Node>,
    /// A binary BVH (our PLOC) over the leaves' boxes, a leaf per node.
    bvh: Bvh2,
    /// The normal bounds of each BVH node.
    normals: Vec<(Vec3, Vec3)>,
    /// Cull leaves by their planes' crossing ([`BallHierarchy::build`]).
    planar: bool,
    /// Every sample's ball in sample order (negative radius: takes no part), with its index.
    balls: Vec<(u32, Ball)>,
}

impl BallHierarchy {
    /// The hierarchy over `count` samples whose balls `ball(i)` gives (`None`: the sample
    /// gathers nothing and is never offered).
    /// With `planar` (the tangent-plane metric, whose rays count where they cross a ball's
    /// plane) leaves of one normal are also culled by where a ray crosses their planes.
    pub fn build(count: usize, planar: bool, ball: impl Fn(usize) -> Option<Ball> + Sync) -> Self {
        // Every sample keeps its slot (a negative radius when it takes no part): leaves
        // then hold fixed runs of pixels, which lie on one surface far more often than
        // runs of the taking-part samples alone (measured: 33 % fewer pairs offered).
        let balls: Vec<(u32, Ball)> = (0..count)
            .into_par_iter()
            .map(|i| {
                let b = ball(i).unwrap_or(Ball {
                    p: Vec3::ZERO,
                    n: Vec3::ZERO,
                    r: -1.0,
                });
                (i as u32, b)
            })
            .collect();
        let leaves: Vec<Node> = balls
            .par_chunks(LEAF)
            .map(|run| {
                run.iter()
                    .filter(|(_, b)| b.r >= 0.0)
                    .fold(Node::EMPTY, |node, (_, b)| {
                        // Padded by a few ulps of the coordinates, so that a ray the exact
                        // test counts at the ball's edge cannot round out of the box.
                        let pad = Vec3::splat(b.r + 1e-6 * (b.p.abs().max_element() + b.r) + 1e-12);
                        let off = b.n.dot(b.p);
                        node.join(Node {
                            bounds: Aabb::new(b.p - pad, b.p + pad),
                            n_min: b.n,
                            n_max: b.n,
                            off_min: off,
                            off_max: off,
                            off_scale: (b.n.abs() * b.p.abs()).element_sum(),
                        })
                    })
            })
            .collect();
        // The BVH holds the leaves that hold a ball (`kept[j]` is leaf `j`'s index).
        let kept: Vec<u32> = (0..leaves.len() as u32)
            .filter(|&l| !leaves[l as usize].bounds.is_empty())
            .collect();
        let boxes: Vec<obvhs::aabb::Aabb> = kept
            .iter()
            .map(|&l| leaves[l as usize].bounds.to_obvhs())
            .collect();
        let mut bvh = if boxes.is_empty() {
            Bvh2::default()
        } else {
            let mut params = BvhBuildParams::fast_build();
            params.max_prims_per_leaf = 1;
            ploc::build_bvh2(&boxes, params)
        };
        for p in &mut bvh.primitive_indices {
            *p = kept[*p as usize];
        }
        let mut normals = vec![(Node::EMPTY.n_min, Node::EMPTY.n_max); bvh.nodes.len()];
        if !bvh.nodes.is_empty() {
            fill_normals(&bvh, &leaves, 0, &mut normals);
        }
        BallHierarchy {
            leaves,
            bvh,
            normals,
            balls,
            planar,
        }
    }

    /// Calls `offer(i, ball)` for every taking-part sample in a leaf that the segment `s`
    /// may count for (a superset of the samples whose ball it meets arriving from the
    /// front).
    pub fn for_each_near(
        &self,
        s: &Seg,
        stack: &mut Vec<u32>,
        mut offer: impl FnMut(usize, &Ball),
    ) {
        if self.bvh.nodes.is_empty() {
            return;
        }
        stack.clear();
        stack.push(0);
        while let Some(id) = stack.pop() {
            let node = &self.bvh.nodes[id as usize];
            let (n_min, n_max) = self.normals[id as usize];
            let b = node.aabb();
            let bounds = Aabb::new(Vec3::from(b.min), Vec3::from(b.max));
            if !arrives_against(s.d, n_min, n_max)
                || clip_interval(s.o, s.d, s.t0, s.t1, &bounds).is_none()
            {
                continue;
            }
            if !node.is_leaf() {
                stack.push(node.first_index);
                stack.push(node.first_index + 1);
                continue;
            }
            for slot in node.first_index..node.first_index + node.prim_count {
                let leaf = self.bvh.primitive_indices[slot as usize] as usize;
                let node = &self.leaves[leaf];
                if !node.may_count(s) || (self.planar && !node.plane_crossing_may_count(s)) {
                    continue;
                }
                let first = leaf * LEAF;
                for (sample, b) in &self.balls[first..(first + LEAF).min(self.balls.len())] {
                    if b.r >= 0.0 {
                        offer(*sample as usize, b);
                    }
                }
            }
        }
    }
}

/// True when some normal within the bounds has d·n < 0 (the smallest d·n over the box of
/// normals is negative).
#[inline]
fn arrives_against(d: Vec3, n_min: Vec3, n_max: Vec3) -> bool {
    let lo = (d * n_min).min(d * n_max);
    lo.x + lo.y + lo.z < 0.0
}

/// Sets `normals[id]` for the subtree at `id`, from the leaves' normal bounds.
fn fill_normals(
    bvh: &Bvh2,
    leaves: &[Node],
    id: u32,
    normals: &mut [(Vec3, Vec3)],
) -> (Vec3, Vec3) {
    let node = &bvh.nodes[id as usize];
    let out = if node.is_leaf() {
        (node.first_index..node.first_index + node.prim_count)
            .map(|slot| &leaves[bvh.primitive_indices[slot as usize] as usize])
            .fold(Node::EMPTY, |a, l| a.join(*l))
    } else {
        let a = fill_normals(bvh, leaves, node.first_index, normals);
        let b = fill_normals(bvh, leaves, node.first_index + 1, normals);
        Node {
            n_min: a.0.min(b.0),
            n_max: a.1.max(b.1),
            ..Node::EMPTY
        }
    };
    normals[id as usize] = (out.n_min, out.n_max);
    (out.n_min, out.n_max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{CounterRng, Domain};

    /// Every taking-part sample whose ball the segment meets while arriving against its
    /// normal is offered (checked against all samples on random balls and segments), and
    /// each once.
    #[test]
    fn offers_every_ball_a_segment_meets_from_the_front() {
        let mut rng = CounterRng::new(Domain::Misc, 9, 0, 0);
        let mut v = || Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
        let balls: Vec<Ball> = (0..3000)
            .map(|i| Ball {
                p: v(),
                n: (v() - Vec3::splat(0.5)).normalize(),
                r: 0.01 + 0.05 * ((i % 7) as f32 / 7.0),
            })
            .collect();
        let h = BallHierarchy::build(balls.len(), false, |i| (i % 5 != 0).then_some(balls[i]));
        let mut stack = Vec::new();
        let mut offered_total = 0;
        for _ in 0..300 {
            let (o, d) = (v(), (v() - Vec3::splat(0.5)).normalize());
            let s = Seg {
                o,
                d,
                t0: 0.0,
                t1: 0.7,
            };
            let mut offered = vec![0u32; balls.len()];
            h.for_each_near(&s, &mut stack, |i, b| {
                assert_eq!(b.p, balls[i].p);
                offered[i] += 1;
            });
            for (i, b) in balls.iter().enumerate() {
                assert!(offered[i] <= 1);
                assert!(i % 5 != 0 || offered[i] == 0, "sample {i} takes no part");
                if i % 5 != 0 && s.segment_distance(b.p) <= b.r && d.dot(b.n) < 0.0 {
                    assert_eq!(offered[i], 1, "ball {i} missed");
                }
                offered_total += offered[i];
            }
        }
        assert!(offered_total > 1000, "the test offers balls");
    }

    /// With plane culling (the tangent-plane metric), every sample whose tangent plane the
    /// segment crosses within its radius, arriving from the front, is offered: samples on
    /// the six faces of a box (runs of eight on one face), random segments through it.
    #[test]
    fn plane_culling_offers_every_crossing_within_the_radius() {
        let mut rng = CounterRng::new(Domain::Misc, 4, 0, 0);
        let mut u = || rng.next_f32();
        let mut balls = Vec::new();
        let mut centre = Vec3::ZERO;
        for i in 0..4000 {
            let face = (i / 8) % 6;
            let axis = face % 3;
            let side = if face < 3 { 0.0 } else { 1.0 };
            // Runs of eight on one patch of one face, as a run of pixels is.
            if i % 8 == 0 {
                centre = Vec3::new(u(), u(), u());
            }
            let mut p = centre + 0.03 * Vec3::new(u(), u(), u());
            p[axis] = side;
            let mut n = Vec3::ZERO;
            n[axis] = if side == 0.0 { 1.0 } else { -1.0 };
            balls.push(Ball {
                p,
                n,
                r: 0.02 + 0.05 * u(),
            });
        }
        let h = BallHierarchy::build(balls.len(), true, |i| Some(balls[i]));
        let unculled = BallHierarchy::build(balls.len(), false, |i| Some(balls[i]));
        let mut stack = Vec::new();
        let (mut offered_total, mut crossing_total, mut unculled_total) = (0, 0, 0);
        for _ in 0..400 {
            let o = Vec3::new(u(), u(), u());
            let d = (Vec3::new(u(), u(), u()) - Vec3::splat(0.5)).normalize();
            let s = Seg {
                o,
                d,
                t0: 0.0,
                t1: 2.0,
            };
            let mut offered = vec![false; balls.len()];
            h.for_each_near(&s, &mut stack, |i, _| offered[i] = true);
            unculled.for_each_near(&s, &mut stack, |_, _| unculled_total += 1);
            for (i, b) in balls.iter().enumerate() {
                if let Some(d2) = s.plane_crossing_squared(b.p, b.n).map(|c| c.0)
                    && d2.sqrt() <= b.r
                    && d.dot(b.n) < 0.0
                {
                    crossing_total += 1;
                    assert!(
                        offered[i],
                        "ball {i} crossed within its radius but not offered"
                    );
                }
                offered_total += usize::from(offered[i]);
            }
        }
        assert!(crossing_total > 100, "the test has crossings");
        // The culling offers fewer samples than the balls a segment meets.
        assert!(
            2 * offered_total < unculled_total,
            "{offered_total} offered, {unculled_total} without plane culling"
        );
    }

    /// The plane culling's rounding margin: tilted planes 10 m from the origin, crossed at
    /// grazing angles (|d·n| down to 10⁻⁵), where the culled and the exact crossing
    /// parameters differ most.
    #[test]
    fn plane_culling_holds_at_grazing_angles_far_from_the_origin() {
        let mut rng = CounterRng::new(Domain::Misc, 8, 0, 0);
        let mut u = || rng.next_f32();
        let mut missed = 0;
        let mut crossings = 0;
        for _ in 0..200 {
            let n = (Vec3::new(u(), u(), u()) - Vec3::splat(0.5)).normalize();
            let (t1, t2) = (
                n.any_orthonormal_vector(),
                n.cross(n.any_orthonormal_vector()),
            );
            let origin = Vec3::splat(10.0) + Vec3::new(u(), u(), u());
            let balls: Vec<Ball> = (0..8)
                .map(|_| Ball {
                    p: origin + (u() - 0.5) * 0.05 * t1 + (u() - 0.5) * 0.05 * t2,
                    n,
                    r: 0.005 + 0.01 * u(),
                })
                .collect();
            let h = BallHierarchy::build(balls.len(), true, |i| Some(balls[i]));
            let mut stack = Vec::new();
            for k in 0..50 {
                // A ray along the plane, dipping into it by |d·n| = 10^-5 .. 10^-1.
                let along = (t1 * (u() - 0.5) + t2 * (u() - 0.5)).normalize();
                let dip = 10f32.powf(-5.0 + 4.0 * (k as f32 / 50.0));
                let d = (along - n * dip).normalize();
                let target = balls[k % 8].p + (u() - 0.5) * 0.01 * along;
                let o = target - d * (0.5 + u());
                let s = Seg {
                    o,
                    d,
                    t0: 0.0,
                    t1: 3.0,
                };
                let mut offered = [false; 8];
                h.for_each_near(&s, &mut stack, |i, _| offered[i] = true);
                for (i, b) in balls.iter().enumerate() {
                    if let Some((d2, _)) = s.plane_crossing_squared(b.p, b.n)
                        && d2.sqrt() < b.r
                        && d.dot(b.n) < 0.0
                    {
                        crossings += 1;
                        missed += usize::from(!offered[i]);
                    }
                }
            }
        }
        assert!(crossings > 1000, "{crossings} crossings");
        assert_eq!(missed, 0, "{missed} of {crossings} crossings not offered");
    }
}
