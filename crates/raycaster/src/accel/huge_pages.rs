//! Buffers for large, read-mostly acceleration arrays (BVH nodes, triangle
//! blocks) backed by 2 MiB pages where the kernel allows it.
//!
//! A ray through a million-triangle mesh touches a few dozen cache lines
//! scattered over tens of megabytes. With 4 KiB pages nearly every one of
//! them also misses the TLB and costs a page walk; with 2 MiB pages the
//! whole structure fits in the TLB's reach. Embree asks for huge pages for
//! the same reason. On Linux with transparent huge pages in `madvise` mode
//! (the common default) a buffer gets them only if it is marked with
//! `madvise(MADV_HUGEPAGE)` before it is first written, so the buffer is
//! reserved, marked, and only then filled. Elsewhere, or if the kernel
//! refuses, it is an ordinary buffer: only speed depends on it.

/// Buffers smaller than this are left alone: they hold no whole, aligned
/// 2 MiB page, or too few to matter.
const MIN_BYTES: usize = 4 << 20;

/// An empty vector with room for `capacity` elements, its buffer marked for
/// huge pages when it is large (see the module docs). Fill it by pushing or
/// resizing: the pages are backed as they are first written.
pub fn vec_with_capacity<T>(capacity: usize) -> Vec<T> {
    let v: Vec<T> = Vec::with_capacity(capacity);
    advise(v.as_ptr().cast(), capacity * std::mem::size_of::<T>());
    v
}

#[cfg(target_os = "linux")]
fn advise(start: *const u8, bytes: usize) {
    if bytes < MIN_BYTES {
        return;
    }
    // madvise wants a page-aligned start: the buffer's first whole 4 KiB page
    // on. (The kernel uses huge pages for the 2 MiB-aligned stretches inside.)
    const PAGE: usize = 4096;
    let begin = (start as usize).next_multiple_of(PAGE);
    let end = (start as usize + bytes) / PAGE * PAGE;
    if end > begin {
        // SAFETY: the range lies inside the live allocation just made; the
        // advice changes how it is backed, never its contents. A refusal
        // (an old kernel, huge pages disabled) is harmless and ignored.
        unsafe {
            libc::madvise(begin as *mut libc::c_void, end - begin, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_start: *const u8, _bytes: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_and_small_buffers_hold_what_is_put_in() {
        for n in [0usize, 10, 3 << 20] {
            let mut v: Vec<u32> = vec_with_capacity(n);
            assert!(v.capacity() >= n);
            v.extend((0..n as u32).map(|i| i.wrapping_mul(2_654_435_761)));
            assert!(v
                .iter()
                .enumerate()
                .all(|(i, &x)| x == (i as u32).wrapping_mul(2_654_435_761)));
        }
    }
}
