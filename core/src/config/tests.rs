//! Unit tests of the run configuration: published defaults, rejection messages, overrides, round trip, digest.

use super::*;
use crate::encoder::Encoding;
use crate::reward::Shaping;

fn err(text: &str) -> String {
    RunConfig::from_toml_str(text).unwrap_err().to_string()
}

#[test]
fn defaults_are_the_published_values() {
    for sc in Scenario::ALL {
        let c = RunConfig::default_for(sc);
        assert_eq!(c.scenario(), sc);
        assert_eq!(c.run().seed, 0);
        assert_eq!(c.run().name, sc.name());
        assert_eq!(c.run().max_env_steps, None);
        assert_eq!(c.run().eval_interval, sc.default_eval_interval());
        assert_eq!(c.run().eval_episodes, 30);
        assert_eq!(c.env().action_noise, sc.default_action_noise());
        assert_eq!(c.env().drift, sc.default_drift());
        assert!(!c.env().random_finger_start);
        assert_eq!(c.env().episode_len, 250);
        assert_eq!(c.env().maze_obstacles, 3);
        assert_eq!(c.plan().length, sc.default_plan_len());
        assert_eq!(c.plan().keyframes, sc.default_keyframes());
        assert_eq!(*c.reward(), RewardParams::published(sc));
        assert_eq!(c.reward_fn(), RewardFn::published(sc));
        let r = c.replay();
        assert_eq!(r.strategy, Strategy::Biased { n: 100, m: 1000 });
        assert_eq!(r.strategy, Strategy::PUBLISHED);
        assert_eq!(r.capacity, 1_000_000);
        assert_eq!(r.capacity_counts, CapacityCounts::All);
        assert_eq!((r.min_size, r.batch_size), (5000, 256));
        assert_eq!(r.samples_per_insert, 1.0);
        assert!(r.rate_limiter);
        let s = c.sac();
        assert_eq!(s.learning_rate, 3e-4);
        assert_eq!(s.batch_size, 256);
        assert_eq!(s.gamma, sc.default_gamma());
        assert_eq!(s.tau, 0.005);
        assert_eq!(s.learning_starts, 5000);
        assert_eq!(s.gradient_steps_per_env_step, 1.0);
        assert_eq!(s.target_entropy, TargetEntropy::Auto);
        assert_eq!(c.target_entropy(), -(sc.action_dim() as f64));
        assert_eq!(s.ent_coef, EntCoef::Auto { init: 1.0 });
        assert_eq!(s.net_arch, sc.default_net_arch());
        assert!(s.use_sde);
        assert_eq!(s.log_std_init, -3.0);
        assert_eq!(s.sde_sample_freq, 1);
        assert_eq!(s.action_noise_sigma, 0.1);
        assert!(s.warmup_action_noise);
        assert_eq!(s.weight_refresh_steps, 1);
        assert_eq!(s.device, Device::Auto);
        let k = c.cluster();
        assert_eq!((k.replay_shards, k.actors, k.envs_per_actor), (1, 2, 8));
        assert!(k.evaluator);
        assert_eq!(k.host, "127.0.0.1");
        // An empty file with the scenario named is the same thing.
        let text = format!("[run]\nscenario = \"{sc}\"\n");
        assert_eq!(RunConfig::from_toml_str(&text).unwrap(), c);
    }
}

#[test]
fn scenario_specific_numbers() {
    let basic = RunConfig::default_for(Scenario::PushBasic);
    assert_eq!(basic.plan().encoding, Encoding::Analytical);
    assert_eq!(basic.encoding_dim(), 4);
    assert_eq!(basic.policy_input_dim(), 14);
    assert_eq!(basic.sac().net_arch, vec![1024, 512, 256, 128, 64, 32]);
    assert_eq!((basic.env().action_noise, basic.env().drift), (0.1, true));
    assert_eq!(basic.sac().gamma, 0.9);
    assert_eq!(basic.run().eval_interval, 50_000);

    let obstacle = RunConfig::default_for(Scenario::PushObstacle);
    assert_eq!(obstacle.plan().length, 100);
    assert_eq!(obstacle.plan().keyframes, 1);
    assert_eq!(obstacle.encoding_dim(), 6);
    assert_eq!(obstacle.sac().net_arch, vec![512, 512, 512]);
    assert_eq!(
        (obstacle.env().action_noise, obstacle.env().drift),
        (0.5, false)
    );
    assert_eq!(obstacle.run().eval_interval, 250_000);

    let maze = RunConfig::default_for(Scenario::Maze);
    assert_eq!(maze.plan().length, 20);
    assert_eq!(maze.plan().encoding, Encoding::None);
    assert_eq!(maze.encoding_dim(), 40);
    assert_eq!(maze.policy_input_dim(), 42);
    assert_eq!(maze.sac().gamma, 0.8);
    assert_eq!(maze.reward().gamma, 0.8);
    assert_eq!((maze.reward().width, maze.reward().offset), (0.05, 0.9));
    assert_eq!(maze.sac().net_arch, vec![512, 256, 128, 64, 32]);
    assert_eq!(maze.plan_encoder().dim(), 40);
}

#[test]
fn unknown_keys_are_rejected_with_the_key_named() {
    let e = err("colour = 1\n");
    assert!(e.contains("colour"), "{e}");
    let e = err("[sac]\nlearnin_rate = 1e-4\n");
    assert!(e.contains("learnin_rate"), "{e}");
    let e = err("[replay]\nstrategy = \"bias\"\nbogus = true\n");
    assert!(e.contains("bogus"), "{e}");
    let e = err("[gpu]\nx = 1\n");
    assert!(e.contains("gpu"), "{e}");
    assert!(matches!(
        RunConfig::from_toml_str("[env]\nnoise = 0.1\n"),
        Err(Error::Config { .. })
    ));
}

#[test]
fn bad_values_name_the_field() {
    let cases = [
        ("[replay]\nn = 0\n", "replay.n"),
        ("[replay]\nn = 20\nm = 10\n", "replay.n"),
        ("[replay]\nstrategy = \"her-future\"\nk = 0\n", "replay.k"),
        ("[plan]\nsubgoals = true\n", "plan.subgoals"),
        ("[replay]\nstrategy = \"uniform\"\nm = 10\n", "replay.m"),
        ("[replay]\nstrategy = \"none\"\nn = 10\n", "replay.n"),
        ("[replay]\nmin_size = 10\n", "replay.min_size"),
        ("[replay]\ncapacity = 1000\n", "replay.capacity"),
        (
            "[replay]\nsamples_per_insert = 0.0\n",
            "replay.samples_per_insert",
        ),
        ("[run]\nagents = 0\n", "run.agents"),
        ("[run]\nagents = 65\n", "run.agents"),
        ("[sac]\nnet_arch = []\n", "sac.net_arch"),
        ("[sac]\nnet_arch = [64, 0]\n", "sac.net_arch[1]"),
        ("[sac]\ngamma = 1.0\n", "sac.gamma"),
        ("[sac]\ntau = 0.0\n", "sac.tau"),
        ("[sac]\nlearning_rate = -1.0\n", "sac.learning_rate"),
        ("[sac]\nlearning_rate = nan\n", "sac.learning_rate"),
        ("[sac]\nsde_sample_freq = 0\n", "sac.sde_sample_freq"),
        (
            "[sac]\nent_coef = 0.1\nent_coef_init = 1.0\n",
            "sac.ent_coef_init",
        ),
        ("[plan]\nlength = 1\n", "plan.length"),
        (
            "[run]\nscenario = \"maze\"\n[plan]\nencoding = \"analytical\"\n",
            "plan.encoding",
        ),
        (
            "[run]\nscenario = \"maze\"\n[plan]\nkeyframes = 1\n",
            "plan.keyframes",
        ),
        ("[run]\nname = \"a/b\"\n", "run.name"),
        ("[run]\neval_interval = 0\n", "run.eval_interval"),
        ("[env]\naction_noise = -0.1\n", "env.action_noise"),
        ("[env]\naction_noise = 1e300\n", "env.action_noise"),
        ("[reward]\nwidth = 0.0\n", "reward.width"),
        ("[reward]\nscale = 1.0\n", "reward.scale"),
        ("[cluster]\nactors = 0\n", "cluster.actors"),
        ("[cluster]\nhost = \"\"\n", "cluster.host"),
        ("version = 2\n", "version"),
    ];
    for (text, field) in cases {
        let e = RunConfig::from_toml_str(text).unwrap_err();
        assert!(
            matches!(&e, Error::Invalid { field: f, .. } if f == field),
            "{text:?}: expected {field}, got {e}"
        );
        assert!(e.to_string().contains(field), "{e}");
    }
    let e = err("[run]\nscenario = \"x\"\n");
    assert!(
        e.contains("run.scenario") && e.contains("unknown scenario \"x\""),
        "{e}"
    );
    assert_eq!(
        err("[replay]\nn = 0\n"),
        "invalid replay.n: must be >= 1",
        "messages read as `key: what is wrong`"
    );
    // Type errors and unknown enum values come from toml and name the key.
    let e = err("[sac]\nbatch_size = -1\n");
    assert!(e.contains("batch_size"), "{e}");
    let e = err("[replay]\nfsync = \"sometimes\"\n");
    assert!(e.contains("sometimes") && e.contains("interval"), "{e}");
    let e = err("[sac]\nent_coef = \"manual\"\n");
    assert!(e.contains("auto"), "{e}");
    assert!(RunConfig::from_toml_str("version = 1\n").is_ok());
}

/// The seven gaps to the published code (issue 27), each a key whose
/// default is the published behaviour, the earlier behaviour a value away.
const EARLIER_BEHAVIOUR: &str = "[env]\nclip_before_perturb = true\n\
    [replay]\ntime_limit_done = \"none\"\nown_plan_joins_pool = \"after\"\n\
    [sac]\nsde_sample_freq = -1\nwarmup_action_noise = false\nweight_refresh_steps = 0\n";

#[test]
fn fidelity_settings_default_to_the_published_code() {
    for sc in Scenario::ALL {
        let c = RunConfig::default_for(sc);
        assert_eq!(c.sac().sde_sample_freq, 1, "gSDE redrawn every step");
        assert_eq!(c.sac().weight_refresh_steps, 1, "new weights every step");
        assert!(c.sac().warmup_action_noise);
        assert!(!c.env().clip_before_perturb, "perturb, then clip");
        assert_eq!(c.replay().time_limit_done, TimeLimitDone::Real);
        assert_eq!(c.replay().own_plan_joins_pool, OwnPlanJoins::Before);
    }
    let earlier = RunConfig::from_toml_str(EARLIER_BEHAVIOUR).unwrap();
    assert_eq!(earlier.sac().sde_sample_freq, -1);
    assert_eq!(earlier.sac().weight_refresh_steps, 0);
    assert!(!earlier.sac().warmup_action_noise);
    assert!(earlier.env().clip_before_perturb);
    assert_eq!(earlier.replay().time_limit_done, TimeLimitDone::None);
    assert_eq!(earlier.replay().own_plan_joins_pool, OwnPlanJoins::After);
    let text = earlier.to_toml_string();
    for line in [
        "clip_before_perturb = true\n",
        "time_limit_done = \"none\"\n",
        "own_plan_joins_pool = \"after\"\n",
        "sde_sample_freq = -1\n",
        "warmup_action_noise = false\n",
        "weight_refresh_steps = 0\n",
    ] {
        assert!(text.contains(line), "{line:?} written out: {text}");
    }
    assert_eq!(RunConfig::from_toml_str(&text).unwrap(), earlier);
    assert_ne!(
        earlier.digest(),
        RunConfig::default_for(Scenario::PushBasic).digest()
    );
    // bad values name the key
    for (text, key) in [
        (
            "[replay]\ntime_limit_done = \"sometimes\"\n",
            "time_limit_done",
        ),
        (
            "[replay]\nown_plan_joins_pool = \"during\"\n",
            "own_plan_joins_pool",
        ),
        ("[sac]\nweight_refresh_steps = -1\n", "weight_refresh_steps"),
        ("[sac]\nwarmup_action_noise = 1\n", "warmup_action_noise"),
        (
            "[env]\nclip_before_perturb = \"yes\"\n",
            "clip_before_perturb",
        ),
    ] {
        let e = err(text);
        assert!(e.contains(key), "{text:?}: {e}");
    }
    let e = err("[replay]\ntime_limit_done = \"sometimes\"\n");
    assert!(e.contains("real") && e.contains("none"), "{e}");
    let mut c = RunConfig::default_for(Scenario::PushBasic);
    let e = c
        .apply_override("replay.own_plan_joins_pool", "never")
        .unwrap_err()
        .to_string();
    assert!(e.contains("replay.own_plan_joins_pool"), "{e}");
    c.apply_override("replay.own_plan_joins_pool", "after")
        .unwrap();
    assert_eq!(c.replay().own_plan_joins_pool, OwnPlanJoins::After);
    c.apply_override("sac.weight_refresh_steps", "25").unwrap();
    assert_eq!(c.sac().weight_refresh_steps, 25);
}

#[test]
fn every_strategy_parses() {
    let c = |t: &str| RunConfig::from_toml_str(t).unwrap().replay().strategy;
    assert_eq!(c("[replay]\nstrategy = \"none\"\n"), Strategy::None);
    assert_eq!(
        c("[replay]\nstrategy = \"uniform\"\n"),
        Strategy::Uniform { n: 1000 }
    );
    assert_eq!(
        c("[replay]\nstrategy = \"uniform\"\nn = 7\n"),
        Strategy::Uniform { n: 7 }
    );
    assert_eq!(
        c("[replay]\nn = 10\nm = 100\n"),
        Strategy::Biased { n: 10, m: 100 }
    );
    assert_eq!(
        c("[replay]\nstrategy = \"her-future\"\n"),
        Strategy::Her {
            goals: HerGoals::Future,
            k: 5
        }
    );
    assert_eq!(
        c("[replay]\nstrategy = \"her-episode\"\nk = 10\n"),
        Strategy::Her {
            goals: HerGoals::Episode,
            k: 10
        }
    );
    assert_eq!(
        c("[replay]\nstrategy = \"her-final\"\nk = 1\n"),
        Strategy::Her {
            goals: HerGoals::Final,
            k: 1
        }
    );
    let f = RunConfig::from_toml_str("[sac]\nent_coef = 0.2\ntarget_entropy = -1.5\n").unwrap();
    assert_eq!(f.sac().ent_coef, EntCoef::Fixed(0.2));
    assert_eq!(f.target_entropy(), -1.5);
    let f = RunConfig::from_toml_str("[reward]\nshaping = \"potential\"\n[sac]\ngamma = 0.95\n")
        .unwrap();
    assert_eq!(f.reward().shaping, Shaping::Potential);
    assert_eq!(f.reward().gamma, 0.95, "reward.gamma follows sac.gamma");
}

#[test]
fn overrides_edit_single_keys() {
    let mut c = RunConfig::default_for(Scenario::PushBasic);
    c.apply_override("sac.learning_rate", "1e-4").unwrap();
    assert_eq!(c.sac().learning_rate, 1e-4);
    c.apply_override("sac.device", "cuda").unwrap();
    assert_eq!(c.sac().device, Device::Cuda);
    c.apply_override("sac.net_arch", "[64, 64]").unwrap();
    assert_eq!(c.sac().net_arch, vec![64, 64]);
    c.apply_override("run.name", "7").unwrap();
    assert_eq!(
        c.run().name,
        "7",
        "a value that only fits as a string is one"
    );
    c.apply_override("run.max_env_steps", "30000").unwrap();
    assert_eq!(c.run().max_env_steps, Some(30_000));
    c.apply_override("replay.strategy", "her-future").unwrap();
    assert_eq!(
        c.replay().strategy,
        Strategy::Her {
            goals: HerGoals::Future,
            k: 5
        }
    );
    c.apply_override("replay.k", "10").unwrap();
    assert_eq!(
        c.replay().strategy,
        Strategy::Her {
            goals: HerGoals::Future,
            k: 10
        }
    );
    c.apply_override("sac.ent_coef", "0.05").unwrap();
    assert_eq!(c.sac().ent_coef, EntCoef::Fixed(0.05));
    c.apply_override("run.scenario", "push-basic").unwrap();

    let before = c.clone();
    let e = c
        .apply_override("sac.learnin_rate", "1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("learnin_rate"), "{e}");
    let e = c.apply_override("replay.n", "5").unwrap_err().to_string();
    assert!(e.contains("replay.n"), "{e}");
    let e = c
        .apply_override("sac.batch_size", "0")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sac.batch_size"), "{e}");
    // publish_every >= 1 is checked once, where the config is built (its type keeps it).
    let e = c
        .apply_override("sac.publish_every", "0")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sac.publish_every") && e.contains(">= 1"), "{e}");
    let e = c
        .apply_override("sac.batch_size", "many")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sac.batch_size=many"), "{e}");
    let e = c
        .apply_override("run.scenario", "maze")
        .unwrap_err()
        .to_string();
    assert!(e.contains("run.scenario"), "{e}");
    assert!(c.apply_override("nope.x", "1").is_err());
    assert_eq!(c, before, "failed overrides leave the config unchanged");
}

#[test]
fn source_overrides_resolve_scenario_defaults() {
    let mut s = ConfigSource::from_toml_str("[sac]\nlearning_rate = 1e-3\n").unwrap();
    s.set("run.scenario", "maze").unwrap();
    let c = s.build().unwrap();
    assert_eq!(c.scenario(), Scenario::Maze);
    assert_eq!(c.sac().gamma, 0.8);
    assert_eq!(c.plan().encoding, Encoding::None);
    assert_eq!(c.sac().learning_rate, 1e-3);

    let mut s = ConfigSource::new();
    let vars = [
        ("L2E_SAC_BATCH_SIZE", "64"),
        ("L2E_REPLAY_STRATEGY", "uniform"),
        ("L2E_LOG", "debug"),
        ("PATH", "/bin"),
    ];
    assert_eq!(s.apply_env(vars).unwrap(), 2);
    let c = s.build().unwrap();
    assert_eq!(c.sac().batch_size, 64);
    assert_eq!(
        c.replay().batch_size,
        64,
        "replay.batch_size follows sac.batch_size"
    );
    assert_eq!(c.replay().strategy, Strategy::Uniform { n: 1000 });
    let e = s
        .apply_env([("L2E_SAC_BOGUS", "1")])
        .unwrap_err()
        .to_string();
    assert!(e.contains("L2E_SAC_BOGUS") && e.contains("bogus"), "{e}");
}

#[test]
fn resolved_toml_round_trips() {
    for sc in Scenario::ALL {
        let c = RunConfig::default_for(sc);
        let text = c.to_toml_string();
        assert_eq!(RunConfig::from_toml_str(&text).unwrap(), c, "{text}");
        assert!(text.contains("action_noise = "), "{text}");
    }
    let mut c = RunConfig::default_for(Scenario::PushObstacle);
    for (k, v) in [
        ("env.action_noise", "0.3"),
        ("reward.width", "0.7"),
        ("reward.shaping", "cut-off"),
        ("replay.strategy", "her-episode"),
        ("sac.ent_coef", "0.1"),
        ("sac.target_entropy", "-2.5"),
        ("run.max_env_steps", "123456"),
        ("run.seed", "42"),
        ("replay.capacity_counts", "real"),
        ("replay.her_reward", "real-goal"),
        ("replay.fsync", "always"),
    ] {
        c.apply_override(k, v).unwrap();
    }
    let text = c.to_toml_string();
    assert!(
        text.contains("action_noise = 0.3\n"),
        "f32 written in its short form: {text}"
    );
    assert!(text.contains("width = 0.7\n"), "{text}");
    let back = RunConfig::from_toml_str(&text).unwrap();
    assert_eq!(back, c);
    assert_eq!(back.to_toml_string(), text);
    assert_eq!(back.digest(), c.digest());
}

#[test]
fn digest_is_stable_and_changes_with_a_value() {
    let a = RunConfig::default_for(Scenario::PushBasic);
    let d = a.digest();
    assert_eq!(d.len(), 16);
    assert!(d.chars().all(|c| c.is_ascii_hexdigit()));
    assert_eq!(d, RunConfig::default_for(Scenario::PushBasic).digest());
    assert_eq!(d, RunConfig::from_toml_str("").unwrap().digest());
    let mut b = a.clone();
    b.apply_override("run.seed", "1").unwrap();
    assert_ne!(b.digest(), d);
    assert_ne!(RunConfig::default_for(Scenario::Maze).digest(), d);
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
}

#[test]
fn load_names_the_path() {
    let e = RunConfig::load("/nonexistent/l2e.toml").unwrap_err();
    assert!(matches!(e, Error::Config { .. }));
    assert!(e.to_string().contains("/nonexistent/l2e.toml"), "{e}");
    let e = ConfigSource::load("/nonexistent/l2e.toml").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/l2e.toml"), "{e}");
}

#[test]
fn service_config_applies_file_env_then_flags() {
    let dir = std::env::temp_dir().join(format!("l2e-svc-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.toml");
    std::fs::write(&file, "[run]\nscenario = \"maze\"\nseed = 3\n").unwrap();
    let env = [("L2E_RUN_SEED", "4"), ("PATH", "/bin")];
    let flags = vec!["run.seed=5".to_owned(), "sac.batch_size = 64".to_owned()];
    let c = ConfigSource::for_service(Some(&file), env, &flags).unwrap();
    assert_eq!(c.scenario(), Scenario::Maze);
    assert_eq!(c.run().seed, 5, "flags come after the environment");
    assert_eq!(c.sac().batch_size, 64);
    let c = ConfigSource::for_service(None, env, &[]).unwrap();
    assert_eq!((c.scenario(), c.run().seed), (Scenario::PushBasic, 4));
    let e = ConfigSource::for_service(None, env, &["sac.batch_size".to_owned()]).unwrap_err();
    assert!(
        e.to_string().contains("--set") && e.to_string().contains("KEY=VALUE"),
        "{e}"
    );
    let e = ConfigSource::for_service(None, env, &["sac.batch_size=lots".to_owned()]).unwrap_err();
    assert!(e.to_string().contains("sac.batch_size"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn goal_conditioned_agents_see_a_goal_instead_of_the_plan() {
    for sc in Scenario::ALL {
        let l2e = RunConfig::default_for(sc);
        assert!(!l2e.goal_conditioned() && !l2e.plan().subgoals);
        assert_eq!(l2e.policy_input_dim(), sc.obs_dim() + l2e.encoding_dim());
        let mut src = ConfigSource::new();
        src.set("run.scenario", sc.name()).unwrap();
        src.set("replay.strategy", "her-episode").unwrap();
        src.set("plan.subgoals", "true").unwrap();
        let her = src.build().unwrap();
        assert!(her.goal_conditioned() && her.plan().subgoals);
        assert_eq!(her.condition_dim(), sc.goal_dim());
        assert_eq!(her.policy_input_dim(), sc.obs_dim() + sc.goal_dim());
        let back = RunConfig::from_toml_str(&her.to_toml_string()).unwrap();
        assert_eq!(back, her);
    }
}

#[test]
fn agents_default_to_one_and_round_trip() {
    let one = RunConfig::default_for(Scenario::Maze);
    assert_eq!(one.run().agents, 1);
    assert!(
        !one.to_toml_string().contains("agents"),
        "a one-agent file is as before"
    );
    let three = RunConfig::from_toml_str("[run]\nseed = 5\nagents = 3\n").unwrap();
    assert_eq!(three.run().agents, 3);
    assert_eq!(three.run().agent_seed(2), 7);
    let back = RunConfig::from_toml_str(&three.to_toml_string()).unwrap();
    assert_eq!(back, three);
    assert_ne!(
        back.digest(),
        RunConfig::from_toml_str("[run]\nseed = 5\n")
            .unwrap()
            .digest()
    );
}

#[test]
fn learner_backend_and_threads_are_settings() {
    let c = RunConfig::default_for(Scenario::PushBasic);
    assert_eq!(c.sac().backend, Backend::Auto);
    assert_eq!(c.sac().threads, 0);
    let text = "[sac]\nbackend = \"native\"\nthreads = 3\ndevice = \"cpu\"\n";
    let n = RunConfig::from_toml_str(text).unwrap();
    assert_eq!((n.sac().backend, n.sac().threads), (Backend::Native, 3));
    let written = n.to_toml_string();
    assert!(written.contains("backend = \"native\"\n"), "{written}");
    assert!(written.contains("threads = 3\n"), "{written}");
    assert_eq!(RunConfig::from_toml_str(&written).unwrap(), n);
    let e = err("[sac]\nbackend = \"fast\"\n");
    assert!(e.contains("backend") && e.contains("native"), "{e}");
    let e = err(&format!("[sac]\nthreads = {}\n", MAX_LEARNER_THREADS + 1));
    assert!(e.contains("sac.threads"), "{e}");
    let e = err("[sac]\nbackend = \"native\"\ndevice = \"cuda\"\n");
    assert!(e.contains("sac.backend"), "{e}");
    let mut c = c;
    c.apply_override("sac.backend", "tch").unwrap();
    assert_eq!(c.sac().backend, Backend::Tch);
}
