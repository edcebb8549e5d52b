//! l2e-tests: helpers shared by the cross-process integration tests in `tests/tests/`.

/// Unit roundoff of f32 (2^-24).
pub const F32_ROUNDOFF: f32 = f32::EPSILON / 2.0;

/// How far two float32 forward passes of the same MLP may differ when they sum
/// in different orders (libtorch's AVX2, AVX-512 and portable kernels, a
/// pure-Rust loop). A dense layer with fan-in n rounds each of its n products
/// and partial sums; with independent rounding errors its result moves by
/// about sqrt(n) * u times the sum of |w x| it adds up (u = 2^-24), and the
/// layers' errors add through the 1-Lipschitz activations. The limit is 8
/// times that (two orders, and a margin for correlated errors), with `scale`
/// bounding the layers' sums of |w x| (a few units for networks with inputs of
/// a few units; more where inputs are scaled up). The floor (1e-5) keeps small
/// nets from an unreachably tight limit; a structural error (a wrong layer, a
/// transposed weight) is orders of magnitude above any of these.
pub fn mlp_parity_tolerance(fan_ins: &[usize], scale: f32) -> f32 {
    let spread: f32 = fan_ins.iter().map(|&n| (n as f32).sqrt()).sum();
    (8.0 * spread * F32_ROUNDOFF * scale.max(1.0)).max(1e-5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tolerance_grows_with_fan_in_and_scale() {
        let small = mlp_parity_tolerance(&[20, 128, 128], 8.0);
        let paper = mlp_parity_tolerance(&[14, 1024, 512, 256, 128, 64, 32], 8.0);
        assert!(small < paper);
        assert!(small < mlp_parity_tolerance(&[20, 128, 128], 16.0));
        assert_eq!(mlp_parity_tolerance(&[2], 1.0), 1e-5);
        // an error of a wrong layer (order 0.01 and more) stays far above it
        assert!(paper < 1e-3, "{paper}");
    }
}
