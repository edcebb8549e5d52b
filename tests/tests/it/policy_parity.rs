//! Parity of the actor's pure-Rust policy (nalgebra) with the learner's tch forward
//! pass on the same exported weights: deterministic actions, gSDE actions with one
//! exploration matrix, diagonal-Gaussian actions, and rejection of corrupted exports.

use std::collections::HashMap;
use std::sync::Mutex;

use l2e_actor::policy::{ExplorationMatrix, Policy};
use l2e_core::formats::policy::LOG_STD_BOUNDS;
use l2e_learner::gsde;
use l2e_learner::nets::LogStd;
use l2e_learner::rng::NoiseRng;
use l2e_learner::{Batch, Sac, SacSettings};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use tch::{Device, Kind, Tensor};

/// The float32 limit of a policy with these hidden widths (`l2e_tests::mlp_parity_tolerance`;
/// observations up to x100 reach the mean clip, so sums of |w x| of tens).
fn tol(input: usize, net_arch: &[usize]) -> f32 {
    let fan_ins: Vec<usize> = std::iter::once(input)
        .chain(net_arch.iter().copied())
        .collect();
    l2e_tests::mlp_parity_tolerance(&fan_ins, 8.0)
}
const N_OBS: usize = 100;

/// A CPU learner with `net_arch`, moved off its initial weights by `updates` SAC steps.
/// `Sac::new` seeds libtorch's global generator; tests run in parallel, so building is
/// serialised to keep each test's initial weights reproducible.
fn trained(net_arch: &[usize], use_sde: bool, updates: usize, seed: u64) -> Sac {
    static INIT: Mutex<()> = Mutex::new(());
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    let settings = SacSettings {
        use_sde,
        // A larger initial std than the benchmark's so the gSDE noise is not negligible.
        log_std_init: -1.0,
        ..SacSettings::pushing(net_arch, seed)
    };
    let (i, a) = (settings.input_dim, settings.action_dim);
    let mut sac = Sac::new(settings).unwrap();
    for k in 0..updates {
        sac.update(&Batch::random(64, i, a, seed * 100 + k as u64, Device::Cpu))
            .unwrap();
    }
    sac
}

/// `N_OBS` observations as a tensor and rows: standard normals, rows 40.. scaled
/// by 10 and rows 80.. by 100 so that some means reach the gSDE clip.
fn observations(input_dim: usize, seed: u64) -> (Tensor, Vec<Vec<f32>>) {
    let v: Vec<f32> = NoiseRng::new(seed)
        .normals(N_OBS * input_dim)
        .into_iter()
        .enumerate()
        .map(|(k, x)| match k / input_dim {
            0..40 => x,
            40..80 => 10.0 * x,
            _ => 100.0 * x,
        })
        .collect();
    let t = Tensor::from_slice(&v).view([N_OBS as i64, input_dim as i64]);
    (t, v.chunks(input_dim).map(<[f32]>::to_vec).collect())
}

fn rows(t: &Tensor) -> Vec<Vec<f32>> {
    let a = t.size()[1] as usize;
    let flat = Vec::<f32>::try_from(t.contiguous().view([-1])).unwrap();
    flat.chunks(a).map(<[f32]>::to_vec).collect()
}

/// max |tch - rust| over all rows and actions, computed row by row with one `Policy`
/// (so the scratch buffers are reused across calls).
fn max_diff(want: &[Vec<f32>], mut got: impl FnMut(usize, &mut [f32])) -> f32 {
    let mut worst = 0.0f32;
    let mut out = vec![0.0f32; want[0].len()];
    for (k, w) in want.iter().enumerate() {
        got(k, &mut out);
        for (x, y) in w.iter().zip(&out) {
            assert!(y.is_finite());
            worst = worst.max((x - y).abs());
        }
    }
    worst
}

fn check_gsde(net_arch: &[usize], updates: usize, seed: u64) {
    let sac = trained(net_arch, true, updates, seed);
    let bytes = sac.policy_safetensors().unwrap();
    let mut policy = Policy::from_safetensors(&bytes).unwrap();
    assert_eq!(policy.version(), updates as u64);
    assert_eq!(policy.net_arch(), net_arch);
    let (obs_t, obs) = observations(policy.input_dim(), seed + 1);

    // Deterministic: the learner's own act_deterministic.
    let want = rows(&sac.act_deterministic(&obs_t));
    let det = max_diff(&want, |k, out| {
        policy.deterministic_action(&obs[k], out).unwrap()
    });

    // gSDE: the learner's gsde::sample_sde with the same standard normals eps.
    let LogStd::Sde(log_std) = &sac.actor().log_std else {
        panic!("gSDE actor expected")
    };
    let (l, a) = (policy.latent_dim(), policy.action_dim());
    let eps = NoiseRng::new(seed + 2).normals(l * a);
    let eps_t = Tensor::from_slice(&eps).view([l as i64, a as i64]);
    let want_sde = tch::no_grad(|| {
        let out = sac.actor().forward(&obs_t);
        rows(&gsde::sample_sde(&out.mean, &out.latent, log_std, &eps_t).action)
    });
    let matrix = ExplorationMatrix::from_normals(&policy, &eps).unwrap();
    let sde = max_diff(&want_sde, |k, out| {
        policy.explore_action(&obs[k], &matrix, out).unwrap()
    });
    // The noise must matter, or the gSDE comparison would repeat the deterministic one.
    let spread = want_sde
        .iter()
        .zip(&want)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0f32, f32::max);
    // Some means must reach the clip, so clip_mean is exercised.
    let clipped = tch::no_grad(|| {
        sac.actor()
            .forward(&obs_t)
            .mean
            .abs()
            .ge(1.999_999)
            .sum(Kind::Int64)
            .int64_value(&[])
    });
    eprintln!(
        "net_arch {net_arch:?}, {updates} updates: max |tch - rust| deterministic {det:e}, gSDE {sde:e} \
         (gSDE noise moves actions by up to {spread:.3}; {clipped} clipped means)"
    );
    let tol = tol(policy.input_dim(), net_arch);
    assert!(
        det <= tol,
        "deterministic actions differ by {det} (float32 limit {tol})"
    );
    assert!(
        sde <= tol,
        "gSDE actions differ by {sde} (float32 limit {tol})"
    );
    assert!(
        spread > 1e-3,
        "exploration noise too small to test: {spread}"
    );
    assert!(clipped > 0, "no mean reached the clip");
}

#[test]
fn small_net_matches_tch() {
    check_gsde(&[64, 32], 5, 31);
}

#[test]
fn paper_net_matches_tch() {
    check_gsde(&[1024, 512, 256, 128, 64, 32], 2, 41);
}

#[test]
fn diagonal_gaussian_matches_tch() {
    let sac = trained(&[64, 32], false, 3, 51);
    let bytes = sac.policy_safetensors().unwrap();
    let mut policy = Policy::from_safetensors(&bytes).unwrap();
    assert!(!policy.use_sde());
    let (obs_t, obs) = observations(policy.input_dim(), 52);
    let a = policy.action_dim();
    let eps = NoiseRng::new(53).normals(N_OBS * a);
    let eps_t = Tensor::from_slice(&eps).view([N_OBS as i64, a as i64]);
    let LogStd::Head(head) = &sac.actor().log_std else {
        panic!("diagonal actor expected")
    };
    let want = tch::no_grad(|| {
        let out = sac.actor().forward(&obs_t);
        let log_std = head
            .forward(&out.latent)
            .clamp(f64::from(LOG_STD_BOUNDS.0), f64::from(LOG_STD_BOUNDS.1));
        rows(&gsde::sample_diag(&out.mean, &log_std, &eps_t).action)
    });
    let diag = max_diff(&want, |k, out| {
        policy
            .explore_action_diag(&obs[k], &eps[k * a..(k + 1) * a], out)
            .unwrap()
    });
    let want_det = rows(&sac.act_deterministic(&obs_t));
    let det = max_diff(&want_det, |k, out| {
        policy.deterministic_action(&obs[k], out).unwrap()
    });
    eprintln!("diagonal [64, 32]: max |tch - rust| deterministic {det:e}, exploring {diag:e}");
    let tol = tol(policy.input_dim(), &[64, 32]);
    assert!(
        det <= tol,
        "deterministic actions differ by {det} (float32 limit {tol})"
    );
    assert!(
        diag <= tol,
        "diagonal actions differ by {diag} (float32 limit {tol})"
    );
}

/// A tensor of an export: name, shape, little-endian F32 bytes.
type Named = (String, Vec<usize>, Vec<u8>);

/// The export's tensors and metadata.
fn parts(bytes: &[u8]) -> (Vec<Named>, HashMap<String, String>) {
    let st = SafeTensors::deserialize(bytes).unwrap();
    let tensors = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, v.shape().to_vec(), v.data().to_vec()))
        .collect();
    let (_, header) = SafeTensors::read_metadata(bytes).unwrap();
    (tensors, header.metadata().clone().unwrap())
}

fn rebuild(tensors: &[Named], metadata: HashMap<String, String>) -> Vec<u8> {
    let views: Vec<_> = tensors
        .iter()
        .map(|(n, s, b)| {
            (
                n.as_str(),
                TensorView::new(Dtype::F32, s.clone(), b).unwrap(),
            )
        })
        .collect();
    safetensors::serialize(views, Some(metadata)).unwrap()
}

fn rejected(bytes: &[u8]) -> String {
    match Policy::from_safetensors(bytes) {
        Ok(_) => panic!("corrupted export accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn corrupted_exports_are_rejected_naming_the_tensor() {
    let sac = trained(&[64, 32], true, 0, 61);
    let bytes = sac.policy_safetensors().unwrap();
    let (tensors, metadata) = parts(&bytes);
    assert!(Policy::from_safetensors(&rebuild(&tensors, metadata.clone())).is_ok());

    // A missing tensor.
    let missing: Vec<_> = tensors
        .iter()
        .filter(|t| t.0 != "mu.bias")
        .cloned()
        .collect();
    let err = rejected(&rebuild(&missing, metadata.clone()));
    assert!(err.contains("mu.bias") && err.contains("missing"), "{err}");

    // A wrong shape: latent.1.weight [32, 64] cut to [16, 64].
    let mut cut = tensors.clone();
    let t = cut.iter_mut().find(|t| t.0 == "latent.1.weight").unwrap();
    t.1 = vec![16, 64];
    t.2.truncate(16 * 64 * 4);
    let err = rejected(&rebuild(&cut, metadata.clone()));
    assert!(
        err.contains("latent.1.weight") && err.contains("shape"),
        "{err}"
    );

    // log_std transposed.
    let mut transposed = tensors.clone();
    let t = transposed.iter_mut().find(|t| t.0 == "log_std").unwrap();
    t.1 = vec![3, 32];
    let err = rejected(&rebuild(&transposed, metadata.clone()));
    assert!(err.contains("log_std"), "{err}");

    // A non-finite value.
    let mut nan = tensors.clone();
    let t = nan.iter_mut().find(|t| t.0 == "latent.0.bias").unwrap();
    t.2[8..12].copy_from_slice(&f32::NAN.to_le_bytes());
    let err = rejected(&rebuild(&nan, metadata.clone()));
    assert!(
        err.contains("latent.0.bias") && err.contains("non-finite"),
        "{err}"
    );

    // An unexpected tensor.
    let mut extra = tensors.clone();
    extra.push(("latent.2.weight".into(), vec![1], vec![0; 4]));
    let err = rejected(&rebuild(&extra, metadata.clone()));
    assert!(
        err.contains("latent.2.weight") && err.contains("unexpected"),
        "{err}"
    );

    // Wrong or missing metadata.
    let mut m = metadata.clone();
    m.insert("format".into(), "l2e-policy-v0".into());
    assert!(rejected(&rebuild(&tensors, m)).contains("metadata.format"));
    let mut m = metadata.clone();
    m.remove("use_sde");
    assert!(rejected(&rebuild(&tensors, m)).contains("metadata.use_sde"));
    let mut m = metadata;
    m.insert("input_dim".into(), "15".into());
    assert!(rejected(&rebuild(&tensors, m)).contains("latent.0.weight"));

    // Not a safetensors file at all.
    assert!(rejected(b"not a policy").contains("policy"));
}
