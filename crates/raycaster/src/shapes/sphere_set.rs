//! Many spheres in one array with a BVH of their own (a point cloud, a
//! molecule, the `s` lines of an NFF file): no per-sphere object, tag or
//! string. Like a [`super::Mesh`] it answers the questions of any shape,
//! so the scene holds the whole set as one primitive.
//!
//! Storage ([`SphereStore`]) is 16 bytes a sphere when that loses nothing,
//! else 32: each sphere is kept in the first of these that gives back its
//! `f64` centre and radius bit for bit —
//! - **decimal fixed point**: four `i32` `m` with one scale `10^k` for the
//!   whole set, the value being `m / 10^k` (one correctly rounded `f64`
//!   division, which is what parsing the decimal text gives: a text file
//!   written with a fixed number of decimals, like most NFF files);
//! - **`f32`**: four `f32` (a binary PLY's values);
//! - **`f64`**: the [`Sphere`] itself.
//!
//! The check is on the values, not on the text, so the spheres, and the
//! images, are exactly those of the `f64` values read.
//!
//! Each member is intersected by [`Sphere`]'s own closed-form code, so the
//! guarantees are the sphere's (cancellation-free roots, error-bounded hit
//! points); the walk keeps a [`Candidate`] and the winner's full hit is
//! solved once more, for that sphere alone.

use super::{Candidate, Shape, Sphere};
#[cfg(target_arch = "x86_64")]
use crate::accel::bvh::has_avx2_fma;
use crate::accel::Bvh;
use crate::geometry::{Aabb, Hit, Ray};
use crate::math::Vec3;
use rayon::prelude::*;

/// Largest decimal exponent of the fixed-point form (`10^22` is the
/// largest power of ten that is exact in `f64`).
const MAX_DECIMALS: usize = 22;

/// `10^k` for `k` in `0..=MAX_DECIMALS`, exact.
const POW10: [f64; MAX_DECIMALS + 1] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// Spheres in one of three exact encodings (see the module docs), in some
/// order (a file's, or a BVH's).
#[derive(Clone, Debug, PartialEq)]
pub enum SphereStore {
    /// `[x, y, z, r]` = `m / 10^decimals`.
    Fixed {
        /// The decimal exponent `k` of the scale.
        decimals: u8,
        /// `[x, y, z, r]` times `10^k`, exactly.
        values: Vec<[i32; 4]>,
    },
    /// `[x, y, z, r]` in `f32`, exactly.
    Single(Vec<[f32; 4]>),
    /// The spheres as they are.
    Double(Vec<Sphere>),
}

impl Default for SphereStore {
    fn default() -> Self {
        SphereStore::Fixed {
            decimals: 0,
            values: Vec::new(),
        }
    }
}

/// `1 / 10^k` rounded to nearest, which is the literal `1e-k` (a
/// correctly rounded division of exact values; a test checks it).
const INV_POW10: [f64; MAX_DECIMALS + 1] = [
    1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14, 1e-15, 1e-16, 1e-17,
    1e-18, 1e-19, 1e-20, 1e-21, 1e-22,
];

/// `10^k` and `1 / 10^k` rounded to nearest, without a division.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) fn pow10_and_inverse(k: u8) -> (f64, f64) {
    (POW10[k as usize], INV_POW10[k as usize])
}

/// `x · 10^k` as an `i32` when `m / 10^k` gives `x` back exactly.
#[inline]
fn fixed(x: f64, k: usize) -> Option<i32> {
    let m = (x * POW10[k]).round();
    // Bits, not `==`: −0 must not come back as +0.
    (m.abs() < 2_147_483_648.0 && (m as i32 as f64 / POW10[k]).to_bits() == x.to_bits()).then_some(m as i32)
}

/// The fewest decimals, from `from` up, that hold `x` exactly.
#[inline]
fn decimals_for(x: f64, from: usize) -> Option<usize> {
    (from..=MAX_DECIMALS).find(|&k| fixed(x, k).is_some())
}

/// `x` as an `f32` when that is exact.
#[inline]
fn single(x: f64) -> Option<f32> {
    let y = x as f32;
    ((y as f64).to_bits() == x.to_bits()).then_some(y)
}

impl SphereStore {
    /// An empty store with room for `n` spheres in the fixed-point form.
    pub fn with_capacity(n: usize) -> Self {
        SphereStore::Fixed {
            decimals: 0,
            values: Vec::with_capacity(n),
        }
    }

    /// Number of spheres.
    #[inline]
    pub fn len(&self) -> usize {
        match self {
            SphereStore::Fixed { values, .. } => values.len(),
            SphereStore::Single(v) => v.len(),
            SphereStore::Double(v) => v.len(),
        }
    }

    /// Whether there are none.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes a sphere takes.
    pub fn bytes_per_sphere(&self) -> usize {
        match self {
            SphereStore::Fixed { .. } => 16,
            SphereStore::Single(_) => 16,
            SphereStore::Double(_) => std::mem::size_of::<Sphere>(),
        }
    }

    /// Sphere `i`, exactly as it was pushed.
    #[inline(always)]
    pub fn get(&self, i: usize) -> Sphere {
        match self {
            SphereStore::Fixed { decimals, values } => {
                let s = POW10[*decimals as usize];
                let m = values[i];
                Sphere::new(
                    Vec3::new(m[0] as f64 / s, m[1] as f64 / s, m[2] as f64 / s),
                    m[3] as f64 / s,
                )
            }
            SphereStore::Single(v) => {
                let m = v[i];
                Sphere::new(Vec3::new(m[0] as f64, m[1] as f64, m[2] as f64), m[3] as f64)
            }
            SphereStore::Double(v) => v[i],
        }
    }

    /// Appends `s` (finite centre, positive radius), moving the store to a
    /// wider form when the current one cannot hold it exactly.
    pub fn push(&mut self, s: Sphere) {
        let c = [s.center.x, s.center.y, s.center.z, s.radius];
        match self {
            SphereStore::Fixed { decimals, values } => {
                let mut k = *decimals as usize;
                for &x in &c {
                    match decimals_for(x, k) {
                        Some(d) => k = d,
                        None => return self.widen_and_push(s),
                    }
                }
                if k > *decimals as usize {
                    let factor = POW10[k - *decimals as usize];
                    // Rescaling is exact while the products fit in i32.
                    let fits = values
                        .iter()
                        .all(|m| m.iter().all(|&x| (x as f64 * factor).abs() < 2_147_483_648.0));
                    if !fits {
                        return self.widen_and_push(s);
                    }
                    for m in values.iter_mut() {
                        *m = m.map(|x| (x as f64 * factor) as i32);
                    }
                    *decimals = k as u8;
                }
                let m = c.map(|x| fixed(x, k).expect("decimals_for checked it"));
                values.push(m);
            }
            SphereStore::Single(v) => match (single(c[0]), single(c[1]), single(c[2]), single(c[3])) {
                (Some(x), Some(y), Some(z), Some(r)) => v.push([x, y, z, r]),
                _ => self.widen_and_push(s),
            },
            SphereStore::Double(v) => v.push(s),
        }
    }

    /// Appends the sphere whose centre and radius are the decimals
    /// `mantissas[i] / 10^decimals[i]` (radius non-negative), as a reader
    /// that has just parsed them from text knows them, without the
    /// divisions of [`SphereStore::push`]: scaled to the store's common
    /// number of decimals, each is the same rational number, so
    /// [`SphereStore::get`] gives the same correctly rounded value that
    /// parsing the text gives. Returns false, and appends nothing, where
    /// that does not fit the fixed-point form as it is (a wider form, more
    /// decimals than the store has, a value past `i32`): the caller then
    /// pushes the parsed sphere instead.
    #[inline(always)]
    pub fn push_decimal(&mut self, mantissas: [i64; 4], decimals: [u8; 4]) -> bool {
        const POW10_INT: [i64; 10] = [
            1,
            10,
            100,
            1_000,
            10_000,
            100_000,
            1_000_000,
            10_000_000,
            100_000_000,
            1_000_000_000,
        ];
        let SphereStore::Fixed { decimals: k, values } = self else {
            return false;
        };
        let mut m = [0i32; 4];
        for i in 0..4 {
            let Some(&f) = POW10_INT.get((*k).wrapping_sub(decimals[i]) as usize) else {
                return false;
            };
            match i32::try_from(mantissas[i].saturating_mul(f)) {
                Ok(x) => m[i] = x,
                Err(_) => return false,
            }
        }
        values.push(m);
        true
    }

    /// Moves to the next wider form that holds everything so far and `s`,
    /// then appends `s`.
    fn widen_and_push(&mut self, s: Sphere) {
        let n = self.len() + 1;
        let all = (0..self.len()).map(|i| self.get(i)).chain([s]);
        let as_single: Option<Vec<[f32; 4]>> = if matches!(self, SphereStore::Fixed { .. }) {
            let mut v = Vec::with_capacity(n);
            let mut ok = true;
            for t in all.clone() {
                match (
                    single(t.center.x),
                    single(t.center.y),
                    single(t.center.z),
                    single(t.radius),
                ) {
                    (Some(x), Some(y), Some(z), Some(r)) => v.push([x, y, z, r]),
                    _ => {
                        ok = false;
                        break;
                    }
                }
            }
            ok.then_some(v)
        } else {
            None
        };
        *self = match as_single {
            Some(v) => SphereStore::Single(v),
            None => SphereStore::Double(all.collect()),
        };
    }

    /// The same spheres in the order `order` (position `i` holds sphere
    /// `order[i]`), in the same form.
    /// The traversal reads them in that order, so they go into a buffer
    /// backed by huge pages where it is large (`accel::huge_pages`).
    fn permuted(&self, order: &[u32]) -> Self {
        fn gather<T: Copy + Send + Sync>(v: &[T], order: &[u32]) -> Vec<T> {
            let mut out = crate::accel::huge_pages::vec_with_capacity(order.len());
            // Into the capacity just reserved (huge pages), in parallel.
            out.par_extend(order.par_iter().map(|&i| v[i as usize]));
            out
        }
        match self {
            SphereStore::Fixed { decimals, values } => SphereStore::Fixed {
                decimals: *decimals,
                values: gather(values, order),
            },
            SphereStore::Single(v) => SphereStore::Single(gather(v, order)),
            SphereStore::Double(v) => SphereStore::Double(gather(v, order)),
        }
    }

    /// Frees unused capacity.
    pub fn shrink_to_fit(&mut self) {
        match self {
            SphereStore::Fixed { values, .. } => values.shrink_to_fit(),
            SphereStore::Single(v) => v.shrink_to_fit(),
            SphereStore::Double(v) => v.shrink_to_fit(),
        }
    }
}

impl FromIterator<Sphere> for SphereStore {
    fn from_iter<I: IntoIterator<Item = Sphere>>(iter: I) -> Self {
        let mut s = SphereStore::default();
        for x in iter {
            s.push(x);
        }
        s.shrink_to_fit();
        s
    }
}

/// A set of spheres (see the module docs).
#[derive(Clone, Debug)]
pub struct SphereSet {
    /// The spheres in BVH order.
    spheres: SphereStore,
    /// The file's number of each stored sphere.
    ids: Vec<u32>,
    /// Per stored sphere: its colour, or empty.
    colors: Vec<[f32; 3]>,
    bvh: Bvh,
}

impl SphereSet {
    /// The set of `spheres` (file order), coloured by `colors` (empty, or
    /// one per sphere). Every radius must be positive and every centre
    /// finite; `None` when there are no spheres.
    pub fn new(spheres: Vec<Sphere>, colors: Vec<[f32; 3]>) -> Option<Self> {
        Self::from_store(&spheres.into_iter().collect(), &colors)
    }

    /// The set of the spheres of `store` (file order), coloured by
    /// `colors` (empty, or one per sphere), kept in the same form; `None`
    /// when there are no spheres.
    pub fn from_store(store: &SphereStore, colors: &[[f32; 3]]) -> Option<Self> {
        if store.is_empty() {
            return None;
        }
        debug_assert!(colors.is_empty() || colors.len() == store.len());
        // Leaves are tested four spheres at a time (AVX2): the SAH charges
        // a leaf one test per started four.
        let (bvh, order) = Bvh::build_blocked(store.len(), 4, |i| store.get(i).bounds());
        let spheres = store.permuted(&order);
        let colors = order.iter().filter_map(|&i| colors.get(i as usize).copied()).collect();
        Some(Self {
            spheres,
            ids: order,
            colors,
            bvh,
        })
    }

    /// Number of spheres.
    pub fn len(&self) -> usize {
        self.spheres.len()
    }

    /// Whether the set is empty (never, once built).
    pub fn is_empty(&self) -> bool {
        self.spheres.is_empty()
    }

    /// Bytes held: the spheres, their numbers and colours, and the BVH.
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.len() * (self.spheres.bytes_per_sphere() + 4)
            + std::mem::size_of_val(&self.colors[..])
            + self.bvh.memory_bytes()
    }

    /// Bytes a sphere takes in the set's form (16 or 32).
    pub fn bytes_per_sphere(&self) -> usize {
        self.spheres.bytes_per_sphere()
    }
}

impl Shape for SphereSet {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = self.intersect_candidate(ray)?;
        self.hit_from(ray, &c)
    }

    #[inline]
    fn intersect_candidate(&self, ray: &Ray) -> Option<Candidate> {
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() && ray.dir != Vec3::ZERO {
            // SAFETY: the CPU has what the copy is compiled for.
            return unsafe { self.closest_avx2(ray) };
        }
        self.closest_portable(ray)
    }

    #[inline]
    fn intersect_t(&self, ray: &Ray) -> Option<f64> {
        self.intersect_candidate(ray).map(|c| c.t)
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if has_avx2_fma() && ray.dir != Vec3::ZERO {
            // SAFETY: as above.
            return unsafe { self.occluded_avx2(ray) };
        }
        self.occluded_portable(ray)
    }

    /// Every member's crossings, added up.
    fn crossings(&self, ray: &Ray) -> u32 {
        let (mut r, mut n) = (*ray, 0);
        self.bvh.traverse(&mut r, false, |k, r| {
            n += self.spheres.get(k).crossings(r);
            false
        });
        n
    }

    fn hit_from(&self, ray: &Ray, c: &Candidate) -> Option<Hit> {
        let k = c.slot as usize;
        let mut hit = self.spheres.get(k).intersect(ray)?;
        hit.primitive = c.primitive;
        if let Some(col) = self.colors.get(k) {
            hit.vertex_color = Some(crate::math::Color::new(col[0] as f64, col[1] as f64, col[2] as f64));
        }
        Some(hit)
    }

    fn bounds(&self) -> Aabb {
        self.bvh.bounds()
    }
}

impl SphereSet {
    /// The closest hit, one sphere at a time (the reference that the AVX2
    /// copy must equal).
    #[inline]
    fn closest_portable(&self, ray: &Ray) -> Option<Candidate> {
        let mut r = *ray;
        let mut best = None;
        self.bvh
            .traverse(&mut r, false, |k, r| match self.spheres.get(k).intersect_t(r) {
                Some(t) => {
                    r.t_max = t;
                    best = Some(self.candidate(k, t));
                    true
                }
                None => false,
            });
        best
    }

    #[inline]
    fn occluded_portable(&self, ray: &Ray) -> bool {
        let mut r = *ray;
        self.bvh.traverse(&mut r, true, |k, r| self.spheres.get(k).occluded(r))
    }

    #[inline(always)]
    fn candidate(&self, k: usize, t: f64) -> Candidate {
        Candidate {
            t,
            primitive: self.ids[k],
            slot: k as u32,
            barycentrics: [0.0; 2],
            member: 0,
            surface: 0,
        }
    }

    /// Tests spheres `first .. first + count` four at a time (the store's
    /// last few one at a time), shortening `ray` to the closest hit, and
    /// returns its slot and t. With `any_hit` it stops at the first.
    /// Always inlined into the walks (compiled for AVX2), with the ray's
    /// lanes set up once per ray.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn leaf_avx2(
        &self,
        lanes: &super::sphere_lanes::RayLanes4,
        first: usize,
        count: usize,
        ray: &mut Ray,
        any_hit: bool,
    ) -> Option<(usize, f64)> {
        let (end, len) = (first + count, self.spheres.len());
        let mut best = None;
        let mut k = first;
        while k < end {
            if k + 4 > len {
                if let Some(t) = self.spheres.get(k).intersect_t(ray) {
                    ray.t_max = t;
                    best = Some((k, t));
                    if any_hit {
                        return best;
                    }
                }
                k += 1;
                continue;
            }
            // SAFETY: four spheres from `k` exist; the CPU has AVX2.
            let spheres = unsafe { self.spheres.lanes4(k) };
            // SAFETY: the CPU has AVX2 (caller).
            let (mut m, t) =
                unsafe { super::sphere_lanes::closest_roots4(&spheres, lanes, ray.t_max, (end - k).min(4)) };
            // The first of the closest, as testing one by one would keep.
            let mut lane: Option<usize> = None;
            while m != 0 {
                let j = m.trailing_zeros() as usize;
                m &= m - 1;
                if lane.is_none_or(|b| t[j] < t[b]) {
                    lane = Some(j);
                }
            }
            if let Some(j) = lane {
                ray.t_max = t[j];
                best = Some((k + j, t[j]));
                if any_hit {
                    return best;
                }
            }
            k += 4;
        }
        best
    }

    /// [`SphereSet::closest_portable`] with the walk and four spheres at a
    /// time in AVX2: the same bits.
    ///
    /// # Safety
    /// The CPU must have AVX2, BMI1 and POPCNT; the ray's direction must
    /// not be zero.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    unsafe fn closest_avx2(&self, ray: &Ray) -> Option<Candidate> {
        let mut best = None;
        let lanes = super::sphere_lanes::RayLanes4::new(ray);
        // SAFETY: the CPU has AVX2 (caller).
        unsafe {
            self.bvh.walk_avx2(
                &mut ray.clone(),
                false,
                |first: usize, count: usize, r: &mut Ray| match self.leaf_avx2(&lanes, first, count, r, false) {
                    Some((k, t)) => {
                        best = Some(self.candidate(k, t));
                        true
                    }
                    None => false,
                },
            )
        };
        best
    }

    /// Whether any sphere lies along `ray`, four at a time in AVX2.
    ///
    /// # Safety
    /// As for [`SphereSet::closest_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,popcnt")]
    unsafe fn occluded_avx2(&self, ray: &Ray) -> bool {
        let lanes = super::sphere_lanes::RayLanes4::new(ray);
        // SAFETY: the CPU has AVX2 (caller).
        unsafe {
            self.bvh
                .walk_avx2(&mut ray.clone(), true, |first: usize, count: usize, r: &mut Ray| {
                    self.leaf_avx2(&lanes, first, count, r, true).is_some()
                })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;
    use crate::render::sampling::PixelRng;

    fn cloud(n: usize) -> Vec<Sphere> {
        let mut rng = PixelRng::for_pixel(8, 1);
        (0..n)
            .map(|_| {
                let c = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 10.0;
                Sphere::new(c, 0.05 + 0.2 * rng.next_f64())
            })
            .collect()
    }

    /// Each form gives back exactly what was pushed, and a store moves to
    /// a wider form only when it must.
    #[test]
    fn stores_give_back_the_exact_values() {
        let s = |x: f64, y: f64, z: f64, r: f64| Sphere::new(Vec3::new(x, y, z), r);
        let decimal = [s(12.345678, -0.000001, 19.999999, 0.0555556), s(0.0, -0.5, 3.0, 0.01)];
        let store: SphereStore = decimal.iter().copied().collect();
        assert!(matches!(store, SphereStore::Fixed { decimals: 7, .. }), "{store:?}");
        for (i, x) in decimal.iter().enumerate() {
            assert_eq!(store.get(i), *x);
        }
        // −0 is kept as −0 (the fixed form cannot, the f32 form can).
        let store: SphereStore = [s(-0.0, 1.0, 2.0, 0.5)].into_iter().collect();
        assert!(matches!(store, SphereStore::Single(_)));
        assert_eq!(store.get(0).center.x.to_bits(), (-0.0f64).to_bits());
        // f32 values (a binary PLY) stay f32; one value that is neither
        // short decimal nor f32 moves everything to f64.
        let f = |x: f32| x as f64;
        let mut store: SphereStore = [s(f(1.1), f(2.2), f(3.3), f(0.1))].into_iter().collect();
        assert!(matches!(store, SphereStore::Single(_)));
        store.push(s(1e-30, 0.1, 0.2, 0.3));
        assert!(matches!(store, SphereStore::Double(_)));
        assert_eq!(store.get(0), s(f(1.1), f(2.2), f(3.3), f(0.1)));
        assert_eq!(store.get(1), s(1e-30, 0.1, 0.2, 0.3));
        // Random decimals with 6 places: fixed, exact after rescaling.
        let mut rng = PixelRng::for_pixel(3, 3);
        let mut store = SphereStore::default();
        let mut all = Vec::new();
        for i in 0..2000 {
            let d = |x: f64, k: i32| (x * 10f64.powi(k)).round() / 10f64.powi(k);
            let k = if i < 100 { 2 } else { 6 };
            let t = s(
                d(20.0 * rng.next_f64(), k),
                d(rng.next_f64() - 0.5, k),
                d(-7.0, k),
                d(0.01 + 0.04 * rng.next_f64(), k),
            );
            store.push(t);
            all.push(t);
        }
        assert!(
            matches!(store, SphereStore::Fixed { decimals: 6, .. }),
            "{:?}",
            store.bytes_per_sphere()
        );
        assert!(all.iter().enumerate().all(|(i, x)| store.get(i) == *x));
        // The set keeps the form, in BVH order.
        let a = SphereSet::from_store(&store, &[]).unwrap();
        assert_eq!(a.spheres, store.permuted(&a.ids));
    }

    /// The set finds the same closest sphere, distance and hit as testing
    /// every sphere on its own, and counts the same crossings.
    #[test]
    fn agrees_with_its_spheres_one_by_one() {
        let spheres = cloud(5000);
        let set = SphereSet::new(spheres.clone(), vec![[0.5, 0.25, 1.0]; 5000]).unwrap();
        let mut rng = PixelRng::for_pixel(2, 7);
        let mut hits = 0;
        for _ in 0..3000 {
            let o = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 12.0 - Vec3::ONE;
            let d = Vec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, rng.next_f64() - 0.5).normalize();
            let ray = Ray::new(o, d);
            let brute = spheres
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.intersect_t(&ray).map(|t| (t, i)))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            let got = set.intersect(&ray);
            assert_eq!(set.occluded(&ray), brute.is_some());
            let all: u32 = spheres.iter().map(|s| s.crossings(&ray)).sum();
            assert_eq!(set.crossings(&ray), all);
            match (brute, got) {
                (None, None) => {}
                (Some((t, i)), Some(h)) => {
                    assert_eq!(h.t, t);
                    assert_eq!(h.primitive as usize, i);
                    assert_eq!(h, {
                        let mut e = spheres[i].intersect(&ray).unwrap();
                        e.primitive = i as u32;
                        e.vertex_color = Some(crate::math::Color::new(0.5, 0.25, 1.0));
                        e
                    });
                    hits += 1;
                }
                other => panic!("{other:?}"),
            }
        }
        assert!(hits > 300, "{hits}");
        assert!(SphereSet::new(Vec::new(), Vec::new()).is_none());
    }

    /// The AVX2 walk with four spheres a pass gives bit for bit what the
    /// portable one gives (which tests one sphere at a time with
    /// `Sphere`'s own code), in every store form, for rays from inside,
    /// rays grazing a sphere, and intervals ending near a root.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_walk_equals_the_portable_one_in_every_store_form() {
        if !has_avx2_fma() {
            return;
        }
        let mut rng = PixelRng::for_pixel(5, 9);
        let mut u = || rng.next_f64();
        let d3 = |x: f64| (x * 1e3).round() / 1e3;
        let mut forms = [Vec::new(), Vec::new(), Vec::new()];
        for i in 0..3001 {
            // Overlapping spheres of very different sizes (like shells).
            let (c, r) = (Vec3::new(u(), u(), u()) * 8.0, 0.01 + 2.0 * u().powi(3));
            forms[0].push(Sphere::new(c.map(d3), d3(r).max(0.001)));
            forms[1].push(Sphere::new(c.as_vec3().as_dvec3(), r as f32 as f64));
            forms[2].push(Sphere::new(c + Vec3::splat(1e-13 * i as f64), r));
        }
        let (mut checked, mut hits) = (0, 0);
        for (f, spheres) in forms.into_iter().enumerate() {
            let set = SphereSet::new(spheres.clone(), Vec::new()).unwrap();
            let expected = [
                SphereStore::Fixed {
                    decimals: 0,
                    values: Vec::new(),
                },
                SphereStore::Single(Vec::new()),
                SphereStore::Double(Vec::new()),
            ];
            assert_eq!(
                std::mem::discriminant(&set.spheres),
                std::mem::discriminant(&expected[f]),
                "form {f}"
            );
            for k in 0..4000 {
                let target = spheres[k % spheres.len()];
                let o = match k % 4 {
                    // From inside a sphere.
                    0 => target.center,
                    _ => Vec3::new(u(), u(), u()) * 12.0 - Vec3::splat(2.0),
                };
                let mut d = (target.center - o).normalize_or(Vec3::X);
                if k % 4 == 2 {
                    // Grazing: aimed at the sphere's rim.
                    let side = d.any_orthonormal_vector() * target.radius;
                    d = (target.center + side - o).normalize();
                }
                let mut ray = Ray::new(o, d);
                if k % 5 == 3 {
                    // An interval that ends near a root.
                    ray.t_max = (target.center - o).length() - target.radius * (u() - 0.5) * 1e-9;
                }
                // SAFETY: AVX2 checked above; the direction is not zero.
                let (wide, wide_blocked) = unsafe { (set.closest_avx2(&ray), set.occluded_avx2(&ray)) };
                let (narrow, narrow_blocked) = (set.closest_portable(&ray), set.occluded_portable(&ray));
                assert_eq!(wide_blocked, narrow_blocked, "form {f}, ray {k}");
                match (wide, narrow) {
                    (None, None) => {}
                    (Some(a), Some(b)) => {
                        assert_eq!(
                            (a.t.to_bits(), a.primitive),
                            (b.t.to_bits(), b.primitive),
                            "form {f}, ray {k}"
                        );
                        hits += 1;
                    }
                    other => panic!("form {f}, ray {k}: {other:?}"),
                }
                checked += 1;
            }
        }
        assert!(checked == 12000 && hits > 6000, "{hits}");
    }

    /// The division-free decoding of the four-sphere test gives the
    /// correctly rounded `m / 10^k` for every scale: all `m` up to 2^20 in
    /// magnitude for k = 1 ..= 9, and a million random `i32` for every k.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fused_division_is_correctly_rounded() {
        use std::arch::x86_64::*;
        if !has_avx2_fma() {
            return;
        }
        for k in 0..=MAX_DECIMALS as u8 {
            assert_eq!(
                pow10_and_inverse(k).1.to_bits(),
                (1.0 / POW10[k as usize]).to_bits(),
                "1 / 10^{k}"
            );
        }
        let check = |m: [i32; 4], k: u8| {
            let (s, inv_s) = pow10_and_inverse(k);
            // SAFETY: the CPU has AVX2 and FMA.
            let got = unsafe {
                let a = _mm256_set_pd(m[3] as f64, m[2] as f64, m[1] as f64, m[0] as f64);
                let q = super::super::sphere_lanes::divide(a, _mm256_set1_pd(s), _mm256_set1_pd(inv_s));
                let mut out = [0.0; 4];
                _mm256_storeu_pd(out.as_mut_ptr(), q);
                out
            };
            for l in 0..4 {
                assert_eq!(got[l].to_bits(), (m[l] as f64 / s).to_bits(), "{} / 10^{k}", m[l]);
            }
        };
        for k in 1..=9 {
            for m in (-(1 << 20)..(1 << 20)).step_by(4) {
                check([m, m + 1, m + 2, m + 3], k);
            }
        }
        let mut rng = PixelRng::for_pixel(11, 13);
        for k in 0..=MAX_DECIMALS as u8 {
            for _ in 0..250_000 {
                let m = [0; 4].map(|_| rng.next_u64() as i32);
                check(m, k);
            }
            check([i32::MIN, i32::MAX, -1, 1], k);
        }
    }
}
