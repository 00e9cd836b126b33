use clap::{Args, ValueEnum};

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
    #[arg(long, default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,
    /// Image height in pixels [default: from the camera's aspect ratio, else the width].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: Option<u32>,
    /// Samples per pixel.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..))]
    pub spp: u32,
    /// Scene seed: every random number depends only on it and on the sample's key.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads [default: all cores]. Results do not depend on it.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Camera index in the scene [default: the first camera, else a framing of the scene].
    #[arg(long)]
    pub camera: Option<usize>,
    /// glTF scene index in the file [default: the file's default scene].
    #[arg(long)]
    pub scene: Option<usize>,
    /// Rendering algorithm.
    #[arg(long, value_enum, default_value_t = Integrator::Path)]
    pub integrator: Integrator,
    /// Maximum path length in segments, camera ray included (12 matches the reference).
    #[arg(long, default_value_t = 12, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub max_depth: u32,
    /// Photon paths traced from the lights.
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u32).range(1..))]
    pub photons: u32,
    /// Neighbours per density-estimation query.
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub k: u32,
    /// kNN ranking metric.
    #[arg(long, value_enum, default_value_t = MetricArg::TangentPlane)]
    pub metric: MetricArg,
    /// Metres each photon ray is indexed past its end point, so that ray-map queries also
    /// count plane crossings there (reduces the darkening of concave corners; can leak
    /// light through thin walls) [default: 1e-4 of the scene diagonal, a rounding
    /// tolerance].
    #[arg(long)]
    pub extension: Option<f32>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl SharedOptions {
    /// The ray extension in metres for a scene whose bounds have diagonal `diagonal`.
    pub fn extension(&self, diagonal: f32) -> anyhow::Result<f32> {
        match self.extension {
            None => Ok(1e-4 * diagonal),
            Some(e) if e.is_finite() && e >= 0.0 => Ok(e),
            Some(e) => anyhow::bail!("--extension must be a finite number of metres ≥ 0, got {e}"),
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
