//! The hand-written x86 kernels of [`super`] (AVX-512 and AVX2 + FMA): nearest plan point per step, success tests and `exp`, each with its runtime check against the portable code.

use super::{KernelKind, LANES, Soa, nearest_any_dim, prefetch, prefetch_parts};
#[cfg(target_arch = "x86")]
use std::arch::x86::*;
#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;
use std::sync::OnceLock;

/// Blocks of 16 steps handled per pass over the plan by the AVX-512 kernel.
const BLOCKS_512: usize = 2;
/// Blocks of 8 steps handled per pass over the plan by the AVX2 kernel.
const BLOCKS_256: usize = 1;

#[target_feature(enable = "avx512f")]
pub(super) fn nearest_avx512(
    soa: &Soa,
    plan: &[f32],
    ahead: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    match soa.dim {
        6 => nearest512::<6>(soa, plan, ahead, best, idx),
        2 => nearest512::<2>(soa, plan, ahead, best, idx),
        3 => nearest512::<3>(soa, plan, ahead, best, idx),
        _ => {
            prefetch(ahead);
            nearest_any_dim(soa, plan, best, idx)
        }
    }
}

#[target_feature(enable = "avx512f")]
fn nearest512<const D: usize>(
    soa: &Soa,
    plan: &[f32],
    ahead: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    const W: usize = 16;
    let stride = soa.stride;
    let mut parts = prefetch_parts(ahead, stride / (BLOCKS_512 * W));
    let mut c = 0;
    while c + BLOCKS_512 * W <= stride {
        prefetch(parts.next().unwrap_or(&[]));
        block512::<D, BLOCKS_512>(soa, c, plan, best, idx);
        c += BLOCKS_512 * W;
    }
    parts.for_each(prefetch);
    while c < stride {
        block512::<D, 1>(soa, c, plan, best, idx);
        c += W;
    }
}

/// Steps `c .. c + 16 B` against every plan state.
#[target_feature(enable = "avx512f")]
#[inline]
fn block512<const D: usize, const B: usize>(
    soa: &Soa,
    c: usize,
    plan: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    const W: usize = 16;
    let (best, idx) = (&mut best[c..c + B * W], &mut idx[c..c + B * W]);
    let mut g = [[_mm512_setzero_ps(); D]; B];
    for (b, gb) in g.iter_mut().enumerate() {
        for (d, gbd) in gb.iter_mut().enumerate() {
            let row = &soa.row(d)[c + b * W..c + (b + 1) * W];
            // SAFETY: `row` holds 16 floats (unaligned loads are fine).
            *gbd = unsafe { _mm512_loadu_ps(row.as_ptr()) };
        }
    }
    let mut bv = [_mm512_set1_ps(f32::INFINITY); B];
    let mut iv = [_mm512_setzero_si512(); B];
    let mut kv = _mm512_setzero_si512();
    let one = _mm512_set1_epi32(1);
    for p in plan.chunks_exact(D) {
        for b in 0..B {
            // g - p: the negation of the reference's p - g (see the module docs)
            let x = _mm512_sub_ps(g[b][0], _mm512_set1_ps(p[0]));
            let mut d2 = _mm512_mul_ps(x, x);
            for d in 1..D {
                let x = _mm512_sub_ps(g[b][d], _mm512_set1_ps(p[d]));
                d2 = _mm512_fmadd_ps(x, x, d2);
            }
            let closer = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(d2, bv[b]);
            bv[b] = _mm512_min_ps(d2, bv[b]);
            iv[b] = _mm512_mask_mov_epi32(iv[b], closer, kv);
        }
        kv = _mm512_add_epi32(kv, one);
    }
    for b in 0..B {
        let (bo, io) = (&mut best[b * W..(b + 1) * W], &mut idx[b * W..(b + 1) * W]);
        // SAFETY: `bo` and `io` hold 16 values each.
        unsafe {
            _mm512_storeu_ps(bo.as_mut_ptr(), bv[b]);
            _mm512_storeu_epi32(io.as_mut_ptr().cast(), iv[b]);
        }
    }
}

#[target_feature(enable = "avx2,fma")]
pub(super) fn nearest_avx2(
    soa: &Soa,
    plan: &[f32],
    ahead: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    match soa.dim {
        6 => nearest256::<6>(soa, plan, ahead, best, idx),
        2 => nearest256::<2>(soa, plan, ahead, best, idx),
        3 => nearest256::<3>(soa, plan, ahead, best, idx),
        _ => {
            prefetch(ahead);
            nearest_any_dim(soa, plan, best, idx)
        }
    }
}

#[target_feature(enable = "avx2,fma")]
fn nearest256<const D: usize>(
    soa: &Soa,
    plan: &[f32],
    ahead: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    const W: usize = 8;
    let stride = soa.stride;
    let mut parts = prefetch_parts(ahead, stride / (BLOCKS_256 * W));
    let mut c = 0;
    while c + BLOCKS_256 * W <= stride {
        prefetch(parts.next().unwrap_or(&[]));
        block256::<D, BLOCKS_256>(soa, c, plan, best, idx);
        c += BLOCKS_256 * W;
    }
    parts.for_each(prefetch);
    while c < stride {
        block256::<D, 1>(soa, c, plan, best, idx);
        c += W;
    }
}

/// Steps `c .. c + 8 B` against every plan state.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn block256<const D: usize, const B: usize>(
    soa: &Soa,
    c: usize,
    plan: &[f32],
    best: &mut [f32],
    idx: &mut [u32],
) {
    const W: usize = 8;
    let (best, idx) = (&mut best[c..c + B * W], &mut idx[c..c + B * W]);
    let mut g = [[_mm256_setzero_ps(); D]; B];
    for (b, gb) in g.iter_mut().enumerate() {
        for (d, gbd) in gb.iter_mut().enumerate() {
            let row = &soa.row(d)[c + b * W..c + (b + 1) * W];
            // SAFETY: `row` holds 8 floats (unaligned loads are fine).
            *gbd = unsafe { _mm256_loadu_ps(row.as_ptr()) };
        }
    }
    let mut bv = [_mm256_set1_ps(f32::INFINITY); B];
    let mut iv = [_mm256_setzero_si256(); B];
    let mut kv = _mm256_setzero_si256();
    let one = _mm256_set1_epi32(1);
    for p in plan.chunks_exact(D) {
        for b in 0..B {
            let x = _mm256_sub_ps(g[b][0], _mm256_set1_ps(p[0]));
            let mut d2 = _mm256_mul_ps(x, x);
            for d in 1..D {
                let x = _mm256_sub_ps(g[b][d], _mm256_set1_ps(p[d]));
                d2 = _mm256_fmadd_ps(x, x, d2);
            }
            let closer = _mm256_cmp_ps::<_CMP_LT_OQ>(d2, bv[b]);
            bv[b] = _mm256_min_ps(d2, bv[b]);
            // the state index only grows, so "k where closer" is
            // max(idx, closer & k): one and + one max instead of a blend
            let kc = _mm256_castps_si256(_mm256_and_ps(closer, _mm256_castsi256_ps(kv)));
            iv[b] = _mm256_max_epu32(iv[b], kc);
        }
        kv = _mm256_add_epi32(kv, one);
    }
    for b in 0..B {
        let (bo, io) = (&mut best[b * W..(b + 1) * W], &mut idx[b * W..(b + 1) * W]);
        // SAFETY: `bo` and `io` hold 8 values each.
        unsafe {
            _mm256_storeu_ps(bo.as_mut_ptr(), bv[b]);
            _mm256_storeu_si256(io.as_mut_ptr().cast(), iv[b]);
        }
    }
}

/// Writes the 16 (or fewer, at the end) flags of `bits` to `out`.
#[inline(always)]
fn write_flags(bits: u32, out: &mut [bool]) {
    if bits == 0 {
        out.fill(false);
    } else {
        for (l, o) in out.iter_mut().enumerate() {
            *o = bits >> l & 1 == 1;
        }
    }
}

/// The success test on rows `a`, `b` (padded to a multiple of 16) for the
/// `out.len()` real steps; `tol` is the squared bound of [`super::sq_bound`].
#[target_feature(enable = "avx512f")]
pub(super) fn successes_avx512(
    a: &[f32],
    b: &[f32],
    x: f32,
    y: f32,
    tol: f32,
    out: &mut [bool],
) -> usize {
    let n = out.len();
    let (xv, yv, tv) = (_mm512_set1_ps(x), _mm512_set1_ps(y), _mm512_set1_ps(tol));
    let mut count = 0;
    for ((ca, cb), o) in a
        .chunks_exact(LANES)
        .zip(b.chunks_exact(LANES))
        .zip(out.chunks_mut(LANES))
    {
        // SAFETY: `ca` and `cb` hold 16 floats each.
        let (ga, gb) = unsafe { (_mm512_loadu_ps(ca.as_ptr()), _mm512_loadu_ps(cb.as_ptr())) };
        let dx = _mm512_sub_ps(ga, xv);
        let dy = _mm512_sub_ps(gb, yv);
        // dx * dx + dy * dy, rounded twice as in the scalar test (no fma)
        let s = _mm512_add_ps(_mm512_mul_ps(dx, dx), _mm512_mul_ps(dy, dy));
        let hit = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(s, tv);
        let bits = u32::from(hit) & (u32::MAX >> (32 - o.len()));
        count += bits.count_ones() as usize;
        write_flags(bits, o);
    }
    debug_assert!(n <= a.len());
    count
}

/// The success test on rows `a`, `b` (padded to a multiple of 16) for the
/// `out.len()` real steps; `tol` is the squared bound of [`super::sq_bound`].
#[target_feature(enable = "avx2,fma")]
pub(super) fn successes_avx2(
    a: &[f32],
    b: &[f32],
    x: f32,
    y: f32,
    tol: f32,
    out: &mut [bool],
) -> usize {
    let (xv, yv, tv) = (_mm256_set1_ps(x), _mm256_set1_ps(y), _mm256_set1_ps(tol));
    let mut count = 0;
    for ((ca, cb), o) in a
        .chunks_exact(LANES)
        .zip(b.chunks_exact(LANES))
        .zip(out.chunks_mut(LANES))
    {
        let mut bits = 0u32;
        for h in 0..2 {
            let (pa, pb) = (&ca[h * 8..(h + 1) * 8], &cb[h * 8..(h + 1) * 8]);
            // SAFETY: `pa` and `pb` hold 8 floats each.
            let (ga, gb) = unsafe { (_mm256_loadu_ps(pa.as_ptr()), _mm256_loadu_ps(pb.as_ptr())) };
            let dx = _mm256_sub_ps(ga, xv);
            let dy = _mm256_sub_ps(gb, yv);
            let s = _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy));
            let hit = _mm256_cmp_ps::<_CMP_LT_OQ>(s, tv);
            bits |= (_mm256_movemask_ps(hit) as u32) << (8 * h);
        }
        bits &= u32::MAX >> (32 - o.len());
        count += bits.count_ones() as usize;
        write_flags(bits, o);
    }
    count
}

// ---- expf, as glibc's __expf_fma computes it (see `exp_in_place`) ----

/// glibc's `__exp2f_data.tab`: `asuint64(2^(i/32)) - (i << 47)`.
static EXP_TAB: [u64; 32] = [
    0x3ff0000000000000,
    0x3fefd9b0d3158574,
    0x3fefb5586cf9890f,
    0x3fef9301d0125b51,
    0x3fef72b83c7d517b,
    0x3fef54873168b9aa,
    0x3fef387a6e756238,
    0x3fef1e9df51fdee1,
    0x3fef06fe0a31b715,
    0x3feef1a7373aa9cb,
    0x3feedea64c123422,
    0x3feece086061892d,
    0x3feebfdad5362a27,
    0x3feeb42b569d4f82,
    0x3feeab07dd485429,
    0x3feea47eb03a5585,
    0x3feea09e667f3bcd,
    0x3fee9f75e8ec5f74,
    0x3feea11473eb0187,
    0x3feea589994cce13,
    0x3feeace5422aa0db,
    0x3feeb737b0cdc5e5,
    0x3feec49182a3f090,
    0x3feed503b23e255d,
    0x3feee89f995ad3ad,
    0x3feeff76f2fb5e47,
    0x3fef199bdd85529c,
    0x3fef3720dcef9069,
    0x3fef5818dcfba487,
    0x3fef7c97337b9b5f,
    0x3fefa4afa2a490da,
    0x3fefd0765b6e4540,
];
/// `32 / ln 2`.
const EXP_INVLN2N: f64 = f64::from_bits(0x40471547652b82fe);
/// The cubic's coefficients, scaled by 32^-3, 32^-2, 32^-1.
const EXP_C: [f64; 3] = [
    f64::from_bits(0x3ebc6af84b912394),
    f64::from_bits(0x3f2ebfce50fac4f3),
    f64::from_bits(0x3f962e42ff0c52d6),
];
/// `1.5 * 2^52`: adding it rounds to an integer (ties to even).
const EXP_SHIFT: f64 = f64::from_bits(0x4338000000000000);
/// `top12(88.0f)`: inputs whose top 12 bits (sign masked) exceed this go to libm.
const EXP_TOP_MAX: i32 = 0x42a;

/// Negative inputs on which `__expf_fma` differs from glibc's non-FMA
/// build (the first; it is the only one in [-88, 0]) and from a correctly
/// rounded `expf` (the others, spread over the 97,017 such inputs).
static EXP_FINGERPRINT: [u32; 25] = [
    0xc27c65d9, 0xb8ca127e, 0xbb59499d, 0xbba06e20, 0xbbcceff8, 0xbbf3793d, 0xbc2ecb39, 0xbc6d062d,
    0xbcc5fff8, 0xbcfa5912, 0xbd4af9d0, 0xbd9175dd, 0xbdd559e2, 0xbe29919f, 0xbe82101c, 0xbeea5079,
    0xbf50ee5d, 0xbfb382bb, 0xc010f999, 0xc074f330, 0xc0db9815, 0xc13ebc5d, 0xc1a2ab08, 0xc20704f0,
    0xc26c3d65,
];

/// Whether `f32::exp` agrees with the vector exp of `kind` (checked once per process).
pub(super) fn exp_agrees(kind: KernelKind) -> bool {
    static AVX512: OnceLock<bool> = OnceLock::new();
    static AVX2: OnceLock<bool> = OnceLock::new();
    let (cell, run): (_, fn(&mut [f32])) = match kind {
        // SAFETY (both): only reached when the kernel is available.
        KernelKind::Avx512 => (&AVX512, |x| unsafe { exp_avx512(x) }),
        KernelKind::Avx2 => (&AVX2, |x| unsafe { exp_avx2(x) }),
        KernelKind::Portable => return false,
    };
    *cell.get_or_init(|| {
        let mut xs: Vec<f32> = EXP_FINGERPRINT.iter().map(|&b| f32::from_bits(b)).collect();
        // a spread over the bit patterns of [-88, 88], and a few round numbers
        let top = (EXP_TOP_MAX as u32 + 1) << 20;
        xs.extend((0..4096u32).map(|i| f32::from_bits(0x8000_0000 | (i * (top / 4096)))));
        xs.extend((0..4096u32).map(|i| f32::from_bits(i * (top / 4096) + 12345)));
        xs.extend((0..=176).map(|i| i as f32 * 0.5 - 88.0));
        xs.extend([
            -0.0,
            f32::MIN_POSITIVE,
            -1e-30,
            -87.99,
            -88.0,
            -103.5,
            f32::NEG_INFINITY,
        ]);
        let mut got = xs.clone();
        run(&mut got);
        xs.iter()
            .zip(&got)
            .all(|(x, y)| x.exp().to_bits() == y.to_bits())
    })
}

/// 8 lanes of the f64 part of `__expf_fma`, rounded to f32.
#[target_feature(enable = "avx512f")]
#[inline]
fn exp8_512(xd: __m512d, tab: &[__m512i; 4]) -> __m256 {
    let kd0 = _mm512_fmadd_pd(_mm512_set1_pd(EXP_INVLN2N), xd, _mm512_set1_pd(EXP_SHIFT));
    let ki = _mm512_castpd_si512(kd0);
    let kd = _mm512_sub_pd(kd0, _mm512_set1_pd(EXP_SHIFT));
    let r = _mm512_fmsub_pd(_mm512_set1_pd(EXP_INVLN2N), xd, kd);
    // tab[ki % 32]: bits 0-3 pick within a pair of registers, bit 4 the pair
    let lo = _mm512_permutex2var_epi64(tab[0], ki, tab[1]);
    let hi = _mm512_permutex2var_epi64(tab[2], ki, tab[3]);
    let upper = _mm512_test_epi64_mask(ki, _mm512_set1_epi64(16));
    let t = _mm512_mask_blend_epi64(upper, lo, hi);
    let s = _mm512_castsi512_pd(_mm512_add_epi64(t, _mm512_slli_epi64::<47>(ki)));
    let z = _mm512_fmadd_pd(_mm512_set1_pd(EXP_C[0]), r, _mm512_set1_pd(EXP_C[1]));
    let r2 = _mm512_mul_pd(r, r);
    let y = _mm512_fmadd_pd(_mm512_set1_pd(EXP_C[2]), r, _mm512_set1_pd(1.0));
    let y = _mm512_fmadd_pd(z, r2, y);
    _mm512_cvtpd_ps(_mm512_mul_pd(y, s))
}

/// `*x = x.exp()` for every element (see `exp_in_place`), AVX-512F.
#[target_feature(enable = "avx512f")]
pub(super) fn exp_avx512(xs: &mut [f32]) {
    let mut tab = [_mm512_setzero_si512(); 4];
    for (t, part) in tab.iter_mut().zip(EXP_TAB.chunks_exact(8)) {
        // SAFETY: `part` holds 8 u64.
        *t = unsafe { _mm512_loadu_si512(part.as_ptr().cast()) };
    }
    let mut chunks = xs.chunks_exact_mut(16);
    for c in &mut chunks {
        // SAFETY: `c` holds 16 floats.
        let x = unsafe { _mm512_loadu_ps(c.as_ptr()) };
        let top = _mm512_and_si512(
            _mm512_srli_epi32::<20>(_mm512_castps_si512(x)),
            _mm512_set1_epi32(0x7ff),
        );
        let special = _mm512_cmpgt_epi32_mask(top, _mm512_set1_epi32(EXP_TOP_MAX));
        let xlo = _mm512_castps512_ps256(x);
        let xhi = _mm256_castpd_ps(_mm512_extractf64x4_pd::<1>(_mm512_castps_pd(x)));
        let ylo = exp8_512(_mm512_cvtps_pd(xlo), &tab);
        let yhi = exp8_512(_mm512_cvtps_pd(xhi), &tab);
        let y = _mm512_castpd_ps(_mm512_insertf64x4::<1>(
            _mm512_castpd256_pd512(_mm256_castps_pd(ylo)),
            _mm256_castps_pd(yhi),
        ));
        if special == 0 {
            // SAFETY: `c` holds 16 floats.
            unsafe { _mm512_storeu_ps(c.as_mut_ptr(), y) };
        } else {
            let mut v = [0.0f32; 16];
            // SAFETY: `v` holds 16 floats.
            unsafe { _mm512_storeu_ps(v.as_mut_ptr(), y) };
            for (l, (o, &e)) in c.iter_mut().zip(&v).enumerate() {
                *o = if special >> l & 1 == 1 { o.exp() } else { e };
            }
        }
    }
    for x in chunks.into_remainder() {
        *x = x.exp();
    }
}

/// 4 lanes of the f64 part of `__expf_fma`, rounded to f32.
#[target_feature(enable = "avx2,fma")]
#[inline]
fn exp4_256(xd: __m256d) -> __m128 {
    let kd0 = _mm256_fmadd_pd(_mm256_set1_pd(EXP_INVLN2N), xd, _mm256_set1_pd(EXP_SHIFT));
    let ki = _mm256_castpd_si256(kd0);
    let kd = _mm256_sub_pd(kd0, _mm256_set1_pd(EXP_SHIFT));
    let r = _mm256_fmsub_pd(_mm256_set1_pd(EXP_INVLN2N), xd, kd);
    let i = _mm256_and_si256(ki, _mm256_set1_epi64x(31));
    // SAFETY: every index is in 0..32, inside `EXP_TAB`.
    let t = unsafe { _mm256_i64gather_epi64::<8>(EXP_TAB.as_ptr().cast(), i) };
    let s = _mm256_castsi256_pd(_mm256_add_epi64(t, _mm256_slli_epi64::<47>(ki)));
    let z = _mm256_fmadd_pd(_mm256_set1_pd(EXP_C[0]), r, _mm256_set1_pd(EXP_C[1]));
    let r2 = _mm256_mul_pd(r, r);
    let y = _mm256_fmadd_pd(_mm256_set1_pd(EXP_C[2]), r, _mm256_set1_pd(1.0));
    let y = _mm256_fmadd_pd(z, r2, y);
    _mm256_cvtpd_ps(_mm256_mul_pd(y, s))
}

/// `*x = x.exp()` for every element (see `exp_in_place`), AVX2 + FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) fn exp_avx2(xs: &mut [f32]) {
    let mut chunks = xs.chunks_exact_mut(8);
    for c in &mut chunks {
        // SAFETY: `c` holds 8 floats.
        let x = unsafe { _mm256_loadu_ps(c.as_ptr()) };
        let top = _mm256_and_si256(
            _mm256_srli_epi32::<20>(_mm256_castps_si256(x)),
            _mm256_set1_epi32(0x7ff),
        );
        let special = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpgt_epi32(
            top,
            _mm256_set1_epi32(EXP_TOP_MAX),
        )));
        let ylo = exp4_256(_mm256_cvtps_pd(_mm256_castps256_ps128(x)));
        let yhi = exp4_256(_mm256_cvtps_pd(_mm256_extractf128_ps::<1>(x)));
        let y = _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(ylo), yhi);
        if special == 0 {
            // SAFETY: `c` holds 8 floats.
            unsafe { _mm256_storeu_ps(c.as_mut_ptr(), y) };
        } else {
            let mut v = [0.0f32; 8];
            // SAFETY: `v` holds 8 floats.
            unsafe { _mm256_storeu_ps(v.as_mut_ptr(), y) };
            for (l, (o, &e)) in c.iter_mut().zip(&v).enumerate() {
                *o = if special >> l & 1 == 1 { o.exp() } else { e };
            }
        }
    }
    for x in chunks.into_remainder() {
        *x = x.exp();
    }
}
