use clap::{Args, ValueEnum};

/// How the image is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Integrator {
    /// Unbiased reference path tracer (next-event estimation + MIS, Russian roulette).
    Path,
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
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl SharedOptions {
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
