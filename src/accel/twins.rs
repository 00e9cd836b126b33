//! Coincident instances ("twins"): instances of one mesh under bit-identical transforms.
//!
//! Twins have bit-identical hits: the same mesh BVH is traversed with the same ray in
//! object space. The top level breaks ties between instances by the lowest index, so of
//! a group of twins only the lowest, the group's leader, can ever be reported. The top
//! level therefore holds leaders only: a ray through 100,000 coincident copies of a mesh
//! then tests one of them instead of all, with the same answer bit for bit.

use std::collections::HashMap;

use glam::Affine3A;

/// What makes instances twins: the mesh, and the transform's bits.
type TwinKey = (u32, [u32; 12]);

fn twin_key(mesh: u32, world_from_object: &Affine3A) -> TwinKey {
    (mesh, world_from_object.to_cols_array().map(f32::to_bits))
}

/// The groups of twins among a scene's instances.
#[derive(Clone, Debug, Default)]
pub(crate) struct Twins {
    /// Each instance's key.
    keys: Vec<TwinKey>,
    /// Each key's instances, ascending; the first is the leader.
    groups: HashMap<TwinKey, Vec<u32>>,
}

/// What [`Twins::place`] changed about which instances lead.
#[derive(Debug, Default, PartialEq, Eq)]
pub(crate) struct LeaderChanges {
    /// Instances that now lead a group and did not before.
    pub gained: Vec<u32>,
    /// Instances that led a group before and no longer do.
    pub lost: Vec<u32>,
}

impl Twins {
    /// The groups of `instances` ((mesh, `world_from_object`) in instance order).
    pub(crate) fn new<'a>(instances: impl Iterator<Item = (u32, &'a Affine3A)>) -> Self {
        let mut twins = Twins::default();
        for (i, (mesh, xf)) in instances.enumerate() {
            let key = twin_key(mesh, xf);
            twins.keys.push(key);
            twins.groups.entry(key).or_default().push(i as u32);
        }
        twins
    }

    /// True when instance `i` leads its group (the top level holds it).
    pub(crate) fn is_leader(&self, i: u32) -> bool {
        self.members(i)[0] == i
    }

    /// The group of instance `i`, ascending (itself included).
    pub(crate) fn members(&self, i: u32) -> &[u32] {
        &self.groups[&self.keys[i as usize]]
    }

    /// True when no instance has a twin.
    pub(crate) fn all_single(&self) -> bool {
        self.groups.len() == self.keys.len()
    }

    /// Moves instance `i` (of `mesh`) to `world_from_object`: out of its group, into the
    /// one of its new key.
    pub(crate) fn place(
        &mut self,
        i: u32,
        mesh: u32,
        world_from_object: &Affine3A,
    ) -> LeaderChanges {
        let mut changes = LeaderChanges::default();
        let new_key = twin_key(mesh, world_from_object);
        let old_key = self.keys[i as usize];
        if new_key == old_key {
            return changes;
        }
        // Leave the old group; its next member leads when `i` did.
        let old = self
            .groups
            .get_mut(&old_key)
            .expect("every instance has a group");
        let at = old.binary_search(&i).expect("an instance is in its group");
        old.remove(at);
        if at == 0 {
            changes.lost.push(i);
            if let Some(&next) = old.first() {
                changes.gained.push(next);
            }
        }
        if old.is_empty() {
            self.groups.remove(&old_key);
        }
        // Join the new one; `i` leads when it is the lowest.
        let new = self.groups.entry(new_key).or_default();
        let at = new.binary_search(&i).unwrap_err();
        if at == 0 {
            if let Some(&previous) = new.first() {
                changes.lost.push(previous);
            }
            changes.gained.push(i);
        }
        new.insert(at, i);
        self.keys[i as usize] = new_key;
        // An instance that lost one lead and gained another leads still.
        let both: Vec<u32> = changes
            .gained
            .iter()
            .copied()
            .filter(|g| changes.lost.contains(g))
            .collect();
        changes.gained.retain(|g| !both.contains(g));
        changes.lost.retain(|l| !both.contains(l));
        changes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leaders_follow_moves() {
        let a = Affine3A::IDENTITY;
        let b = Affine3A::from_translation(glam::Vec3::X);
        let mut t = Twins::new([(0, &a), (0, &a), (0, &b), (1, &a)].into_iter());
        assert!(t.is_leader(0) && !t.is_leader(1) && t.is_leader(2) && t.is_leader(3));
        assert_eq!(t.members(1), [0, 1]);
        // The leader leaves: its twin leads; it joins instance 2's group and leads it.
        let c = t.place(0, 0, &b);
        assert_eq!(c.gained, [1]);
        assert_eq!(c.lost, [2]);
        assert!(t.is_leader(0) && t.is_leader(1) && !t.is_leader(2));
        assert_eq!(t.members(2), [0, 2]);
        // A follower moving between groups changes no lead; back home, it still follows.
        assert_eq!(
            t.place(2, 0, &a),
            LeaderChanges {
                gained: vec![],
                lost: vec![]
            }
        );
        assert_eq!(t.members(1), [1, 2]);
        // An instance leading one group and then the other leads throughout.
        let mut u = Twins::new([(0, &a), (0, &b)].into_iter());
        assert_eq!(
            u.place(0, 0, &glam::Affine3A::from_scale(glam::Vec3::splat(2.0))),
            LeaderChanges::default()
        );
        assert!(u.all_single());
        let _ = u.place(1, 0, &glam::Affine3A::from_scale(glam::Vec3::splat(2.0)));
        assert!(!u.all_single());
    }
}
