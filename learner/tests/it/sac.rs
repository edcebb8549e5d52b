//! SAC behaviour on real libtorch networks: critic loss, polyak targets, the entropy
//! coefficient, checkpoint round trips and the policy weight export.

use l2e_core::config::EntCoef;
use l2e_learner::nets::Precision;
use l2e_learner::{Batch, Sac, SacSettings};
use tch::{Device, Tensor};

/// The device under test: `L2E_TEST_DEVICE=cuda` runs these tests on the GPU.
fn device() -> Device {
    match std::env::var("L2E_TEST_DEVICE").as_deref() {
        Ok("cuda") => Device::Cuda(0),
        _ => Device::Cpu,
    }
}

fn small(seed: u64) -> SacSettings {
    SacSettings {
        net_arch: vec![64, 64],
        device: device(),
        ..SacSettings::pushing(&[64, 64], seed)
    }
}

fn batch(seed: u64) -> Batch {
    Batch::random(128, 14, 3, seed, device())
}

fn snapshot(named: Vec<(String, &Tensor)>) -> Vec<(String, Tensor)> {
    named
        .into_iter()
        .map(|(n, t)| (n, t.detach().copy()))
        .collect()
}

#[test]
fn critic_loss_falls_on_a_fixed_batch() {
    let mut sac = Sac::new(small(1)).unwrap();
    let b = batch(2);
    let losses: Vec<f64> = (0..300).map(|_| sac.update(&b).unwrap().critic).collect();
    let first = losses[..10].iter().sum::<f64>() / 10.0;
    let last = losses[losses.len() - 10..].iter().sum::<f64>() / 10.0;
    assert!(losses.iter().all(|l| l.is_finite()));
    assert!(last < 0.3 * first, "critic loss {first:.4} -> {last:.4}");
}

#[test]
fn critic_loss_falls_with_bf16_matmuls() {
    let settings = SacSettings {
        precision: Precision::Bf16,
        ..small(1)
    };
    let mut sac = Sac::new(settings).unwrap();
    let b = batch(2);
    let losses: Vec<f64> = (0..300).map(|_| sac.update(&b).unwrap().critic).collect();
    let first = losses[..10].iter().sum::<f64>() / 10.0;
    let last = losses[losses.len() - 10..].iter().sum::<f64>() / 10.0;
    assert!(losses.iter().all(|l| l.is_finite()));
    assert!(last < 0.3 * first, "critic loss {first:.4} -> {last:.4}");
}

#[test]
fn targets_move_by_tau_toward_the_online_critics() {
    let mut sac = Sac::new(small(3)).unwrap();
    let b = batch(4);
    sac.update(&b).unwrap();
    let before = snapshot(sac.critic_target().params());
    sac.update(&b).unwrap();
    let tau = sac.settings().tau;
    let mut moved = 0.0f64;
    for (((name, old), (_, new)), (_, online)) in before
        .iter()
        .zip(sac.critic_target().params())
        .zip(sac.critic().params())
    {
        let want = old * (1.0 - tau) + online * tau;
        let err = (new - &want).abs().max().double_value(&[]);
        let scale = want.abs().max().double_value(&[]).max(1e-3);
        assert!(
            err <= 1e-6 * scale,
            "{name}: target off the polyak step by {err}"
        );
        moved = moved.max((new - old).abs().max().double_value(&[]));
    }
    assert!(moved > 0.0, "targets did not move");
}

fn ent_coef_after(target_entropy: f64) -> (f64, f64, f64) {
    let mut sac = Sac::new(SacSettings {
        target_entropy,
        ..small(5)
    })
    .unwrap();
    let b = batch(6);
    let before = sac.ent_coef();
    let mut entropy = 0.0;
    for _ in 0..5 {
        entropy = sac.update(&b).unwrap().entropy;
    }
    (before, sac.ent_coef(), entropy)
}

#[test]
fn entropy_coefficient_moves_toward_the_target_entropy() {
    // gSDE with log std -3 starts with a low entropy, far below +20 and far above -50.
    let (before, after, entropy) = ent_coef_after(-50.0);
    assert!(entropy > -50.0, "entropy {entropy}");
    assert!(
        after < before,
        "entropy above target: alpha should fall, {before} -> {after}"
    );
    let (before, after, entropy) = ent_coef_after(20.0);
    assert!(entropy < 20.0, "entropy {entropy}");
    assert!(
        after > before,
        "entropy below target: alpha should rise, {before} -> {after}"
    );
}

#[test]
fn fixed_entropy_coefficient_stays_fixed() {
    let mut sac = Sac::new(SacSettings {
        ent_coef: EntCoef::Fixed(0.1),
        ..small(7)
    })
    .unwrap();
    let l = sac.update(&batch(8)).unwrap();
    assert_eq!(l.ent_coef_loss, 0.0);
    assert!((sac.ent_coef() - 0.1).abs() < 1e-7);
}

fn round_trip(settings: SacSettings) {
    let batches: Vec<Batch> = (0..4).map(|k| batch(100 + k)).collect();
    let mut a = Sac::new(settings.clone()).unwrap();
    for b in &batches[..3] {
        a.update(b).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    a.save_checkpoint(dir.path()).unwrap();
    let uninterrupted: Vec<_> = batches.iter().map(|b| a.update(b).unwrap()).collect();

    // A learner with other initial weights and noise, restored from the checkpoint.
    let mut b = Sac::new(SacSettings {
        seed: settings.seed + 99,
        ..settings
    })
    .unwrap();
    b.load_checkpoint(dir.path()).unwrap();
    assert_eq!(b.steps(), 3);
    let resumed: Vec<_> = batches.iter().map(|x| b.update(x).unwrap()).collect();
    for (u, r) in uninterrupted.iter().zip(&resumed) {
        for (x, y) in [
            (u.critic, r.critic),
            (u.actor, r.actor),
            (u.ent_coef, r.ent_coef),
            (u.ent_coef_loss, r.ent_coef_loss),
            (u.entropy, r.entropy),
        ] {
            assert_eq!(x.to_bits(), y.to_bits(), "losses differ: {u:?} vs {r:?}");
        }
    }
    // Every tensor, moment, counter and the noise position agree bit for bit.
    let (sa, sb) = (a.checkpoint_bytes().unwrap(), b.checkpoint_bytes().unwrap());
    let (ta, tb) = (
        safetensors::SafeTensors::deserialize(&sa).unwrap(),
        safetensors::SafeTensors::deserialize(&sb).unwrap(),
    );
    let mut names = ta.names();
    names.sort();
    let mut names_b = tb.names();
    names_b.sort();
    assert_eq!(names, names_b);
    for name in names {
        assert!(
            ta.tensor(name).unwrap().data() == tb.tensor(name).unwrap().data(),
            "{name} differs after resuming"
        );
    }
    let meta = |bytes: &[u8]| {
        safetensors::SafeTensors::read_metadata(bytes)
            .unwrap()
            .1
            .metadata()
            .clone()
            .unwrap()
    };
    assert_eq!(meta(&sa), meta(&sb), "counters or noise position differ");
}

#[test]
fn checkpoint_round_trip_reproduces_the_next_updates_exactly() {
    round_trip(small(11));
}

#[test]
fn checkpoint_round_trip_without_gsde() {
    round_trip(SacSettings {
        use_sde: false,
        ..small(12)
    });
}

#[test]
fn checkpoint_of_other_networks_is_rejected() {
    let a = Sac::new(small(13)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    a.save_checkpoint(dir.path()).unwrap();
    let mut b = Sac::new(SacSettings {
        net_arch: vec![32],
        ..small(13)
    })
    .unwrap();
    let err = b.load_checkpoint(dir.path()).unwrap_err();
    assert!(err.to_string().contains("saved for"), "{err}");
}

#[test]
fn policy_export_names_shapes_and_round_trip() {
    let mut sac = Sac::new(SacSettings {
        device: device(),
        ..SacSettings::pushing(&[64, 32], 21)
    })
    .unwrap();
    sac.update(&batch(22)).unwrap();
    let bytes = sac.policy_safetensors().unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut names = st.names();
    names.sort();
    assert_eq!(
        names,
        [
            "latent.0.bias",
            "latent.0.weight",
            "latent.1.bias",
            "latent.1.weight",
            "log_std",
            "mu.bias",
            "mu.weight"
        ]
    );
    assert_eq!(st.tensor("latent.0.weight").unwrap().shape(), &[64, 14]);
    assert_eq!(st.tensor("log_std").unwrap().shape(), &[32, 3]);
    assert_eq!(st.tensor("mu.weight").unwrap().shape(), &[3, 32]);
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let meta = header.metadata().clone().unwrap();
    assert_eq!(meta["format"], "l2e-policy-v1");
    assert_eq!(meta["version"], "1");
    assert_eq!(meta["net_arch"], "64,32");
    let obs = Tensor::randn([5, 14], (tch::Kind::Float, device()));
    let want = sac.act_deterministic(&obs);
    let mut other = Sac::new(SacSettings {
        device: device(),
        ..SacSettings::pushing(&[64, 32], 23)
    })
    .unwrap();
    other.load_policy_safetensors(&bytes).unwrap();
    assert!(other.act_deterministic(&obs).equal(&want));
}
