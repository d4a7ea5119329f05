//! A global allocator that asks for transparent huge pages under the simulator's large arrays.
//!
//! At N = 1e6 a drive step streams some 230 MB from memory through a dozen arrays; with 4 KiB
//! pages every page of every stream costs a TLB miss and a page walk. Linux backs a region
//! with 2 MiB pages when the region is marked `MADV_HUGEPAGE` (and the system's
//! `transparent_hugepage` setting is `madvise` or `always`). [`HugePages`] forwards to the
//! system allocator, but places allocations of at least [`HUGE_MIN`] bytes at a 2 MiB
//! boundary and marks them before they are touched. It changes where the arrays live, never
//! their contents: the simulation's bits are the same with it or without it.
//!
//! A binary opts in with `#[global_allocator] static A: kappa_sim::alloc::HugePages =
//! kappa_sim::alloc::HugePages;` (the `kappa` binary does).

use std::alloc::{GlobalAlloc, Layout, System};

/// Size of a huge page on x86-64 and the alignment of large allocations \[bytes\].
pub const HUGE_PAGE: usize = 2 << 20;

/// Allocations from this size on are huge-page aligned and marked \[bytes\].
pub const HUGE_MIN: usize = 4 << 20;

/// The system allocator, with large allocations on transparent huge pages (Linux; elsewhere
/// only aligned).
#[derive(Debug, Clone, Copy, Default)]
pub struct HugePages;

/// The layout a large allocation really has.
fn large(layout: Layout) -> Layout {
    // (A size too large for the stricter alignment keeps its own: the same answer for the
    // allocation and its deallocation.)
    Layout::from_size_align(layout.size(), layout.align().max(HUGE_PAGE)).unwrap_or(layout)
}

/// Marks `[ptr, ptr + len)` for huge pages (a hint: errors are ignored).
fn advise(ptr: *mut u8, len: usize) {
    #[cfg(target_os = "linux")]
    // SAFETY: `ptr` starts a mapping of at least `len` bytes this allocator just obtained and
    // is page-aligned (huge-page aligned); madvise only changes how it is backed.
    unsafe {
        libc::madvise(ptr.cast(), len, libc::MADV_HUGEPAGE);
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (ptr, len);
}

// SAFETY: every block comes from `System` with the layout given back to it on deallocation
// (`large` of the same caller layout for large blocks), and at least the caller's alignment.
unsafe impl GlobalAlloc for HugePages {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() < HUGE_MIN {
            // SAFETY: the caller's contract is the system allocator's.
            return unsafe { System.alloc(layout) };
        }
        // SAFETY: as above, with a stricter alignment.
        let ptr = unsafe { System.alloc(large(layout)) };
        if !ptr.is_null() {
            advise(ptr, layout.size());
        }
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() < HUGE_MIN {
            // SAFETY: as in `alloc`.
            return unsafe { System.alloc_zeroed(layout) };
        }
        // Marked first, then zeroed, so that the zeroing faults in huge pages (the system's
        // zeroed allocation at this alignment writes the zeros itself, before any mark).
        // SAFETY: as in `alloc`; the block is `layout.size()` bytes long.
        unsafe {
            let ptr = self.alloc(layout);
            if !ptr.is_null() {
                std::ptr::write_bytes(ptr, 0, layout.size());
            }
            ptr
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let layout = if layout.size() < HUGE_MIN { layout } else { large(layout) };
        // SAFETY: `ptr` was allocated by this allocator with this layout (see `alloc`).
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if layout.size() < HUGE_MIN && new_size < HUGE_MIN {
            // SAFETY: a small block stays small: the system's realloc with the same layout.
            return unsafe { System.realloc(ptr, layout, new_size) };
        }
        // SAFETY: `new_size` with the old alignment is a valid layout (the caller's contract).
        let new_layout = unsafe { Layout::from_size_align_unchecked(new_size, layout.align()) };
        // SAFETY: as in `alloc`.
        let new = unsafe { self.alloc(new_layout) };
        if !new.is_null() {
            // SAFETY: both blocks are live, distinct and at least this long.
            unsafe {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
        }
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Large blocks are huge-page aligned and keep their contents through growth and shrinking
    /// across the threshold; small ones are the system's.
    #[test]
    fn blocks_keep_contents_and_large_ones_are_aligned() {
        let a = HugePages;
        let n = HUGE_MIN / 8;
        // SAFETY: layouts of nonzero size; every block is freed with its layout.
        unsafe {
            let small = Layout::from_size_align(4096, 8).unwrap();
            let p = a.alloc(small) as *mut u64;
            for i in 0..512 {
                *p.add(i) = i as u64;
            }
            // Small -> large -> larger -> small.
            let mut q = a.realloc(p.cast(), small, 8 * n) as *mut u64;
            assert_eq!(q as usize % HUGE_PAGE, 0);
            assert!((0..512).all(|i| *q.add(i) == i as u64));
            *q.add(n - 1) = 7;
            let big = Layout::from_size_align(8 * n, 8).unwrap();
            q = a.realloc(q.cast(), big, 16 * n) as *mut u64;
            assert_eq!(q as usize % HUGE_PAGE, 0);
            assert!((0..512).all(|i| *q.add(i) == i as u64) && *q.add(n - 1) == 7);
            let bigger = Layout::from_size_align(16 * n, 8).unwrap();
            q = a.realloc(q.cast(), bigger, 4096) as *mut u64;
            assert!((0..512).all(|i| *q.add(i) == i as u64));
            a.dealloc(q.cast(), small);
            let z = a.alloc_zeroed(big) as *mut u64;
            assert_eq!(z as usize % HUGE_PAGE, 0);
            assert!((0..n).step_by(4096).all(|i| *z.add(i) == 0));
            a.dealloc(z.cast(), big);
        }
    }

    /// Where the system grants huge pages on request (`transparent_hugepage` set to `madvise`
    /// or `always`), a large block's mapping is backed by them once touched.
    #[cfg(target_os = "linux")]
    #[test]
    fn large_blocks_get_huge_pages_where_the_system_grants_them() {
        let mode = std::fs::read_to_string("/sys/kernel/mm/transparent_hugepage/enabled").unwrap_or_default();
        if !(mode.contains("[madvise]") || mode.contains("[always]")) {
            eprintln!("transparent huge pages are off here ({}): nothing to check", mode.trim());
            return;
        }
        let a = HugePages;
        let layout = Layout::from_size_align(4 * HUGE_PAGE, 8).unwrap();
        // SAFETY: a layout of nonzero size, freed with it.
        for zeroed in [false, true] {
            unsafe {
                let p = if zeroed { a.alloc_zeroed(layout) } else { a.alloc(layout) };
                if !zeroed {
                    for off in (0..layout.size()).step_by(4096) {
                        *p.add(off) = 1;
                    }
                }
                let huge_kb = huge_kb_under(p).expect("the block's mapping is in smaps");
                a.dealloc(p, layout);
                assert!(huge_kb >= 2048, "{huge_kb} kB of huge pages under a marked 8 MiB block (zeroed: {zeroed})");
            }
        }
    }

    /// The AnonHugePages of the mapping that holds `p` \[kB\].
    #[cfg(target_os = "linux")]
    fn huge_kb_under(p: *mut u8) -> Option<usize> {
        let start = p as usize;
        let smaps = std::fs::read_to_string("/proc/self/smaps").unwrap();
        let (mut huge_kb, mut inside) = (None, false);
        for line in smaps.lines() {
            // A mapping's header line is `lo-hi perms ...`; its fields follow.
            if let Some((range, _)) = line.split_once(' ')
                && let Some((lo, hi)) = range.split_once('-')
                && let (Ok(lo), Ok(hi)) = (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
            {
                inside = lo <= start && start < hi;
                continue;
            }
            if inside && let Some(v) = line.strip_prefix("AnonHugePages:") {
                huge_kb = v.trim().trim_end_matches("kB").trim().parse::<usize>().ok();
            }
        }
        huge_kb
    }
}
