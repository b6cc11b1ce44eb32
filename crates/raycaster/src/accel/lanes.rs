//! Four `f32` lanes: what one 4-wide BVH node's box test needs.
//!
//! On x86-64 the lanes are one SSE register (SSE is part of the baseline,
//! so the default build stays portable and needs no runtime detection);
//! elsewhere they are a plain array the compiler may vectorize.
//!
//! `min` and `max` follow the SSE rule when a lane is NaN: the second
//! operand wins. The box test relies on it (accumulator second) so that a
//! NaN slab distance (`0 · ∞`, a ray lying in a slab's plane) never
//! changes the ray's interval.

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

    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        // SAFETY: SSE baseline.
        Self(unsafe { _mm_sub_ps(self.0, o.0) })
    }

    #[inline(always)]
    pub fn mul(self, o: Self) -> Self {
        // SAFETY: SSE baseline.
        Self(unsafe { _mm_mul_ps(self.0, o.0) })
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

    /// Bit `k` set where lane `k` of `self` is ≤ that of `o` (NaN: clear).
    #[inline(always)]
    pub fn le_mask(self, o: Self) -> u32 {
        // SAFETY: SSE baseline.
        unsafe { _mm_movemask_ps(_mm_cmple_ps(self.0, o.0)) as u32 }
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

    #[inline(always)]
    pub fn sub(self, o: Self) -> Self {
        Self([0, 1, 2, 3].map(|k| self.0[k] - o.0[k]))
    }

    #[inline(always)]
    pub fn mul(self, o: Self) -> Self {
        Self([0, 1, 2, 3].map(|k| self.0[k] * o.0[k]))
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

    /// Bit `k` set where lane `k` of `self` is ≤ that of `o` (NaN: clear).
    #[inline(always)]
    pub fn le_mask(self, o: Self) -> u32 {
        (0..4).fold(0, |m, k| m | (u32::from(self.0[k] <= o.0[k]) << k))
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
        assert_eq!(a.le_mask(acc), 0b0010);
        assert_eq!(
            F4::splat(3.0).sub(F4::splat(1.0)).mul(F4::splat(2.0)).to_array(),
            [4.0; 4]
        );
    }
}
