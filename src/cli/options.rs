use clap::{Args, ValueEnum};

use super::load_args::LoadArgs;
use super::usage::usage_bail;

/// How the image is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Integrator {
    /// Unbiased reference path tracer (next-event estimation + MIS, Russian roulette).
    Path,
    /// Direct visualization of the ray map: indirect light and caustics from density
    /// estimates over photon rays (metric from --metric), direct light by shadow rays.
    Raymap,
    /// The same with a classic photon map over the rays' hit points.
    Photonmap,
}

/// The neighbourhood of a ray-map density estimate (it fixes the estimator).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DomainArg {
    /// A disc in the tangent plane: rays crossing it (ranked by the tangent-plane metric).
    Disc,
    /// A half-ball on the front side: rays whose segment enters it (segment metric).
    Hemisphere,
    /// A ball: rays passing through it (line metric), cosine-weighted.
    Sphere,
}

impl DomainArg {
    /// The metric that ranks rays for this neighbourhood.
    fn metric(self) -> MetricArg {
        match self {
            DomainArg::Disc => MetricArg::TangentPlane,
            DomainArg::Hemisphere => MetricArg::Segment,
            DomainArg::Sphere => MetricArg::Line,
        }
    }
}

/// How density is estimated from the photon rays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EstimateArg {
    /// The k nearest rays at every point, queried again every frame.
    Knn,
    /// A radius per point from the photon paths of the scene as loaded, with the rays
    /// within it summed exactly: a frame recomputes only the samples and terms its edits
    /// reached.
    RestRadius,
}

/// The kNN ranking metric of ray-map queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MetricArg {
    /// Distance from the query point to the ray's crossing of the tangent plane (disc).
    TangentPlane,
    /// Distance from the query point to the ray segment (half-ball / ball).
    Segment,
    /// Distance from the query point to the ray's supporting line (cylinder).
    Line,
}

impl MetricArg {
    /// The library's metric.
    pub fn metric(self) -> raymap::raymap::Metric {
        match self {
            MetricArg::TangentPlane => raymap::raymap::Metric::TangentPlane,
            MetricArg::Segment => raymap::raymap::Metric::Segment,
            MetricArg::Line => raymap::raymap::Metric::Line,
        }
    }
}

/// Render and photon options shared by every subcommand that renders or traces.
#[derive(Clone, Debug, Args)]
pub struct SharedOptions {
    /// Image width in pixels.
    #[arg(long, allow_negative_numbers = true, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,
    /// Image height in pixels [default: from the camera's aspect ratio, else the width].
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: Option<u32>,
    /// Samples per pixel, at most 65,536.
    #[arg(long, allow_negative_numbers = true, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub spp: u32,
    /// Scene seed: every random number depends only on it and on the sample's key.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads [default: all cores]. Results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Camera index among the scene's perspective cameras, as `raymap info` lists them
    /// (orthographic cameras are skipped) [default: the first, else a framing of the
    /// scene].
    #[arg(long, allow_negative_numbers = true)]
    pub camera: Option<usize>,
    /// glTF scene index in the file [default: the file's default scene].
    #[arg(long, allow_negative_numbers = true)]
    pub scene: Option<usize>,
    /// Which files loading may read, and how much it may take.
    #[command(flatten)]
    pub load: LoadArgs,
    /// Rendering algorithm.
    #[arg(long, value_enum, default_value_t = Integrator::Raymap)]
    pub integrator: Integrator,
    /// Maximum path length in segments, camera ray included (12 matches the reference).
    #[arg(long, allow_negative_numbers = true, default_value_t = 12, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub max_depth: u32,
    /// Photon paths traced from the lights, at most 100 million (each path keeps about
    /// 300 bytes of rays, so 100 million take some 30 GB before any ray map).
    #[arg(long, allow_negative_numbers = true, default_value_t = 100_000, value_parser = clap::value_parser!(u32).range(1..=i64::from(raymap::photon::MAX_PHOTONS)))]
    pub photons: u32,
    /// Neighbours per density estimate (caustic estimates use half as many).
    #[arg(long, allow_negative_numbers = true, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub k: u32,
    /// Fixed gathering radius in metres instead of the k nearest (caustic estimates use
    /// half of it).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "k")]
    pub radius: Option<f32>,
    /// Ray-map ranking metric [default: the one --domain implies, else tangent-plane].
    #[arg(long, value_enum)]
    pub metric: Option<MetricArg>,
    /// Ray-map neighbourhood [default: the one --metric implies, else disc]:
    /// disc ↔ tangent-plane, hemisphere ↔ segment, sphere ↔ line.
    #[arg(long, value_enum)]
    pub domain: Option<DomainArg>,
    /// Final-gather rays per visible point (0 = read indirect light straight from the map).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=65536))]
    pub final_gather: u32,
    /// Metres each photon ray is indexed past its end point, so that ray-map queries also
    /// count plane crossings there (removes the darkening of concave corners; lets light
    /// through walls thinner than this), or `radius`: each estimate extends rays by its
    /// own radius, up to 5 cm (5 % of the scene diagonal in scenes smaller than 1 m)
    /// [default: 1 cm, or 1 % of the scene diagonal in scenes smaller than 1 m; see
    /// docs/results.md].
    #[arg(long, allow_negative_numbers = true, value_parser = parse_extension)]
    pub extension: Option<ExtensionArg>,
    /// Density estimate: `knn` (the k nearest rays, queried every frame) or `rest-radius`
    /// (each point's radius is its k-th nearest distance in the photon paths of the scene
    /// as loaded, and the rays within it are summed exactly, so an animation frame
    /// recomputes only what its edits reached; ray map, --k and no final gathering only)
    /// [default: rest-radius for animate with a fixed camera where it applies, else knn;
    /// see docs/results.md].
    #[arg(long, value_enum)]
    pub estimate: Option<EstimateArg>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `--extension`: metres, or the estimate's own radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExtensionArg {
    /// A fixed extension, metres (validated where the scene is known).
    Metres(f32),
    /// Each estimate's own radius, up to [`radius_extension_cap`].
    Radius,
}

fn parse_extension(v: &str) -> Result<ExtensionArg, String> {
    if v == "radius" {
        return Ok(ExtensionArg::Radius);
    }
    match v.parse::<f32>() {
        // Out of f32's range: report the value typed, not the infinity it became.
        Ok(m) if m.is_infinite() && v.parse::<f64>().is_ok_and(f64::is_finite) => {
            Err(format!("{v} m is out of range"))
        }
        Ok(m) => Ok(ExtensionArg::Metres(m)),
        Err(_) => Err(format!("expected metres or `radius`, got {v:?}")),
    }
}

/// The reach of `--extension radius` with k nearest neighbours, metres: 5 cm, shrunk with
/// scenes smaller than 1 m across so it stays 5 % of their size. It covers the radius at
/// k = 50 to 200 in the Cornell boxes (about 1–2 cm at 200,000 paths); wider
/// neighbourhoods, such as the large room's (7–10 cm at k = 50), reach rays only this far
/// past their ends, as a fixed extension of 5 cm would.
pub fn radius_extension_cap(diagonal: f32) -> f32 {
    0.05f32.min(0.05 * diagonal)
}

/// The ray extension used when none is given, metres: 1 cm, shrunk with scenes smaller
/// than 1 m across so it stays 1 % of their size. The edge-band error of the reference
/// Cornell box falls steeply up to it and slowly beyond, and walls are rarely thinner
/// (docs/results.md). The same for every metric: the half-ball measures only the part of
/// a ray in front of the surface, so a segment extended through it is not counted from
/// behind.
pub fn default_extension(diagonal: f32) -> f32 {
    0.01f32.min(0.01 * diagonal)
}

impl SharedOptions {
    /// The library's options for loading the scene.
    pub fn load_options(&self) -> raymap::load::LoadOptions {
        self.load.options(self.scene)
    }

    /// The image height in pixels: `--height`, else the width over the camera's aspect
    /// ratio (`aspect_hint`, width / height), within the same limits as `--height`.
    pub fn image_height(&self, aspect_hint: Option<f32>) -> anyhow::Result<u32> {
        if let Some(h) = self.height {
            return Ok(h);
        }
        let aspect = aspect_hint.unwrap_or(1.0);
        let h = (f64::from(self.width) / f64::from(aspect)).round();
        if !(1.0..=65536.0).contains(&h) {
            usage_bail!(
                "the camera's aspect ratio {aspect} makes the image {} x {h} pixels; the \
                 height must lie in 1..=65536 (give --height)",
                self.width
            );
        }
        Ok(h as u32)
    }

    /// The ray-map metric from `--metric` and `--domain`, which must agree when both are
    /// given (each neighbourhood has one metric that ranks it).
    pub fn ray_metric(&self) -> anyhow::Result<raymap::raymap::Metric> {
        let m = match (self.metric, self.domain) {
            (Some(m), Some(d)) if d.metric() != m => usage_bail!(
                "--domain {} is ranked by --metric {}, not {}",
                d.to_possible_value()
                    .map_or_else(String::new, |v| v.get_name().to_string()),
                d.metric()
                    .to_possible_value()
                    .map_or_else(String::new, |v| v.get_name().to_string()),
                m.to_possible_value()
                    .map_or_else(String::new, |v| v.get_name().to_string()),
            ),
            (Some(m), _) => m,
            (None, Some(d)) => d.metric(),
            (None, None) => MetricArg::TangentPlane,
        };
        Ok(m.metric())
    }

    /// The neighbourhood of each density estimate: `--radius` if given, else `--k`.
    pub fn neighbourhood(&self) -> anyhow::Result<raymap::render::Neighbourhood> {
        match self.radius {
            None => Ok(raymap::render::Neighbourhood::nearest(self.k as usize)),
            Some(r) if r.is_finite() && r > 0.0 => Ok(raymap::render::Neighbourhood::radius(r)),
            Some(r) => usage_bail!("--radius must be a finite number of metres > 0, got {r}"),
        }
    }

    /// The ray extension in metres for a scene whose bounds have diagonal `diagonal`.
    pub fn extension(&self, diagonal: f32) -> anyhow::Result<f32> {
        // Still reject a --metric that contradicts --domain, as every command does.
        self.ray_metric()?;
        match (self.extension, self.radius) {
            (None, _) => Ok(default_extension(diagonal)),
            (Some(ExtensionArg::Metres(e)), _) if e.is_finite() && e >= 0.0 => Ok(e),
            (Some(ExtensionArg::Metres(e)), _) => {
                usage_bail!(
                    "--extension must be a finite number of metres ≥ 0 or `radius`, got {e}"
                )
            }
            // A fixed-radius estimate extends rays by that radius (the caustic estimate,
            // of half the radius, by the same).
            (Some(ExtensionArg::Radius), Some(r)) if r.is_finite() && r > 0.0 => Ok(r),
            (Some(ExtensionArg::Radius), Some(r)) => {
                usage_bail!("--radius must be a finite number of metres > 0, got {r}")
            }
            (Some(ExtensionArg::Radius), None) => Ok(radius_extension_cap(diagonal)),
        }
    }

    /// Whether kNN estimates extend rays by their own radius (`--extension radius` with k
    /// nearest neighbours).
    pub fn radius_extension(&self) -> bool {
        self.extension == Some(ExtensionArg::Radius) && self.radius.is_none()
    }

    /// The library's density estimate, checked against the options it needs; without
    /// `--estimate`, an animation with a fixed camera (`fixed_camera_animation`) uses the
    /// rest radius where it applies (the ray map, k nearest, no final gathering), and
    /// anything else the k nearest: with a moving camera no sample's camera side can be
    /// kept, and from scratch the rest radius costs a third query per sample.
    pub fn estimate(
        &self,
        fixed_camera_animation: bool,
    ) -> anyhow::Result<raymap::engine::Estimate> {
        let animated = fixed_camera_animation;
        let applies = self.integrator == Integrator::Raymap
            && self.radius.is_none()
            && self.final_gather == 0;
        let chosen = self.estimate.unwrap_or(if animated && applies {
            EstimateArg::RestRadius
        } else {
            EstimateArg::Knn
        });
        match chosen {
            EstimateArg::Knn => Ok(raymap::engine::Estimate::Knn),
            EstimateArg::RestRadius => {
                if self.integrator != Integrator::Raymap {
                    usage_bail!(
                        "--estimate rest-radius reads the ray map: it needs --integrator raymap"
                    );
                }
                if self.radius.is_some() {
                    usage_bail!(
                        "--estimate rest-radius takes its radii from --k; --radius does not apply"
                    );
                }
                if self.final_gather > 0 {
                    usage_bail!(
                        "--estimate rest-radius reads the maps directly; --final-gather does not apply"
                    );
                }
                Ok(raymap::engine::Estimate::RestRadius)
            }
        }
    }

    /// The photon-tracing settings these options ask for.
    pub fn photon_settings(&self) -> raymap::photon::PhotonSettings {
        raymap::photon::PhotonSettings {
            photons: self.photons,
            seed: self.seed,
            max_depth: self.max_depth,
            ..Default::default()
        }
    }

    /// Runs `f` on a rayon pool of the requested size.
    pub fn with_pool<T: Send>(&self, f: impl FnOnce() -> T + Send) -> anyhow::Result<T> {
        let mut b = rayon::ThreadPoolBuilder::new();
        if let Some(t) = self.threads {
            b = b.num_threads(t as usize);
        }
        let pool = b.build()?;
        Ok(pool.install(f))
    }
}
