//! Four `f32` lanes: what the SAH build's box growing needs (one box's
//! min and max corners, grown lane by lane).
//!
//! On x86-64 the lanes are one SSE register (SSE is part of the baseline,
//! so the default build stays portable and needs no runtime detection);
//! elsewhere they are a plain array the compiler may vectorize.
//!
//! `min` and `max` follow the SSE rule when a lane is NaN: the second
//! operand wins (the accumulator goes second).

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// Four `f32` lanes.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy, Debug)]
pub struct F4(__m128);

#[cfg(target_arch = "x86_64")]
impl F4 {
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        // SAFETY: SSE is part of the x86-64 baseline.
        Self(unsafe { _mm_set1_ps(x) })
    }

    #[inline(always)]
    pub fn load(a: &[f32; 4]) -> Self {
        // SAFETY: `a` is four readable f32s; the unaligned load has no
        // alignment requirement.
        Self(unsafe { _mm_loadu_ps(a.as_ptr()) })
    }

    /// Lane-wise `self > o ? self : o` (a NaN in either gives `o`).
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        // SAFETY: SSE baseline.
        Self(unsafe { _mm_max_ps(self.0, o.0) })
    }

    /// Lane-wise `self < o ? self : o` (a NaN in either gives `o`).
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        // SAFETY: SSE baseline.
        Self(unsafe { _mm_min_ps(self.0, o.0) })
    }

    /// The SSE register.
    #[inline(always)]
    pub fn m128(self) -> __m128 {
        self.0
    }

    #[inline(always)]
    pub fn to_array(self) -> [f32; 4] {
        let mut out = [0.0; 4];
        // SAFETY: `out` is four writable f32s; unaligned store.
        unsafe { _mm_storeu_ps(out.as_mut_ptr(), self.0) };
        out
    }
}

/// Four `f32` lanes.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy, Debug)]
pub struct F4([f32; 4]);

#[cfg(not(target_arch = "x86_64"))]
impl F4 {
    #[inline(always)]
    pub fn splat(x: f32) -> Self {
        Self([x; 4])
    }

    #[inline(always)]
    pub fn load(a: &[f32; 4]) -> Self {
        Self(*a)
    }

    /// Lane-wise `self > o ? self : o` (a NaN in either gives `o`).
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        Self([0, 1, 2, 3].map(|k| if self.0[k] > o.0[k] { self.0[k] } else { o.0[k] }))
    }

    /// Lane-wise `self < o ? self : o` (a NaN in either gives `o`).
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        Self([0, 1, 2, 3].map(|k| if self.0[k] < o.0[k] { self.0[k] } else { o.0[k] }))
    }

    #[inline(always)]
    pub fn to_array(self) -> [f32; 4] {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_lanes_leave_the_second_operand() {
        let a = F4::load(&[f32::NAN, 1.0, 5.0, f32::NAN]);
        let acc = F4::load(&[2.0, 2.0, 2.0, 2.0]);
        assert_eq!(a.max(acc).to_array(), [2.0, 2.0, 5.0, 2.0]);
        assert_eq!(a.min(acc).to_array(), [2.0, 1.0, 2.0, 2.0]);
    }
}
