use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::frames::same_path;
use super::usage::usage_bail;

/// Arguments of `raymap compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Candidate image (linear EXR).
    candidate: PathBuf,
    /// Reference image (linear EXR) of the same size.
    reference: PathBuf,
    /// AOV EXR (depth, P, N) for the edge band [default: aov.exr beside the reference, if
    /// present].
    #[arg(long)]
    aov: Option<PathBuf>,
    /// Edge band radius in pixels (at most 64).
    #[arg(long, allow_negative_numbers = true, default_value_t = 3, value_parser = clap::value_parser!(u32).range(0..=64))]
    band: u32,
    /// ε in the relative-MSE denominator (r² + ε).
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.01)]
    eps: f64,
    /// Also write a false-colour PNG of the signed relative luminance error (red: the
    /// candidate is brighter, blue: darker).
    #[arg(long)]
    error_map: Option<PathBuf>,
    /// Relative error shown at full intensity in the error map.
    #[arg(long, allow_negative_numbers = true, default_value_t = 0.5)]
    error_scale: f64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(a: CompareArgs) -> anyhow::Result<()> {
    if !(a.eps.is_finite() && a.eps > 0.0) {
        usage_bail!("--eps must be a finite number > 0, got {}", a.eps);
    }
    if !(a.error_scale.is_finite() && a.error_scale > 0.0) {
        usage_bail!(
            "--error-scale must be a finite number > 0, got {}",
            a.error_scale
        );
    }
    if let Some(p) = &a.error_map {
        raymap::image::check_output_path(p)?;
        // With no --aov, the AOV beside the reference is read if it is there.
        let beside = raymap::image::aov_beside(&a.reference);
        let aov = a.aov.as_ref().or(beside.is_file().then_some(&beside));
        let inputs = [Some(&a.candidate), Some(&a.reference), aov];
        if let Some(input) = inputs.into_iter().flatten().find(|i| same_path(i, p)) {
            anyhow::bail!(
                "--error-map {} would overwrite the input {}",
                p.display(),
                input.display()
            );
        }
    }
    let r = raymap::image::compare_files(
        &a.candidate,
        &a.reference,
        a.aov.as_deref(),
        a.band as usize,
        a.eps,
    )?;
    if let Some(p) = &a.error_map {
        let candidate = raymap::image::read_exr(&a.candidate)?;
        let reference = raymap::image::read_exr(&a.reference)?;
        let map = raymap::image::error_map(&candidate, &reference, a.error_scale, a.eps);
        raymap::image::write_image(p, &map, &raymap::image::ToneMapOptions::default())
            .with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(why) = &r.aov_skipped {
        errln!("warning: {why}");
    }
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&r).context("serialising comparison")?
        );
        return Ok(());
    }
    let c = &r.comparison;
    outln!("candidate {}", a.candidate.display());
    outln!(
        "reference {} ({}x{})",
        a.reference.display(),
        c.width,
        c.height
    );
    if c.nonfinite_candidate_pixels > 0 {
        outln!(
            "WARNING: {} candidate pixels non-finite (counted as 0)",
            c.nonfinite_candidate_pixels
        );
    }
    match &r.aov {
        Some(p) => outln!(
            "edge band: within {} px of a geometric edge ({})",
            a.band,
            p.display()
        ),
        None => outln!("(no AOV file: edge-band metrics skipped)"),
    }
    outln!(
        "{:<10} {:>7} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9}",
        "region",
        "pixels",
        "rmse",
        "rel_mse",
        "rel_rmse",
        "lum_c",
        "lum_r",
        "lum_ratio"
    );
    let regions = [
        ("all", Some(&c.regions.all)),
        ("edge", c.regions.edge.as_ref()),
        ("non_edge", c.regions.non_edge.as_ref()),
        ("silhouette", c.regions.silhouette.as_ref()),
        ("crease", c.regions.crease.as_ref()),
    ];
    for (name, m) in regions {
        let Some(m) = m else { continue };
        outln!(
            "{:<10} {:>7} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>9.4}",
            name,
            m.pixels,
            m.rmse,
            m.rel_mse,
            m.rel_rmse,
            m.lum_candidate,
            m.lum_reference,
            m.lum_ratio
        );
    }
    if let Some(n) = &r.reference_noise {
        outln!(
            "reference noise floor (estimated, whole image): rmse {:.5} rel_mse {:.5}",
            n.rmse,
            n.rel_mse
        );
    }
    Ok(())
}
