//! The process's peak resident memory, for benchmark reports.

/// Peak resident set size of this process in bytes (`VmHWM` in `/proc/self/status`), or
/// `None` where the system does not report it.
pub fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

#[cfg(test)]
mod tests {
    #[test]
    fn peak_is_at_least_what_is_held_now() {
        let Some(before) = super::peak_resident_bytes() else {
            println!("skipped: no /proc/self/status here");
            return;
        };
        // 64 MiB touched: the peak cannot stay below it. (`black_box`, or an optimised
        // build drops the unread buffer.)
        let held = std::hint::black_box(vec![1u8; 64 << 20]);
        let after = super::peak_resident_bytes().unwrap();
        assert!(
            after >= before && after >= held.len() as u64,
            "{before} {after}"
        );
        drop(std::hint::black_box(held));
    }
}
