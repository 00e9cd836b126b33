//! What changed since the last render, as the kept camera side needs to know it.

use crate::math::Aabb;
use crate::paths::StoredRay;

/// The edits and ray replacements since the frame a [`super::FrameCache`] holds, gathered
/// over every [`crate::Engine::update`] since.
#[derive(Clone, Debug, Default)]
pub struct FrameChanges {
    /// Swept boxes of the moved, added and removed objects (old ∪ new world bounds,
    /// grown), metres.
    pub swept: Vec<Aabb>,
    /// Indices of materials whose values changed.
    pub materials: Vec<u32>,
    /// The light set changed (a light edited, an emitter moved or its material changed):
    /// every sample's direct light and emission change.
    pub lights: bool,
    /// Rays taken out of the store, with the values they had.
    pub removed: Vec<StoredRay>,
    /// Rays put into the store.
    pub added: Vec<StoredRay>,
    /// The store was traced afresh (or its maps restarted): which rays changed is not
    /// known, so every density estimate is recomputed.
    pub rays_unknown: bool,
}

impl FrameChanges {
    /// Appends the changes of a later update. Once more than `max_rays` rays changed in
    /// all, the rays are forgotten and marked unknown: a frame recomputes every estimate
    /// past that many anyway, and the list stays bounded however many updates come before
    /// the next incremental render.
    pub fn merge(&mut self, later: FrameChanges, max_rays: usize) {
        self.swept.extend(later.swept);
        self.materials.extend(later.materials);
        self.materials.sort_unstable();
        self.materials.dedup();
        self.lights |= later.lights;
        self.rays_unknown |= later.rays_unknown;
        if self.rays_unknown {
            self.removed = Vec::new();
            self.added = Vec::new();
        } else {
            self.removed.extend(later.removed);
            self.added.extend(later.added);
            if self.removed.len() + self.added.len() > max_rays {
                self.rays_unknown = true;
                self.removed = Vec::new();
                self.added = Vec::new();
            }
        }
    }

    /// Forgets every change (the frame they led to was rendered).
    pub fn clear(&mut self) {
        *self = FrameChanges::default();
    }

    /// True when nothing changed.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.swept.is_empty()
            && self.materials.is_empty()
            && !self.lights
            && self.removed.is_empty()
            && self.added.is_empty()
            && !self.rays_unknown
    }
}
