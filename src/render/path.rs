use crate::color::Rgb;
use crate::math::{Ray, offset_origin};
use crate::sampling::{CounterRng, power_heuristic};
use crate::shading::{Bsdf, PreparedScene, TransportMode, sample_light};

/// The reference path tracer: unbiased, with next-event estimation on every light,
/// multiple importance sampling (power heuristic) between light and BSDF sampling for
/// area lights, and Russian roulette.
#[derive(Clone, Copy, Debug)]
pub struct PathTracer {
    /// Maximum number of path segments, the camera ray included (Mitsuba's `max_depth`:
    /// 1 = emitters seen directly, 2 = plus direct lighting, …).
    pub max_depth: u32,
    /// Segment count from which Russian roulette may end a path.
    pub rr_depth: u32,
    /// Only light that scattered at least this many times before reaching the camera is
    /// counted (0 = everything; 2 = the indirect image: no emission seen directly or
    /// through one bounce, no direct lighting).
    pub min_scatter: u32,
}

impl Default for PathTracer {
    fn default() -> Self {
        PathTracer {
            max_depth: 12,
            rr_depth: 5,
            min_scatter: 0,
        }
    }
}

impl PathTracer {
    /// Radiance (W·sr⁻¹·m⁻²) arriving at the camera along `ray` (unit direction).
    #[must_use]
    pub fn li(&self, scene: &PreparedScene, mut ray: Ray, rng: &mut CounterRng) -> Rgb {
        let mut radiance = Rgb::BLACK;
        let mut throughput = Rgb::WHITE;
        // Density of the BSDF sample that produced `ray` (∞ after a delta lobe or for the
        // camera ray: emission is then counted with full weight).
        let mut prev_pdf = f32::INFINITY;
        let mut prev_p = ray.origin;
        for segment in 1..=self.max_depth {
            let Some((_, si)) = scene.intersect(&ray) else {
                break;
            };
            let wo = -ray.dir;

            // Emission found by BSDF sampling, weighted against light sampling.
            let le = scene.emitted(&si, wo);
            if !le.is_black() && segment > self.min_scatter {
                let weight = if prev_pdf.is_infinite() {
                    1.0
                } else {
                    let light_pdf =
                        scene.area_light_pdf(si.instance, si.triangle, prev_p, si.p, si.ng);
                    power_heuristic(prev_pdf, light_pdf)
                };
                radiance += throughput * le * weight;
            }
            if segment == self.max_depth {
                break;
            }

            let material = &scene.scene.materials[si.material as usize];
            let bsdf = Bsdf::new(&scene.scene, material, &si);

            // Next-event estimation (adds a path of segment + 1 segments).
            if bsdf.has_diffuse() {
                let (u_sel, u_light) = (rng.next_f32(), rng.next_2d());
                // A light sample here has scattered `segment` times (this vertex included).
                let counted = segment >= self.min_scatter;
                if let Some(ls) = sample_light(scene, si.p, u_sel, u_light).filter(|_| counted) {
                    let f = bsdf.eval(wo, ls.wi);
                    let cos = bsdf.side_normal(wo).dot(ls.wi);
                    if !f.is_black() && cos > 0.0 && scene.unoccluded(si.p, si.ng, &ls) {
                        let weight = if ls.is_delta {
                            1.0
                        } else {
                            power_heuristic(ls.pdf, bsdf.pdf(wo, ls.wi))
                        };
                        radiance += throughput * f * ls.li * (cos * weight / ls.pdf);
                    }
                }
            } else {
                // Keep the number of draws per vertex fixed.
                let _ = (rng.next_f32(), rng.next_2d());
            }

            // Continue the path by sampling the BSDF.
            let (u_lobe, u_dir) = (rng.next_f32(), rng.next_2d());
            let Some(s) = bsdf.sample(wo, u_lobe, u_dir, TransportMode::Radiance) else {
                break;
            };
            throughput *= s.weight;
            if throughput.is_black() {
                break;
            }
            prev_pdf = s.pdf;
            prev_p = si.p;

            // Russian roulette on the throughput.
            if segment >= self.rr_depth {
                let q = throughput.max_channel().min(0.95);
                if rng.next_f32() >= q {
                    break;
                }
                throughput = throughput / q;
            }
            ray = Ray::new(offset_origin(si.p, si.ng, s.wi), s.wi);
        }
        radiance
    }
}
