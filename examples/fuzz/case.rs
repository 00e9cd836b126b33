//! A case: the files generated from (campaign seed, case index), how to lay them out on
//! disk and what the pipeline does with them.
//!
//! Each worker has a root directory under the work directory, `worker-N/`, holding the
//! canaries (`canary.bin`, rewritten with a copy of the seed's buffer 0 before each case
//! that has a hostile URI, and `canary.png`, a valid image) and the case folder
//! `worker-N/scene/`, emptied and refilled for every case with the scene file, its sidecar
//! files, links, FIFOs and the animation file. Only `scene/` may be read; a read of a
//! canary is a read outside. A case's bytes depend only on (seed, index), except that
//! absolute URIs name the root it is written under.

use std::path::{Path, PathBuf};

use crate::mutate::{self, Draft, Env};
use crate::rng::{Rng, case_seed};
use crate::seeds::{Corpus, Form};

/// Name of the case folder inside the case root.
pub const FOLDER: &str = "scene";

/// Subdirectories of the case folder kept between cases.
const SHARED_DIRS: &[&str] = &["sub"];

/// The canary files at the case root.
pub const CANARIES: &[&str] = &["canary.bin", "canary.png"];

/// How the pipeline renders a case.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Density estimation from the ray map (the CLI's default).
    RayMap,
    /// Density estimation from a photon map.
    PhotonMap,
    /// The reference path tracer.
    Path,
}

/// What the pipeline does after loading.
#[derive(Clone, Copy, Debug)]
pub struct Plan {
    /// Photon paths the engine traces.
    pub photons: u32,
    /// The integrator of the 8 × 8 render.
    pub integrator: Integrator,
    /// Ray-map metric: 0 tangent plane, 1 segment, 2 line.
    pub metric: u8,
    /// Neighbours per density estimate.
    pub k: u32,
    /// Play the scene's first glTF animation when it has one (and no file is given).
    pub gltf_animation: bool,
    /// Which frame follows frame 0: 0 the next, 1 the middle, 2 the last.
    pub second_frame: u8,
    /// Photon and pixel seed.
    pub seed: u64,
}

/// One generated case.
#[derive(Clone, Debug)]
pub struct Case {
    /// Index in the campaign.
    pub index: u64,
    /// The seed's name.
    pub seed_name: String,
    /// The files and what was done to them.
    pub draft: Draft,
    /// Bytes of the binary canary.
    pub canary_bin: Vec<u8>,
    /// Bytes of the image canary.
    pub canary_png: Vec<u8>,
    /// What the pipeline does.
    pub plan: Plan,
}

/// The root directory of worker `slot` under `work`.
#[must_use]
pub fn root(work: &Path, slot: usize) -> PathBuf {
    work.join(format!("worker-{slot}"))
}

/// Generates case `index` of the campaign `seed` from `corpus`; `root` is where it will
/// be written (hostile absolute URIs point into it).
#[must_use]
pub fn generate(corpus: &Corpus, seed: u64, index: u64, root: &Path) -> Case {
    let mut rng = Rng::new(case_seed(seed, index));
    // Animation seeds drive the most code: pick them twice as often. The large room (180,000
    // triangles, a quarter of a second to load and build) a tenth as often and the glass
    // Cornell box (a finely tessellated sphere, some 20 ms) a third as often, to keep the
    // mean case cheap.
    let weights: Vec<u32> = corpus
        .seeds
        .iter()
        .map(|s| {
            let w = if s.form == Form::Animation { 20 } else { 10 };
            let bytes = s.scene.len().max(s.buffer0.len());
            if bytes > 300_000 {
                w / 10
            } else if bytes > 100_000 {
                w / 3
            } else {
                w
            }
        })
        .collect();
    let s = &corpus.seeds[rng.weighted(&weights)];
    let mut draft = Draft {
        scene_file: s.scene_file.clone(),
        scene: s.scene.clone(),
        sidecars: s.sidecars.clone(),
        animation: s.animation.clone(),
        ..Draft::default()
    };
    let env = Env {
        corpus,
        seed: s,
        root: root.display().to_string(),
    };
    let seed_files = draft.clone();
    if mutate::guarded(|| mutate::mutate(&mut draft, &mut rng, &env)).is_none() {
        draft = seed_files;
        draft
            .notes
            .push("unmutated (the mutation panicked in the generator)".into());
    }
    let plan = Plan {
        photons: if rng.chance(0.1) {
            500
        } else {
            *rng.pick(&[64, 200])
        },
        integrator: match rng.below(20) {
            0 | 1 => Integrator::PhotonMap,
            2 => Integrator::Path,
            _ => Integrator::RayMap,
        },
        metric: rng.below(3) as u8,
        k: *rng.pick(&[1, 8, 50]),
        gltf_animation: rng.chance(0.5),
        second_frame: rng.below(3) as u8,
        seed: rng.next_u64() % 1000,
    };
    Case {
        index,
        seed_name: s.name.clone(),
        draft,
        canary_bin: if s.buffer0.is_empty() {
            vec![0; 64]
        } else {
            s.buffer0.clone()
        },
        canary_png: corpus.small_png.clone(),
        plan,
    }
}

impl Case {
    /// The case folder under `root`.
    #[must_use]
    pub fn folder(root: &Path) -> PathBuf {
        root.join(FOLDER)
    }

    /// Writes the case under `root`: empties the case folder (creating it if needed) and
    /// writes its files; writes the image canary if missing and, for a case with hostile
    /// URIs, the binary canary.
    pub fn write(&self, root: &Path) -> std::io::Result<()> {
        let folder = Case::folder(root);
        std::fs::create_dir_all(&folder)?;
        // Empty the folder, keeping directories that cases share (creating and removing
        // directories costs milliseconds on some file systems).
        for entry in std::fs::read_dir(&folder)? {
            let entry = entry?;
            let path = entry.path();
            if entry.file_type()?.is_dir() {
                if !SHARED_DIRS.iter().any(|d| entry.file_name() == *d) {
                    std::fs::remove_dir_all(&path)?;
                }
            } else {
                std::fs::remove_file(&path)?;
            }
        }
        let png = root.join(CANARIES[1]);
        if !png.exists() {
            std::fs::write(png, &self.canary_png)?;
        }
        if !self.draft.hostile.is_empty() || !root.join(CANARIES[0]).exists() {
            std::fs::write(root.join(CANARIES[0]), &self.canary_bin)?;
        }
        let d = &self.draft;
        for dir in &d.dirs {
            std::fs::create_dir_all(folder.join(dir))?;
        }
        std::fs::write(folder.join(&d.scene_file), &d.scene)?;
        for (name, bytes) in &d.sidecars {
            std::fs::write(folder.join(name), bytes)?;
        }
        if let Some((name, bytes)) = &d.animation {
            std::fs::write(folder.join(name), bytes)?;
        }
        for (name, target) in &d.symlinks {
            let link = folder.join(name);
            if link.symlink_metadata().is_err() {
                std::os::unix::fs::symlink(target, link)?;
            }
        }
        for name in &d.fifos {
            let path = folder.join(name);
            if path.symlink_metadata().is_err() {
                let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes())
                    .map_err(std::io::Error::other)?;
                // SAFETY: `c` is a valid NUL-terminated path.
                if unsafe { libc::mkfifo(c.as_ptr(), 0o600) } != 0 {
                    return Err(std::io::Error::last_os_error());
                }
            }
        }
        Ok(())
    }

    /// The scene file in the case folder under `root`.
    #[must_use]
    pub fn scene_path(&self, root: &Path) -> PathBuf {
        Case::folder(root).join(&self.draft.scene_file)
    }

    /// The animation file in the case folder under `root`, if any.
    #[must_use]
    pub fn animation_path(&self, root: &Path) -> Option<PathBuf> {
        self.draft
            .animation
            .as_ref()
            .map(|(n, _)| Case::folder(root).join(n))
    }

    /// One line: the index, the seed and the mutations.
    #[must_use]
    pub fn describe(&self) -> String {
        let mut notes: Vec<String> = self
            .draft
            .notes
            .iter()
            .map(|n| {
                if n.chars().count() > 160 {
                    format!("{}…", n.chars().take(160).collect::<String>())
                } else {
                    n.clone()
                }
            })
            .collect();
        if notes.is_empty() {
            notes.push("no mutation applied".into());
        }
        format!(
            "case {}, {}: {}",
            self.index,
            self.seed_name,
            notes.join("; ")
        )
    }
}
