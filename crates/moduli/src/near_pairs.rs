//! The list of the pairs of disks that can touch, with what their contact needs of their
//! radii: made by the cell grid (`cell.rs`), read in lanes by the pair forces
//! (`pair_forces.rs`), which is why it is a file of its own.

/// The pairs of disks that can touch, in the cell grid's order ([`crate::cell::CellGrid::near_pairs`]),
/// with what their contact needs of their radii: the pair loop reads them in lanes.
#[derive(Debug, Clone, Default)]
pub struct NearPairs {
    /// First disk of each pair.
    i: Vec<u32>,
    /// Second disk of each pair.
    j: Vec<u32>,
    /// `R_i + R_j` \[length\].
    radsum: Vec<f64>,
    /// `R_eff = R_i R_j / (R_i + R_j)` \[length\], divided once per listing rather than once per
    /// evaluation (the same operation, so the same bits).
    reff: Vec<f64>,
    /// How many disks the indices are of: every index is below it.
    disks: usize,
}

impl NearPairs {
    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// The pairs `[i, j]`, in order.
    pub fn pairs(&self) -> impl Iterator<Item = [u32; 2]> + '_ {
        self.i.iter().zip(&self.j).map(|(&i, &j)| [i, j])
    }

    /// First disks, second disks, `R_i + R_j`, `R_eff`, and the number of disks every index
    /// is below.
    pub(crate) fn columns(&self) -> (&[u32], &[u32], &[f64], &[f64], usize) {
        (&self.i, &self.j, &self.radsum, &self.reff, self.disks)
    }

    /// A list of the given pairs of disks of radii `radius`, in that order.
    #[cfg(test)]
    pub(crate) fn of_pairs(pairs: &[[usize; 2]], radius: &[f64]) -> Self {
        let mut near = Self::default();
        near.clear(radius.len());
        for &[i, j] in pairs {
            near.push(i, j, radius);
        }
        near
    }

    pub(crate) fn clear(&mut self, disks: usize) {
        self.i.clear();
        self.j.clear();
        self.radsum.clear();
        self.reff.clear();
        self.disks = disks;
    }

    pub(crate) fn push(&mut self, i: usize, j: usize, radius: &[f64]) {
        debug_assert!(i < self.disks && j < self.disks && i != j);
        let radsum = radius[i] + radius[j];
        self.i.push(i as u32);
        self.j.push(j as u32);
        self.radsum.push(radsum);
        self.reff.push(radius[i] * radius[j] / radsum);
    }
}
