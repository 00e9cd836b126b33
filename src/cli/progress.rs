use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar with ETA on stderr, or nothing when `quiet` or stderr is not a terminal.
pub fn bar(total: u64, unit: &str, quiet: bool) -> Option<ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = ProgressBar::new(total);
    let template = format!(
        "{{spinner}} [{{elapsed_precise}}] {{wide_bar}} {{pos}}/{{len}} {unit} (ETA {{eta}})"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        pb.set_style(style);
    }
    Some(pb)
}
