//! Argument parsing and the subcommands of the `raymap` binary.

#[macro_use]
mod console;

mod animate;
mod bench;
mod compare;
mod frames;
mod info;
mod load_args;
mod options;
mod peak_memory;
mod progress;
mod render;
mod suffix_time;
mod usage;

pub use console::StdoutError;
pub use usage::is_usage_error;

use clap::{Parser, Subcommand};

/// raymap: global illumination with ray maps.
#[derive(Debug, Parser)]
#[command(name = "raymap", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print what the loader sees in a glTF scene.
    Info(info::InfoArgs),
    /// Render a scene to an EXR (linear) or PNG (tone-mapped sRGB) image.
    Render(render::RenderArgs),
    /// Render the frames of an animation, updating the photon paths incrementally from
    /// frame to frame.
    Animate(animate::AnimateArgs),
    /// Benchmarks that print JSON.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Compare a candidate EXR with a reference EXR (RMSE, relative MSE, luminance ratio,
    /// overall and inside an edge band).
    Compare(compare::CompareArgs),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Info(a) => info::run(a),
        Command::Render(a) => render::run(a),
        Command::Animate(a) => animate::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Bench(c) => bench::run(c),
    }
}
