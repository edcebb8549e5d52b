//! Checkpoints: every tensor of the learner (actor, critics, targets, log alpha, Adam
//! moments) in one safetensors file, with counters, Adam step counts and the noise
//! stream's position in its metadata, written atomically (temporary file, rename).
//!
//! Names: `actor.<policy name>`, `critic.<q name>`, `critic_target.<q name>`,
//! `log_alpha`, and `adam.<group>.m.<name>` / `adam.<group>.v.<name>` for the groups
//! `actor`, `critic`, `alpha`. Loading into a learner built from the same settings
//! reproduces the next update of an uninterrupted run bit for bit. A group's
//! checkpoint holds the same names over its stacked tensors, and agent `g`'s
//! noise stream (`g > 0`) as `rng.<g>.seed` / `.stream` / `.word_pos`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::SafeTensors;
use tch::Tensor;

use crate::adam::Adam;
use crate::rng::{NoiseRng, RngState};
use crate::sac::Sac;
use crate::weights::{encode, load_into};
use crate::{Error, Result};

use l2e_core::formats::{CHECKPOINT_FILE, policy_file};
const FORMAT: &str = "l2e-sac-checkpoint-v1";

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Option<[u8; 32]> {
    let mut out = [0u8; 32];
    if s.len() != 64 {
        return None;
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(s.get(2 * i..2 * i + 2)?, 16).ok()?;
    }
    Some(out)
}

fn prefixed<'a>(prefix: &str, named: Vec<(String, &'a Tensor)>) -> Vec<(String, &'a Tensor)> {
    named
        .into_iter()
        .map(|(n, t)| (format!("{prefix}.{n}"), t))
        .collect()
}

/// An optimiser group: name, its named parameters, its optimiser.
type Group<'a> = (&'static str, Vec<(String, &'a Tensor)>, &'a Adam);

impl Sac {
    fn groups(&self) -> [Group<'_>; 3] {
        [
            ("actor", self.actor.params(), &self.actor_opt),
            ("critic", self.critic.params(), &self.critic_opt),
            (
                "alpha",
                vec![("log_alpha".to_string(), &self.log_alpha)],
                &self.alpha_opt,
            ),
        ]
    }

    fn fingerprint(&self) -> String {
        let s = &self.settings;
        let one = format!(
            "in={} act={} arch={:?} sde={}",
            s.input_dim, s.action_dim, s.net_arch, s.use_sde
        );
        if self.agents > 1 {
            format!("{one} agents={}", self.agents)
        } else {
            one
        }
    }

    /// Every agent's noise stream with its metadata prefix (`rng` for agent 0).
    fn rngs(&self) -> Vec<(String, &NoiseRng)> {
        std::iter::once(("rng".to_owned(), &self.rng))
            .chain(
                self.group_rngs
                    .iter()
                    .enumerate()
                    .map(|(i, r)| (format!("rng.{}", i + 1), r)),
            )
            .collect()
    }

    /// The full learner state as safetensors bytes.
    pub fn checkpoint_bytes(&self) -> Result<Vec<u8>> {
        let mut named = prefixed("actor", self.actor.params());
        named.extend(prefixed("critic", self.critic.params()));
        named.extend(prefixed("critic_target", self.critic_target.params()));
        named.push(("log_alpha".to_string(), &self.log_alpha));
        let mut meta = HashMap::from([
            ("format".to_string(), FORMAT.to_string()),
            ("fingerprint".to_string(), self.fingerprint()),
            ("steps".to_string(), self.steps.to_string()),
        ]);
        for (group, params, opt) in self.groups() {
            for ((name, _), (m, v)) in params.iter().zip(opt.m.iter().zip(&opt.v)) {
                named.push((format!("adam.{group}.m.{name}"), m));
                named.push((format!("adam.{group}.v.{name}"), v));
            }
            meta.insert(format!("adam.{group}.step"), opt.step.to_string());
        }
        for (prefix, rng) in self.rngs() {
            let state = rng.state();
            meta.insert(format!("{prefix}.seed"), hex(&state.seed));
            meta.insert(format!("{prefix}.stream"), state.stream.to_string());
            meta.insert(format!("{prefix}.word_pos"), state.word_pos.to_string());
        }
        encode(&named, meta)
    }

    /// Restores the state saved by [`Sac::checkpoint_bytes`] into this learner, which
    /// must have been built from the same settings.
    pub fn restore_bytes(&mut self, bytes: &[u8], origin: &str) -> Result<()> {
        let bad = |reason: String| Error::Checkpoint {
            path: origin.to_string(),
            reason,
        };
        let (_, header) = SafeTensors::read_metadata(bytes)?;
        let meta = header.metadata().clone().unwrap_or_default();
        let get = |k: &str| {
            meta.get(k)
                .cloned()
                .ok_or_else(|| bad(format!("metadata {k} missing")))
        };
        if get("format")? != FORMAT {
            return Err(bad(format!("format {} is not {FORMAT}", get("format")?)));
        }
        if get("fingerprint")? != self.fingerprint() {
            return Err(bad(format!(
                "saved for {}, this learner is {}",
                get("fingerprint")?,
                self.fingerprint()
            )));
        }
        let num = |k: &str| -> Result<u128> {
            get(k)?
                .parse()
                .map_err(|e| bad(format!("metadata {k}: {e}")))
        };
        let st = SafeTensors::deserialize(bytes)?;
        for (prefix, named) in [
            ("actor", self.actor.params()),
            ("critic", self.critic.params()),
            ("critic_target", self.critic_target.params()),
        ] {
            for (name, t) in named {
                load_into(&st, &format!("{prefix}.{name}"), t, origin)?;
            }
        }
        load_into(&st, "log_alpha", &self.log_alpha, origin)?;
        let mut steps = [0u64; 3];
        for (k, (group, params, opt)) in self.groups().into_iter().enumerate() {
            for ((name, _), (m, v)) in params.iter().zip(opt.m.iter().zip(&opt.v)) {
                load_into(&st, &format!("adam.{group}.m.{name}"), m, origin)?;
                load_into(&st, &format!("adam.{group}.v.{name}"), v, origin)?;
            }
            steps[k] = num(&format!("adam.{group}.step"))? as u64;
        }
        self.actor_opt.step = steps[0];
        self.critic_opt.step = steps[1];
        self.alpha_opt.step = steps[2];
        self.steps = num("steps")? as u64;
        let mut rngs = Vec::with_capacity(self.agents);
        for (prefix, _) in self.rngs() {
            let seed = unhex(&get(&format!("{prefix}.seed"))?)
                .ok_or_else(|| bad(format!("metadata {prefix}.seed: not 32 hex bytes")))?;
            rngs.push(NoiseRng::from_state(RngState {
                seed,
                stream: num(&format!("{prefix}.stream"))? as u64,
                word_pos: num(&format!("{prefix}.word_pos"))?,
            }));
        }
        let mut rngs = rngs.into_iter();
        self.rng = rngs.next().expect("agent 0's stream");
        self.group_rngs = rngs.collect();
        Ok(())
    }

    /// Writes `DIR/sac.safetensors` atomically, and every agent's policy beside it
    /// ([`policy_file`]); returns the checkpoint's path.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<PathBuf> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let path = write_atomically(dir, CHECKPOINT_FILE, &self.checkpoint_bytes()?)?;
        for agent in 0..self.agents {
            let bytes = self.agent_policy_safetensors(agent)?;
            write_atomically(dir, &policy_file(self.agents, agent), &bytes)?;
        }
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(path)
    }

    /// Restores from `DIR/sac.safetensors`.
    pub fn load_checkpoint(&mut self, dir: &Path) -> Result<()> {
        let path = dir.join(CHECKPOINT_FILE);
        let bytes = std::fs::read(&path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            source,
        })?;
        self.restore_bytes(&bytes, &path.display().to_string())
    }
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> Error {
    let path = path.display().to_string();
    move |source| Error::Io { path, source }
}

/// Writes `DIR/NAME` through a synced temporary file and a rename, so that a
/// crash leaves the previous file or the new one, never a torn one.
fn write_atomically(dir: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf> {
    use std::io::Write;
    let path = dir.join(name);
    let tmp = dir.join(format!("{name}.tmp"));
    let mut f = std::fs::File::create(&tmp).map_err(io_error(&tmp))?;
    f.write_all(bytes).map_err(io_error(&tmp))?;
    f.sync_all().map_err(io_error(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, &path).map_err(io_error(&path))?;
    Ok(path)
}
