//! The nearest-plan-state kernel: for every achieved goal of an episode, the
//! squared distance to the closest state of one plan and that state's index.
//!
//! Achieved goals are held structure-of-arrays ([`Soa`]: D rows of T floats,
//! padded to a multiple of [`LANES`]), so the kernel vectorises across time
//! steps: a block of steps stays in registers while the plan states stream
//! past, `d2 = (g_0 - p_k,0)^2`, then `d2 = fma(g_d - p_k,d, g_d - p_k,d, d2)`
//! for d = 1..D in order, and `if d2 < best { best = d2; idx = k }` lane by
//! lane. That is exactly the arithmetic of [`crate::reward::sq_dist`] /
//! [`crate::reward::nearest`]:
//!
//! - the reference starts from `s = 0` and adds every term with a fused
//!   multiply-add; its first step `fma(x, x, +0)` rounds the exact square
//!   once, just like the kernel's plain `x * x` (a square is never -0);
//! - `g - p` is the negation of the reference's `p - g`, and negation is
//!   exact, so the products (and fused products) are the same bit for bit;
//! - `best = min(d2, best)` takes `d2` exactly when `d2 < best` (no NaN can
//!   occur: inputs are finite and the sum of non-negative squares at worst
//!   overflows to +inf), and the index moves only on a strict decrease, so
//!   ties keep the first state.
//!
//! The results are therefore bit-identical to the scalar reward on every path.
//! `f32::mul_add` is exact on every target (a single rounding, IEEE fma); it
//! is fast where the CPU has FMA (one instruction) and a libm call where it
//! has not, which is why the vector paths need FMA hardware.
//!
//! Three versions exist, each checked against the scalar reference in the
//! tests:
//! - [`KernelKind::Avx512`]: hand-written AVX-512F (16 lanes, two blocks of
//!   16 steps per pass over the plan, the index moved with a masked move);
//! - [`KernelKind::Avx2`]: hand-written AVX2 + FMA (8 lanes);
//! - [`KernelKind::Portable`]: plain Rust for the baseline target (SSE2 on
//!   x86-64, where `mul_add` is a libm call: correct, slow), the fallback.
//!
//! [`KernelKind::detect`] picks the fastest one the CPU runs, at run time.

use crate::geometry::{MAZE_SUCCESS_TOL, PUSH_SUCCESS_TOL};
use crate::scenario::Scenario;

/// Time steps per block of the padded layout (one AVX-512 register of f32).
pub const LANES: usize = 16;

/// Which compiled version of the kernel runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KernelKind {
    /// The kernel compiled for the baseline target (SSE2 on x86-64).
    Portable,
    /// The kernel written with AVX2 and FMA intrinsics (x86 only, needs both CPU features).
    Avx2,
    /// The kernel written with AVX-512F intrinsics (x86 only, needs the CPU feature).
    Avx512,
}

impl KernelKind {
    /// Every kernel, slowest first (whether or not this CPU runs it).
    pub const ALL: [KernelKind; 3] = [KernelKind::Portable, KernelKind::Avx2, KernelKind::Avx512];

    /// The fastest kernel this CPU runs: AVX-512F, else AVX2 + FMA, else portable.
    pub fn detect() -> Self {
        if KernelKind::Avx512.is_available() {
            KernelKind::Avx512
        } else if KernelKind::Avx2.is_available() {
            KernelKind::Avx2
        } else {
            KernelKind::Portable
        }
    }

    /// The kernels this CPU runs, slowest first (always starts with `Portable`).
    pub fn available() -> impl Iterator<Item = KernelKind> {
        KernelKind::ALL.into_iter().filter(|k| k.is_available())
    }

    /// Whether this CPU can run the kernel (detected at run time).
    pub fn is_available(self) -> bool {
        match self {
            KernelKind::Portable => true,
            #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
            KernelKind::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
            KernelKind::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(any(target_arch = "x86_64", target_arch = "x86")))]
            KernelKind::Avx2 | KernelKind::Avx512 => false,
        }
    }

    /// The kernel of a [`KernelKind::name`], if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        KernelKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// A short name for logs and bench output.
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Portable => "portable",
            KernelKind::Avx2 => "avx2",
            KernelKind::Avx512 => "avx512",
        }
    }
}

/// Achieved goals of (part of) an episode, structure-of-arrays: row d holds
/// coordinate d of every step, `stride` floats per row (zero padding after
/// `steps`).
#[derive(Debug, Clone, Default)]
pub struct Soa {
    dim: usize,
    steps: usize,
    stride: usize,
    data: Vec<f32>,
}

impl Soa {
    /// Loads every step of `achieved` (T x `dim`, row-major).
    pub fn load(&mut self, achieved: &[f32], dim: usize) {
        let steps = achieved.len() / dim;
        self.reset(dim, steps);
        for (t, g) in achieved.chunks_exact(dim).enumerate() {
            for (d, &v) in g.iter().enumerate() {
                self.data[d * self.stride + t] = v;
            }
        }
    }

    /// Loads the steps listed in `steps` (in that order) of `achieved`.
    pub fn gather(&mut self, achieved: &[f32], dim: usize, steps: &[u32]) {
        self.reset(dim, steps.len());
        for (j, &t) in steps.iter().enumerate() {
            let g = &achieved[t as usize * dim..(t as usize + 1) * dim];
            for (d, &v) in g.iter().enumerate() {
                self.data[d * self.stride + j] = v;
            }
        }
    }

    /// Number of steps held.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Floats per row: `steps` rounded up to a multiple of [`LANES`].
    pub fn stride(&self) -> usize {
        self.stride
    }

    fn reset(&mut self, dim: usize, steps: usize) {
        self.dim = dim;
        self.steps = steps;
        self.stride = steps.div_ceil(LANES) * LANES;
        self.data.clear();
        self.data.resize(dim * self.stride, 0.0);
    }

    /// Row `d`, `stride` floats.
    fn row(&self, d: usize) -> &[f32] {
        &self.data[d * self.stride..(d + 1) * self.stride]
    }
}

/// For each step j of `soa`: `best[j]` = the smallest squared distance to a
/// state of `plan` (row-major, D = the soa's dim) and `idx[j]` its index, the
/// first one on ties. `best` and `idx` must hold at least `soa.stride()`
/// values; entries past `soa.steps()` are padding.
///
/// Panics if `kind` is not available on this CPU.
pub fn nearest(kind: KernelKind, soa: &Soa, plan: &[f32], best: &mut [f32], idx: &mut [u32]) {
    nearest_prefetching(kind, soa, plan, &[], best, idx)
}

/// [`nearest`], asking the CPU meanwhile to load `ahead` (the plan to be
/// scored later) into the cache, a few lines per block of steps, so that
/// the loads overlap the arithmetic without ever waiting for a free
/// line-fill buffer. A hint only: the results do not depend on it.
pub fn nearest_prefetching(
    kind: KernelKind,
    soa: &Soa,
    plan: &[f32],
    ahead: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    assert!(
        best.len() >= soa.stride && idx.len() >= soa.stride,
        "scratch too small"
    );
    assert_eq!(
        plan.len() % soa.dim.max(1),
        0,
        "plan is not a whole number of states"
    );
    assert_eq!(soa.data.len(), soa.dim * soa.stride, "soa not loaded");
    let (best, idx) = (&mut best[..soa.stride], &mut idx[..soa.stride]);
    match kind {
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx512 if KernelKind::Avx512.is_available() => {
            // SAFETY: `nearest_avx512` only needs the CPU to support
            // AVX-512F, which `is_available` has just checked at run time.
            unsafe { simd::nearest_avx512(soa, plan, ahead, best, idx) }
        }
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx2 if KernelKind::Avx2.is_available() => {
            // SAFETY: `nearest_avx2` only needs the CPU to support AVX2 and
            // FMA, which `is_available` has just checked at run time.
            unsafe { simd::nearest_avx2(soa, plan, ahead, best, idx) }
        }
        KernelKind::Avx2 | KernelKind::Avx512 => {
            panic!("the {} kernel is not available on this CPU", kind.name())
        }
        KernelKind::Portable => {
            prefetch(ahead);
            nearest_portable(soa, plan, best, idx)
        }
    }
}

/// Asks the CPU to start loading `data` into the cache (a hint; no effect on results).
#[inline(always)]
pub(crate) fn prefetch(data: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    for line in data.chunks(16) {
        // SAFETY: prefetching never faults and has no observable effect.
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                line.as_ptr().cast(),
            )
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// `ahead` cut into `parts` pieces of whole cache lines (the last ones may be empty).
#[inline(always)]
fn prefetch_parts(ahead: &[f32], parts: usize) -> std::slice::Chunks<'_, f32> {
    let per = ahead.len().div_ceil(parts.max(1)).div_ceil(16).max(1) * 16;
    ahead.chunks(per)
}

/// The portable kernel, specialised for the state dimension (6 pushing, 2 maze).
fn nearest_portable(soa: &Soa, plan: &[f32], best: &mut [f32], idx: &mut [u32]) {
    match soa.dim {
        6 => nearest_lanes::<6>(&soa.data, soa.stride, plan, best, idx),
        2 => nearest_lanes::<2>(&soa.data, soa.stride, plan, best, idx),
        3 => nearest_lanes::<3>(&soa.data, soa.stride, plan, best, idx),
        _ => nearest_any_dim(soa, plan, best, idx),
    }
}

/// The portable vector kernel for D = `D`: blocks of [`LANES`] steps, plan
/// states streamed past them.
fn nearest_lanes<const D: usize>(
    g: &[f32],
    stride: usize,
    plan: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    let rows: [&[f32]; D] = std::array::from_fn(|d| &g[d * stride..(d + 1) * stride]);
    for ((c, bout), iout) in (0..stride)
        .step_by(LANES)
        .zip(best.chunks_exact_mut(LANES))
        .zip(idx.chunks_exact_mut(LANES))
    {
        let gv: [&[f32; LANES]; D] =
            std::array::from_fn(|d| rows[d][c..c + LANES].try_into().expect("whole block"));
        let mut bv = [f32::INFINITY; LANES];
        let mut iv = [0u32; LANES];
        for (k, p) in plan.chunks_exact(D).enumerate() {
            // the arithmetic of `reward::sq_dist(state, g)` (see the module docs)
            let mut d2 = [0.0f32; LANES];
            for l in 0..LANES {
                let x = p[0] - gv[0][l];
                d2[l] = x * x;
            }
            for d in 1..D {
                for l in 0..LANES {
                    let x = p[d] - gv[d][l];
                    d2[l] = x.mul_add(x, d2[l]);
                }
            }
            let k = k as u32;
            for l in 0..LANES {
                let closer = d2[l] < bv[l];
                bv[l] = if closer { d2[l] } else { bv[l] };
                iv[l] = if closer { k } else { iv[l] };
            }
        }
        bout.copy_from_slice(&bv);
        iout.copy_from_slice(&iv);
    }
}

/// Any other D: the same arithmetic, one step at a time.
#[inline(always)]
fn nearest_any_dim(soa: &Soa, plan: &[f32], best: &mut [f32], idx: &mut [u32]) {
    let dim = soa.dim;
    for j in 0..soa.steps {
        let mut b = f32::INFINITY;
        let mut bi = 0u32;
        for (k, p) in plan.chunks_exact(dim).enumerate() {
            let x = p[0] - soa.data[j];
            let mut d2 = x * x;
            for (d, &pd) in p.iter().enumerate().skip(1) {
                let x = pd - soa.data[d * soa.stride + j];
                d2 = x.mul_add(x, d2);
            }
            if d2 < b {
                b = d2;
                bi = k as u32;
            }
        }
        best[j] = b;
        idx[j] = bi;
    }
}

/// Marks in `out` (at least `soa.steps()` long) the steps whose achieved goal
/// succeeds against the plan's last state `last`, and returns how many do.
/// The arithmetic mirrors [`crate::reward::is_success`] (pushing: box x, y,
/// `sqrt(dx^2 + dy^2) < 0.1`; maze: position, `< 0.05`; no fused
/// multiply-add there), vectorised.
///
/// Panics if `kind` is not available on this CPU.
pub fn successes(
    kind: KernelKind,
    soa: &Soa,
    scenario: Scenario,
    last: &[f32],
    out: &mut [bool],
) -> usize {
    let (i, j, tol) = if scenario.is_push() {
        (3, 4, PUSH_SUCCESS_TOL)
    } else {
        (0, 1, MAZE_SUCCESS_TOL)
    };
    assert!(
        soa.dim > j && last.len() > j,
        "state too short for the success test"
    );
    let n = soa.steps;
    let out = &mut out[..n];
    match kind {
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx512 if KernelKind::Avx512.is_available() => {
            // SAFETY: `successes_avx512` only needs the CPU to support
            // AVX-512F, which `is_available` has just checked at run time.
            unsafe {
                simd::successes_avx512(soa.row(i), soa.row(j), last[i], last[j], sq_bound(tol), out)
            }
        }
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx2 if KernelKind::Avx2.is_available() => {
            // SAFETY: `successes_avx2` only needs the CPU to support AVX2
            // (and FMA, unused here), which `is_available` has just checked.
            unsafe {
                simd::successes_avx2(soa.row(i), soa.row(j), last[i], last[j], sq_bound(tol), out)
            }
        }
        KernelKind::Avx2 | KernelKind::Avx512 => {
            panic!("the {} kernel is not available on this CPU", kind.name())
        }
        KernelKind::Portable => {
            let (a, b) = (&soa.row(i)[..n], &soa.row(j)[..n]);
            success_lanes(a, b, last[i], last[j], tol, out)
        }
    }
}

/// The smallest `s` with `s.sqrt() >= tol` (tol > 0), so that
/// `s.sqrt() < tol` exactly when `s < sq_bound(tol)` for every f32 `s` not
/// below zero (a sum of squares never is), NaN and +inf included: the
/// correctly rounded square root is monotone, so the values passing the
/// test form an interval `[-0, bound)`.
/// The vector success tests compare with it instead of taking a square root
/// (a slow instruction). Found by bisection on the bit patterns, once per
/// tolerance (the scenarios' two constants are cached).
pub fn sq_bound(tol: f32) -> f32 {
    fn search(tol: f32) -> f32 {
        // invariant: from_bits(lo).sqrt() < tol <= from_bits(hi).sqrt()
        let (mut lo, mut hi) = (0u32, f32::INFINITY.to_bits());
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if f32::from_bits(mid).sqrt() < tol {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        f32::from_bits(hi)
    }
    static CACHE: std::sync::OnceLock<[(u32, f32); 2]> = std::sync::OnceLock::new();
    let cache = CACHE
        .get_or_init(|| [PUSH_SUCCESS_TOL, MAZE_SUCCESS_TOL].map(|t| (t.to_bits(), search(t))));
    match cache.iter().find(|(t, _)| *t == tol.to_bits()) {
        Some(&(_, bound)) => bound,
        None => search(tol),
    }
}

fn success_lanes(a: &[f32], b: &[f32], x: f32, y: f32, tol: f32, out: &mut [bool]) -> usize {
    let mut count = 0;
    for ((&ga, &gb), o) in a.iter().zip(b).zip(out.iter_mut()) {
        let dx = ga - x;
        let dy = gb - y;
        let hit = (dx * dx + dy * dy).sqrt() < tol;
        *o = hit;
        count += usize::from(hit);
    }
    count
}

/// `*x = x.exp()` for every element, bit for bit as [`f32::exp`] computes it.
///
/// The reward's exponential is libm's `expf`. On x86-64 glibc (2.28 and
/// later; the algorithm of ARM's optimized-routines) a CPU with FMA runs
/// `__expf_fma`: `x` widened to f64, `k = round(x 32/ln 2)` through the
/// 1.5 * 2^52 shift trick, `2^(k/32)` from a 32-entry table, a cubic in the
/// remainder, then one rounding to f32, with fixed fused multiply-adds. The
/// AVX-512F and AVX2 + FMA paths compute exactly those operations, 16 / 8
/// lanes at a time (inputs with |x| >= 88, infinities and NaN go to
/// [`f32::exp`]). Since the result must match whatever libm the process runs
/// with, a vector path is used only after a one-time check that
/// [`f32::exp`] agrees with it on fingerprint inputs (where glibc's non-FMA
/// build and a correctly rounded `expf` round differently) and on a spread
/// of ordinary inputs; otherwise, and for the portable kernel, every element
/// calls [`f32::exp`]. The test `exp_matches_libm_exhaustively` (ignored by
/// default; run it in release) compares every f32 input.
pub fn exp_in_place(kind: KernelKind, xs: &mut [f32]) {
    match kind {
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx512 if KernelKind::Avx512.is_available() && simd::exp_agrees(kind) => {
            // SAFETY: `exp_avx512` only needs the CPU to support AVX-512F,
            // which `is_available` has just checked at run time.
            unsafe { simd::exp_avx512(xs) }
        }
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx2 if KernelKind::Avx2.is_available() && simd::exp_agrees(kind) => {
            // SAFETY: `exp_avx2` only needs the CPU to support AVX2 and FMA,
            // which `is_available` has just checked at run time.
            unsafe { simd::exp_avx2(xs) }
        }
        _ => xs.iter_mut().for_each(|x| *x = x.exp()),
    }
}

/// Whether [`exp_in_place`] runs vectorised for `kind` in this process (the
/// kernel is available and this libm's `expf` passed the check).
pub fn exp_is_vectorised(kind: KernelKind) -> bool {
    match kind {
        KernelKind::Portable => false,
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        _ => kind.is_available() && simd::exp_agrees(kind),
        #[cfg(not(any(target_arch = "x86_64", target_arch = "x86")))]
        _ => false,
    }
}

/// The hand-written x86 kernels.
#[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
mod simd;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reward;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn check(kind: KernelKind, dim: usize, steps: usize, len: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let ach: Vec<f32> = (0..steps * dim)
            .map(|_| rng.random_range(-1.3..1.3))
            .collect();
        let plan: Vec<f32> = (0..len * dim)
            .map(|_| rng.random_range(-1.3..1.3))
            .collect();
        let mut soa = Soa::default();
        soa.load(&ach, dim);
        let mut best = vec![0.0; soa.stride()];
        let mut idx = vec![0; soa.stride()];
        nearest(kind, &soa, &plan, &mut best, &mut idx);
        for t in 0..steps {
            let (k, d2) = reward::nearest(&plan, &ach[t * dim..(t + 1) * dim]);
            assert_eq!(
                (idx[t] as usize, best[t].to_bits()),
                (k, d2.to_bits()),
                "t = {t}"
            );
        }
        // a gathered subset gives the same numbers
        let live: Vec<u32> = (0..steps as u32).filter(|t| t % 3 != 1).collect();
        soa.gather(&ach, dim, &live);
        nearest(kind, &soa, &plan, &mut best, &mut idx);
        for (j, &t) in live.iter().enumerate() {
            let t = t as usize;
            let (k, d2) = reward::nearest(&plan, &ach[t * dim..(t + 1) * dim]);
            assert_eq!((idx[j] as usize, best[j].to_bits()), (k, d2.to_bits()));
        }
    }

    #[test]
    fn every_kernel_matches_the_scalar_nearest() {
        for kind in KernelKind::available() {
            for (dim, steps, len) in [(6, 250, 50), (2, 17, 20), (3, 9, 4), (5, 13, 7), (6, 1, 2)] {
                check(kind, dim, steps, len, dim as u64 * 1000 + steps as u64);
            }
        }
    }

    #[test]
    fn successes_match_the_scalar_test() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for scenario in Scenario::ALL {
            let d = scenario.state_dim();
            let last: Vec<f32> = (0..d).map(|_| rng.random_range(-0.2..0.2)).collect();
            let ach: Vec<f32> = (0..300 * d)
                .map(|_| rng.random_range(-0.25..0.25))
                .collect();
            let mut soa = Soa::default();
            soa.load(&ach, d);
            for kind in KernelKind::available() {
                let mut out = vec![false; soa.stride()];
                let n = successes(kind, &soa, scenario, &last, &mut out);
                let want: Vec<bool> = ach
                    .chunks_exact(d)
                    .map(|g| reward::is_success(scenario, g, &last))
                    .collect();
                assert_eq!(&out[..300], &want[..]);
                assert_eq!(n, want.iter().filter(|&&w| w).count());
                assert!(n > 0 && n < 300, "{scenario}: {n}");
            }
        }
    }

    /// Compares `exp_in_place` with `f32::exp` on the inputs `bits` yields, in
    /// chunks of 4099 (not a multiple of a vector, so the tails run too).
    fn check_exp(kind: KernelKind, bits: impl Iterator<Item = u32>) -> u64 {
        let mut xs: Vec<f32> = Vec::with_capacity(4099);
        let mut checked = 0;
        let mut run = |xs: &mut Vec<f32>| {
            let mut got = xs.clone();
            exp_in_place(kind, &mut got);
            for (x, y) in xs.iter().zip(&got) {
                let want = x.exp();
                // NaN inputs: any NaN is fine (the payload is libm's business)
                assert!(
                    want.to_bits() == y.to_bits() || (want.is_nan() && y.is_nan()),
                    "{kind:?}: exp({x:e} = {:#x}) = {want:e}, got {y:e}",
                    x.to_bits()
                );
            }
            checked += xs.len() as u64;
            xs.clear();
        };
        for b in bits {
            xs.push(f32::from_bits(b));
            if xs.len() == 4099 {
                run(&mut xs);
            }
        }
        run(&mut xs);
        checked
    }

    #[test]
    fn exp_matches_libm_on_a_sample() {
        for kind in KernelKind::available() {
            // every 997th bit pattern (all signs, exponents, specials), and
            // every 251st in the range the reward uses ([-88, 0])
            let n = check_exp(kind, (0..=u32::MAX).step_by(997));
            assert!(n > 4_000_000);
            check_exp(kind, (0x8000_0000..0xc2b0_0000).step_by(251));
            check_exp(kind, [0xc27c_65d9, 0xb8ca_127e, 0x8000_0000, 0].into_iter());
        }
    }

    #[test]
    #[ignore = "every f32 input, 2^32 per kernel: run in release (about 2 minutes)"]
    fn exp_matches_libm_exhaustively() {
        for kind in KernelKind::available() {
            assert_eq!(check_exp(kind, 0..=u32::MAX), 1 << 32);
        }
    }

    #[test]
    fn exp_is_vectorised_where_it_can_be() {
        assert!(!exp_is_vectorised(KernelKind::Portable));
        for kind in KernelKind::available() {
            // informational: a libm other than glibc's x86-64 FMA expf keeps the scalar path
            eprintln!("{}: vector exp {}", kind.name(), exp_is_vectorised(kind));
        }
    }

    #[test]
    fn sq_bound_is_the_exact_threshold() {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for tol in [PUSH_SUCCESS_TOL, MAZE_SUCCESS_TOL, 0.3, 1.0, 1e-20] {
            let bound = sq_bound(tol);
            let b = bound.to_bits();
            let near = (b - 5000..b + 5000).map(f32::from_bits);
            let random = (0..20000).map(|_| f32::from_bits(rng.random::<u32>() & 0x7fff_ffff));
            let special = [
                0.0,
                -0.0,
                f32::INFINITY,
                f32::NAN,
                f32::MIN_POSITIVE,
                f32::MAX,
            ];
            for s in near.chain(random).chain(special) {
                assert_eq!(s.sqrt() < tol, s < bound, "tol {tol}, s {s:e}");
            }
        }
    }

    #[test]
    fn ties_take_the_first_state() {
        // states 0 and 2 equal, 1 and 3 equal: the first of each pair wins.
        let plan = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let ach = [0.9, 0.0, 0.0, 0.0, 0.5, 0.0];
        let mut soa = Soa::default();
        soa.load(&ach, 2);
        for kind in KernelKind::available() {
            let (mut best, mut idx) = (vec![0.0; LANES], vec![9; LANES]);
            nearest(kind, &soa, &plan, &mut best, &mut idx);
            assert_eq!(&idx[..3], &[1, 0, 0]);
        }
    }
}
