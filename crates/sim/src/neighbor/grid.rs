//! The cell grid of the row search, and the mark of touching entries.

/// The cell grid: `nc` x `nc` square cells of side `1 / inv_cell` over `[-half_box, half_box]^2`.
pub(super) struct Grid {
    pub(super) nc: usize,
    pub(super) half_box: f64,
    pub(super) inv_cell: f64,
    pub(super) skin: f64,
    /// Rows of up to 8 sorted by [`sort8_avx512`].
    pub(super) sort8: bool,
    /// Candidates tested 8 at a time by `search_rows_avx512` (the CPU has AVX-512F and VL,
    /// and every storage index times 4 fits an `i32`).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub(super) simd: bool,
}

impl Grid {
    pub(super) fn cell_of(&self, x: f64, y: f64) -> usize {
        let nc = self.nc as isize;
        let cx = (((x + self.half_box) * self.inv_cell) as isize).clamp(0, nc - 1) as usize;
        let cy = (((y + self.half_box) * self.inv_cell) as isize).clamp(0, nc - 1) as usize;
        cy * self.nc + cx
    }

    /// The candidates of a disk at `(x, y)`: the disks of the three rows of its 3 x 3 stencil of
    /// cells, each row's three cells consecutive in `items` (row-major cells; `cells[g]..cells[g
    /// + 1]` indexes cell `g`'s disks).
    #[inline(always)]
    pub(super) fn stencil<'a>(&self, cells: &'a [u32], items: &'a [u32], x: f64, y: f64) -> impl Iterator<Item = &'a [u32]> + use<'a> {
        let nc = self.nc;
        let c = self.cell_of(x, y);
        let (cx, cy) = (c % nc, c / nc);
        let (gx0, gx1) = (cx.saturating_sub(1), (cx + 1).min(nc - 1));
        (cy.saturating_sub(1)..=(cy + 1).min(nc - 1)).map(move |gy| &items[cells[gy * nc + gx0] as usize..cells[gy * nc + gx1 + 1] as usize])
    }
}

/// Marks a searched row entry whose two disks touch (`|x_i - x_j| < R_i + R_j`) at the
/// search: a bit no storage index reaches.
pub(super) const TOUCH: u32 = 1 << 30;
