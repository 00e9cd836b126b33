//! Where each affected path is cut: its earliest affected bounce.

/// The bounce from which each affected path is reshot (the earliest one recorded), for
/// every path of a store. Dense by path index: an update marks up to every ray's path,
/// and a lookup per mark must cost next to nothing.
#[derive(Clone, Debug, Default)]
pub struct Cuts {
    /// Per path, the cut bounce or [`Cuts::UNCUT`].
    first: Vec<u32>,
    /// Number of paths with a cut.
    count: usize,
}

impl Cuts {
    /// Marks a path that is not cut.
    const UNCUT: u32 = u32::MAX;

    /// No cuts, for a store of `paths` paths.
    #[must_use]
    pub fn new(paths: usize) -> Self {
        Cuts {
            first: vec![Self::UNCUT; paths],
            count: 0,
        }
    }

    /// Records that path `path` must be reshot from bounce `bounce` on (keeps the
    /// earliest bounce recorded).
    pub fn cut_at(&mut self, path: u32, bounce: u32) {
        let i = path as usize;
        if i >= self.first.len() {
            self.first.resize(i + 1, Self::UNCUT);
        }
        let b = &mut self.first[i];
        if *b == Self::UNCUT {
            self.count += 1;
        }
        *b = (*b).min(bounce);
    }

    /// Number of paths cut.
    #[must_use]
    pub fn len(&self) -> usize {
        self.count
    }

    /// The (path, bounce) cuts in path order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.first
            .iter()
            .enumerate()
            .filter(|&(_, &b)| b != Self::UNCUT)
            .map(|(p, &b)| (p as u32, b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_earliest_bounce_per_path_in_path_order() {
        let mut cuts = Cuts::new(3);
        cuts.cut_at(4, 3);
        cuts.cut_at(4, 1);
        cuts.cut_at(4, 2);
        cuts.cut_at(2, 0);
        cuts.cut_at(0, 5);
        assert_eq!(cuts.len(), 3);
        assert_eq!(
            cuts.iter().collect::<Vec<_>>(),
            vec![(0, 5), (2, 0), (4, 1)]
        );
        assert_eq!(Cuts::new(10).len(), 0);
    }
}
