//! Huge pages for the arrays a ray walks at random: the BVH's nodes, the triangles'
//! corners and their primitive records. On a big mesh they span hundreds of MiB, and
//! with 4 KiB pages nearly every node or triangle a ray reaches costs a TLB miss (a
//! page walk, twice as long inside a virtual machine); 2 MiB pages cover them with a
//! few hundred entries. Linux backs memory with huge pages only where a program asks
//! (`/sys/kernel/mm/transparent_hugepage/enabled` is `madvise` on most distributions),
//! so kestrel asks, for these arrays only and only when they are large. Elsewhere, and
//! if the kernel declines, the arrays are ordinary ones: the advice changes how memory
//! is backed, never what it holds.

/// Below this an array fits the TLB's reach with ordinary pages anyway.
const MIN_BYTES: usize = 8 << 20;

/// An empty vector with room for `n` elements, its memory advised to huge pages when
/// it is at least [`MIN_BYTES`]. Advised before it is written, so that the kernel
/// backs the pages with huge ones as they are first touched.
pub(crate) fn vec_with_capacity<T>(n: usize) -> Vec<T> {
    let v = Vec::with_capacity(n);
    advise(v.as_ptr() as usize, v.capacity().saturating_mul(std::mem::size_of::<T>()));
    v
}

#[cfg(target_os = "linux")]
fn advise(start: usize, len: usize) {
    if len < MIN_BYTES {
        return;
    }
    // SAFETY: sysconf only reads a system constant.
    let page = match unsafe { libc::sysconf(libc::_SC_PAGESIZE) } {
        p if p > 0 => p as usize,
        _ => return,
    };
    // The whole pages inside the allocation: madvise needs a page-aligned start, and
    // the allocation's first and last pages may hold other data.
    let lo = start.div_ceil(page) * page;
    let hi = (start + len) / page * page;
    if hi > lo {
        // SAFETY: [lo, hi) lies inside the vector's own allocation, and MADV_HUGEPAGE
        // only changes how the kernel backs those pages, never their contents; its
        // failure (a kernel without transparent huge pages) leaves them as they were.
        unsafe {
            libc::madvise(lo as *mut libc::c_void, hi - lo, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_start: usize, _len: usize) {}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;

    /// The `VmFlags` of the mapping holding `addr` (from /proc/self/smaps).
    fn vm_flags(addr: usize) -> Option<String> {
        let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
        let mut inside = false;
        for line in smaps.lines() {
            let head = line.split_whitespace().next().unwrap_or("");
            if let Some((lo, hi)) = head.split_once('-').filter(|_| !head.ends_with(':')) {
                let (lo, hi) = (usize::from_str_radix(lo, 16).ok()?, usize::from_str_radix(hi, 16).ok()?);
                inside = (lo..hi).contains(&addr);
            } else if inside && line.starts_with("VmFlags:") {
                return Some(line.to_string());
            }
        }
        None
    }

    #[test]
    fn large_arrays_are_advised_to_huge_pages_and_small_ones_are_not() {
        // A kernel built without transparent huge pages refuses the advice.
        if !std::path::Path::new("/sys/kernel/mm/transparent_hugepage").exists() {
            eprintln!("no transparent huge pages in this kernel: nothing to check");
            return;
        }
        let big: Vec<u64> = vec_with_capacity(8 << 20); // 64 MiB
        let middle = big.as_ptr() as usize + (32 << 20);
        let flags = vm_flags(middle).expect("the vector's mapping is in smaps");
        // "hg": the kernel's mark for MADV_HUGEPAGE.
        assert!(flags.split_whitespace().any(|f| f == "hg"), "{flags}");
        let mut filled = big;
        filled.extend(0..8u64 << 20);
        assert!(filled.iter().enumerate().all(|(i, &v)| v == i as u64), "the advice left the contents alone");
        let small: Vec<u64> = vec_with_capacity(1 << 10);
        let flags = vm_flags(small.as_ptr() as usize).unwrap_or_default();
        assert!(!flags.split_whitespace().any(|f| f == "hg"), "{flags}");
    }
}
