//! The nearest-plan-state kernel: for every achieved goal of an episode, the
//! squared distance to the closest state of one plan and that state's index.
//!
//! Achieved goals are held structure-of-arrays ([`Soa`]: D rows of T floats,
//! padded to a multiple of [`LANES`]), so the kernel vectorises across time
//! steps: a block of [`LANES`] steps stays in registers while the plan states
//! stream past, `d2 = sum_d (g_d - p_k,d)^2` (d = 0..D in order, no fused
//! multiply-add) and `if d2 < best { best = d2; idx = k }` lane by lane. That
//! is exactly the arithmetic of [`crate::reward::nearest`] (the first strict
//! minimum, the same `p - g` differences, and `0 + x == x` for a square), so the
//! results are bit-identical to the scalar reward on every path.
//!
//! Two compiled versions of one generic kernel exist: [`KernelKind::Avx2`]
//! (the kernel inlined into a `#[target_feature(enable = "avx2")]` function,
//! chosen at run time when the CPU has AVX2) and [`KernelKind::Portable`]
//! (the same code for the baseline target, SSE2 on x86-64).

use crate::geometry::{MAZE_SUCCESS_TOL, PUSH_SUCCESS_TOL};
use crate::scenario::Scenario;

/// Time steps per vector block (two AVX2 registers of f32).
pub const LANES: usize = 16;

/// Which compiled version of the kernel runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KernelKind {
    /// The kernel compiled for the baseline target (SSE2 on x86-64).
    Portable,
    /// The kernel compiled with AVX2 (x86 only, needs the CPU feature).
    Avx2,
}

impl KernelKind {
    /// The fastest kernel this CPU runs.
    pub fn detect() -> Self {
        if KernelKind::Avx2.is_available() {
            KernelKind::Avx2
        } else {
            KernelKind::Portable
        }
    }

    /// Whether this CPU can run the kernel.
    pub fn is_available(self) -> bool {
        match self {
            KernelKind::Portable => true,
            #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
            KernelKind::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(not(any(target_arch = "x86_64", target_arch = "x86")))]
            KernelKind::Avx2 => false,
        }
    }

    /// A short name for logs and bench output.
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Portable => "portable",
            KernelKind::Avx2 => "avx2",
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
}

/// For each step j of `soa`: `best[j]` = the smallest squared distance to a
/// state of `plan` (row-major, D = the soa's dim) and `idx[j]` its index, the
/// first one on ties. `best` and `idx` must hold at least `soa.stride()`
/// values; entries past `soa.steps()` are padding.
pub fn nearest(kind: KernelKind, soa: &Soa, plan: &[f32], best: &mut [f32], idx: &mut [u32]) {
    assert!(
        best.len() >= soa.stride && idx.len() >= soa.stride,
        "scratch too small"
    );
    assert_eq!(
        plan.len() % soa.dim.max(1),
        0,
        "plan is not a whole number of states"
    );
    let (best, idx) = (&mut best[..soa.stride], &mut idx[..soa.stride]);
    match kind {
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx2 if KernelKind::Avx2.is_available() => {
            // SAFETY: `nearest_avx2` only needs the CPU to support AVX2, which
            // `is_available` has just checked at run time.
            unsafe { nearest_avx2(soa, plan, best, idx) }
        }
        KernelKind::Avx2 => panic!("the avx2 kernel is not available on this CPU"),
        KernelKind::Portable => nearest_dispatch(soa, plan, best, idx),
    }
}

/// The kernel compiled with AVX2 enabled.
#[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
#[target_feature(enable = "avx2")]
fn nearest_avx2(soa: &Soa, plan: &[f32], best: &mut [f32], idx: &mut [u32]) {
    nearest_dispatch(soa, plan, best, idx)
}

/// Picks the kernel specialised for the state dimension (6 pushing, 2 maze).
#[inline(always)]
fn nearest_dispatch(soa: &Soa, plan: &[f32], best: &mut [f32], idx: &mut [u32]) {
    match soa.dim {
        6 => nearest_lanes::<6>(&soa.data, soa.stride, plan, best, idx),
        2 => nearest_lanes::<2>(&soa.data, soa.stride, plan, best, idx),
        3 => nearest_lanes::<3>(&soa.data, soa.stride, plan, best, idx),
        _ => nearest_any_dim(soa, plan, best, idx),
    }
}

/// The vector kernel for D = `D`: blocks of [`LANES`] steps, plan states
/// streamed past them (`p_k,d` broadcast, the steps' coordinates read from
/// the rows).
#[inline(always)]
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
            // same orientation and order as `reward::sq_dist(state, g)`
            let mut d2 = [0.0f32; LANES];
            for l in 0..LANES {
                let x = p[0] - gv[0][l];
                d2[l] = x * x;
            }
            for d in 1..D {
                for l in 0..LANES {
                    let x = p[d] - gv[d][l];
                    d2[l] += x * x;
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

/// Marks in `out` (at least `soa.steps()` long) the steps whose achieved goal
/// succeeds against the plan's last state `last`, and returns how many do.
/// The arithmetic mirrors [`crate::reward::is_success`] (pushing: box x, y,
/// `sqrt(dx^2 + dy^2) < 0.1`; maze: position, `< 0.05`), vectorised.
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
    let (a, b) = (
        &soa.data[i * soa.stride..][..n],
        &soa.data[j * soa.stride..][..n],
    );
    let out = &mut out[..n];
    match kind {
        #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
        KernelKind::Avx2 if KernelKind::Avx2.is_available() => {
            // SAFETY: `successes_avx2` only needs the CPU to support AVX2,
            // which `is_available` has just checked at run time.
            unsafe { successes_avx2(a, b, last[i], last[j], tol, out) }
        }
        KernelKind::Avx2 => panic!("the avx2 kernel is not available on this CPU"),
        KernelKind::Portable => success_lanes(a, b, last[i], last[j], tol, out),
    }
}

/// The success test compiled with AVX2 enabled.
#[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
#[target_feature(enable = "avx2")]
fn successes_avx2(a: &[f32], b: &[f32], x: f32, y: f32, tol: f32, out: &mut [bool]) -> usize {
    success_lanes(a, b, x, y, tol, out)
}

#[inline(always)]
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

/// Any other D: the same arithmetic, one step at a time.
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
                d2 += x * x;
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
        let kinds = [KernelKind::Portable, KernelKind::Avx2];
        for kind in kinds.into_iter().filter(|k| k.is_available()) {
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
            for kind in [KernelKind::Portable, KernelKind::detect()] {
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

    #[test]
    fn ties_take_the_first_state() {
        // states 0 and 2 equal, 1 and 3 equal: the first of each pair wins.
        let plan = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let ach = [0.9, 0.0, 0.0, 0.0, 0.5, 0.0];
        let mut soa = Soa::default();
        soa.load(&ach, 2);
        for kind in [KernelKind::Portable, KernelKind::detect()] {
            let (mut best, mut idx) = (vec![0.0; LANES], vec![9; LANES]);
            nearest(kind, &soa, &plan, &mut best, &mut idx);
            assert_eq!(&idx[..3], &[1, 0, 0]);
        }
    }
}
