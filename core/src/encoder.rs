//! Plan encodings: the numbers appended to the observation so the policy sees its plan (reference section 6).
//!
//! The reward always uses the full plan; the encoding is only what the policy
//! and the critics read.
//!
//! - [`Encoding::Analytical`] (the "config" encoding of the main results), pushing
//!   only: box start (x, y) and box goal (x, y), 4 numbers; with a random finger
//!   start the finger start (x, y) comes first (6 numbers); each intermediate box
//!   keyframe (x, y) of the plan is appended after the goal (obstacle pushing
//!   has one, so 6 numbers there). With the finger start fixed these numbers
//!   determine the Manhattan plan. The maze has no analytical encoding: its
//!   obstacles are redrawn every episode, so start and goal do not determine
//!   the RRT* plan; use [`Encoding::None`] there.
//! - [`Encoding::None`]: the flattened plan, L * D numbers.
//! - [`Encoding::Vae`]: the learned encoder (a VAE with a 4-D latent, the
//!   latent mean is the encoding). It needs trained weights (`l2e-train vae`,
//!   format in [`crate::vae`]): build the encoder with [`PlanEncoder::with_vae`]
//!   or [`PlanEncoder::with_vae_file`]; the weightless [`encode`] and
//!   [`PlanEncoder::new`] refuse it rather than producing something else.

use crate::error::{Error, Result};
use crate::plan::Plan;
use crate::scenario::Scenario;
use crate::vae::VaeEncoder;
use std::fmt;
use std::path::Path;
use std::str::FromStr;
use std::sync::Arc;

/// Latent dimension of the learned (VAE) encoding.
pub const VAE_LATENT_DIM: usize = 4;

/// How a plan is presented to the policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Encoding {
    /// Start, goal and keyframes of a pushing plan (4-D basic, 6-D obstacle).
    Analytical,
    /// The whole plan, flattened row-major (L * D numbers).
    None,
    /// A learned 4-D latent (needs trained encoder weights).
    Vae,
}

impl Encoding {
    /// All encodings, in a fixed order.
    pub const ALL: [Encoding; 3] = [Encoding::Analytical, Encoding::None, Encoding::Vae];

    /// The name used in configs.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Analytical => "analytical",
            Encoding::None => "none",
            Encoding::Vae => "vae",
        }
    }

    /// The published choice: analytical for pushing, none for the maze.
    pub fn default_for(scenario: Scenario) -> Self {
        if scenario.is_push() {
            Encoding::Analytical
        } else {
            Encoding::None
        }
    }
}

impl fmt::Display for Encoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Encoding {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Encoding::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| {
                Error::invalid(
                    "plan.encoding",
                    format!("unknown encoding {s:?} (expected analytical, none or vae)"),
                )
            })
    }
}

fn maze_has_no_analytical() -> Error {
    Error::invalid(
        "plan.encoding",
        "the analytical encoding is not defined for the maze (its obstacles move, \
         so start and goal do not determine the plan); use \"none\"",
    )
}

fn vae_needs_weights() -> Error {
    Error::invalid(
        "plan.encoding",
        "the learned (vae) encoding needs trained encoder weights (build the encoder \
         with PlanEncoder::with_vae); without them use \"analytical\" or \"none\"",
    )
}

/// Number of values the encoding of one plan takes.
///
/// `plan_len` is L and `keyframes` the number of intermediate box keyframes
/// the planner produces. Errors: analytical for the maze; none with L < 2.
/// The VAE's dimension is its latent size even though it cannot encode yet.
pub fn encoding_dim(
    encoding: Encoding,
    scenario: Scenario,
    plan_len: usize,
    keyframes: usize,
    random_finger_start: bool,
) -> Result<usize> {
    match encoding {
        Encoding::Analytical => {
            if !scenario.is_push() {
                return Err(maze_has_no_analytical());
            }
            let finger = if random_finger_start { 2 } else { 0 };
            Ok(finger + 4 + 2 * keyframes)
        }
        Encoding::None => {
            if plan_len < 2 {
                return Err(Error::invalid("plan.length", "must be >= 2"));
            }
            Ok(plan_len * scenario.state_dim())
        }
        Encoding::Vae => Ok(VAE_LATENT_DIM),
    }
}

/// Appends the encoding of `plan` to `out` (it grows `out` at most once and allocates nothing else).
///
/// Analytical: finger start (x, y) (only with `random_finger_start`), box start
/// (x, y), box goal (x, y), then (x, y) of every keyframe in [`Plan::keyframes`]
/// (an obstacle plan drawn with `plan.keyframes = 0` has none; [`PlanEncoder`]
/// checks the count a run expects). On error nothing is appended.
pub fn encode(
    encoding: Encoding,
    plan: &Plan,
    random_finger_start: bool,
    out: &mut Vec<f32>,
) -> Result<()> {
    match encoding {
        Encoding::Analytical => {
            if !plan.scenario().is_push() {
                return Err(maze_has_no_analytical());
            }
            let keyframes = plan.keyframes();
            let first = plan.first();
            let last = plan.last();
            let finger = if random_finger_start { 2 } else { 0 };
            out.reserve(finger + 4 + 2 * keyframes.len());
            if random_finger_start {
                out.extend_from_slice(&first[0..2]);
            }
            out.extend_from_slice(&first[3..5]);
            out.extend_from_slice(&last[3..5]);
            for k in keyframes {
                out.extend_from_slice(k);
            }
            Ok(())
        }
        Encoding::None => {
            out.extend_from_slice(plan.as_slice());
            Ok(())
        }
        Encoding::Vae => Err(vae_needs_weights()),
    }
}

/// A validated encoder for the plans of one run: it checks that every plan has
/// the configured scenario, length (where the dimension depends on it) and
/// number of keyframes, so every encoding it writes has [`PlanEncoder::dim`] values.
/// A VAE encoder shares its weights between clones.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanEncoder {
    encoding: Encoding,
    scenario: Scenario,
    plan_len: usize,
    keyframes: usize,
    random_finger_start: bool,
    dim: usize,
    vae: Option<Arc<VaeEncoder>>,
}

impl PlanEncoder {
    /// Validates the combination. For the VAE this gives an encoder without
    /// weights: it has the latent's dimension and checks plans that arrive
    /// encoded (the replay server), but `encode` fails until built with
    /// [`PlanEncoder::with_vae`] (the actors).
    pub fn new(
        encoding: Encoding,
        scenario: Scenario,
        plan_len: usize,
        keyframes: usize,
        random_finger_start: bool,
    ) -> Result<Self> {
        let dim = encoding_dim(encoding, scenario, plan_len, keyframes, random_finger_start)?;
        Ok(PlanEncoder {
            encoding,
            scenario,
            plan_len,
            keyframes,
            random_finger_start,
            dim,
            vae: None,
        })
    }

    /// The learned encoder for plans of `scenario` with `plan_len` states, from a
    /// VAE file's bytes (format in [`crate::vae`]). Errors name the tensor or
    /// metadata key at fault, or `plan.length` / `plan` when the file was trained
    /// for another plan length or scenario.
    pub fn with_vae(scenario: Scenario, plan_len: usize, bytes: &[u8]) -> Result<Self> {
        let vae = VaeEncoder::from_safetensors(bytes)?;
        if vae.scenario() != scenario {
            return Err(Error::invalid(
                "plan",
                format!(
                    "the vae weights encode {} plans, not {scenario}",
                    vae.scenario()
                ),
            ));
        }
        if vae.plan_len() != plan_len {
            return Err(Error::invalid(
                "plan.length",
                format!(
                    "the vae weights encode plans of {} states, not {plan_len}",
                    vae.plan_len()
                ),
            ));
        }
        Ok(PlanEncoder {
            encoding: Encoding::Vae,
            scenario,
            plan_len,
            keyframes: 0,
            random_finger_start: false,
            dim: vae.latent_dim(),
            vae: Some(Arc::new(vae)),
        })
    }

    /// [`PlanEncoder::with_vae`] from a file; IO errors name the path.
    pub fn with_vae_file(scenario: Scenario, plan_len: usize, path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path)
            .map_err(|e| Error::invalid("plan.vae_weights", format!("{}: {e}", path.display())))?;
        Self::with_vae(scenario, plan_len, &bytes)
    }

    /// The VAE encoder, when this is a learned encoding.
    pub fn vae(&self) -> Option<&VaeEncoder> {
        self.vae.as_deref()
    }

    /// The encoding.
    pub fn encoding(&self) -> Encoding {
        self.encoding
    }

    /// Number of values one encoded plan takes.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Appends the encoding of `plan` to `out` (exactly [`PlanEncoder::dim`] values).
    pub fn encode(&self, plan: &Plan, out: &mut Vec<f32>) -> Result<()> {
        if plan.scenario() != self.scenario {
            return Err(Error::invalid(
                "plan",
                format!(
                    "a {} plan given to a {} encoder",
                    plan.scenario(),
                    self.scenario
                ),
            ));
        }
        let needs_len = matches!(self.encoding, Encoding::None | Encoding::Vae);
        if needs_len && plan.len() != self.plan_len {
            return Err(Error::invalid(
                "plan.length",
                format!(
                    "expected {} states, the plan has {}",
                    self.plan_len,
                    plan.len()
                ),
            ));
        }
        if self.encoding == Encoding::Analytical && plan.keyframes().len() != self.keyframes {
            return Err(Error::invalid(
                "plan.keyframes",
                format!(
                    "expected {} intermediate keyframes, the plan carries {}",
                    self.keyframes,
                    plan.keyframes().len()
                ),
            ));
        }
        let before = out.len();
        match &self.vae {
            Some(vae) => vae.encode_into(plan.as_slice(), out),
            None => encode(self.encoding, plan, self.random_finger_start, out)?,
        }
        debug_assert_eq!(out.len() - before, self.dim);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pushing plan whose state k is `[10k + 0, ..., 10k + 5]`, so every value names its place.
    fn push_plan(scenario: Scenario, len: usize, keyframes: Vec<[f32; 2]>) -> Plan {
        let states = (0..len)
            .flat_map(|k| (0..6).map(move |d| (10 * k + d) as f32))
            .collect();
        Plan::new(scenario, states, 6)
            .unwrap()
            .with_keyframes(keyframes)
            .unwrap()
    }

    fn maze_plan(len: usize) -> Plan {
        let states = (0..2 * len).map(|i| i as f32 / 100.0).collect();
        Plan::new(Scenario::Maze, states, 2).unwrap()
    }

    #[test]
    fn dimensions_for_every_case() {
        use Encoding::*;
        use Scenario::*;
        assert_eq!(
            encoding_dim(Analytical, PushBasic, 50, 0, false).unwrap(),
            4
        );
        assert_eq!(encoding_dim(Analytical, PushBasic, 50, 0, true).unwrap(), 6);
        assert_eq!(
            encoding_dim(Analytical, PushObstacle, 100, 1, false).unwrap(),
            6
        );
        assert_eq!(
            encoding_dim(Analytical, PushObstacle, 100, 1, true).unwrap(),
            8
        );
        assert_eq!(
            encoding_dim(Analytical, PushObstacle, 100, 2, false).unwrap(),
            8
        );
        assert_eq!(encoding_dim(None, PushBasic, 50, 0, false).unwrap(), 300);
        assert_eq!(encoding_dim(None, PushObstacle, 100, 1, true).unwrap(), 600);
        assert_eq!(encoding_dim(None, Maze, 20, 0, false).unwrap(), 40);
        assert_eq!(encoding_dim(None, PushBasic, 3, 0, false).unwrap(), 18);
        for sc in Scenario::ALL {
            assert_eq!(encoding_dim(Vae, sc, 50, 0, false).unwrap(), VAE_LATENT_DIM);
        }
        let e = encoding_dim(Analytical, Maze, 20, 0, false).unwrap_err();
        assert!(
            e.to_string().contains("plan.encoding") && e.to_string().contains("maze"),
            "{e}"
        );
        let e = encoding_dim(None, Maze, 1, 0, false).unwrap_err();
        assert!(e.to_string().contains("plan.length"), "{e}");
    }

    #[test]
    fn analytical_picks_start_goal_and_keyframes() {
        let plan = push_plan(Scenario::PushBasic, 5, vec![]);
        let mut out = vec![-1.0];
        encode(Encoding::Analytical, &plan, false, &mut out).unwrap();
        // box start = state 0 [3..5], box goal = state 4 [3..5]
        assert_eq!(out, vec![-1.0, 3.0, 4.0, 43.0, 44.0]);
        out.clear();
        encode(Encoding::Analytical, &plan, true, &mut out).unwrap();
        assert_eq!(out, vec![0.0, 1.0, 3.0, 4.0, 43.0, 44.0]);

        let plan = push_plan(Scenario::PushObstacle, 4, vec![[0.5, -0.25]]);
        out.clear();
        encode(Encoding::Analytical, &plan, false, &mut out).unwrap();
        assert_eq!(out, vec![3.0, 4.0, 33.0, 34.0, 0.5, -0.25]);
        out.clear();
        encode(Encoding::Analytical, &plan, true, &mut out).unwrap();
        assert_eq!(out, vec![0.0, 1.0, 3.0, 4.0, 33.0, 34.0, 0.5, -0.25]);
    }

    #[test]
    fn none_flattens_the_plan() {
        let plan = maze_plan(3);
        let mut out = vec![9.0];
        encode(Encoding::None, &plan, false, &mut out).unwrap();
        assert_eq!(out[0], 9.0);
        assert_eq!(&out[1..], plan.as_slice());
        let plan = push_plan(Scenario::PushBasic, 4, vec![]);
        out.clear();
        encode(Encoding::None, &plan, true, &mut out).unwrap();
        assert_eq!(out.len(), 24);
        assert_eq!(out[23], 35.0);
    }

    #[test]
    fn errors_append_nothing() {
        let mut out = vec![1.0];
        let e = encode(Encoding::Analytical, &maze_plan(5), false, &mut out).unwrap_err();
        assert!(e.to_string().contains("none"), "{e}");
        let e = encode(Encoding::Vae, &maze_plan(5), false, &mut out).unwrap_err();
        assert!(e.to_string().contains("weights"), "{e}");
        assert_eq!(out, vec![1.0]);
    }

    #[test]
    fn plan_encoder_checks_each_plan() {
        let enc =
            PlanEncoder::new(Encoding::Analytical, Scenario::PushObstacle, 100, 1, false).unwrap();
        assert_eq!(enc.dim(), 6);
        let mut out = Vec::new();
        enc.encode(
            &push_plan(Scenario::PushObstacle, 7, vec![[1.0, 2.0]]),
            &mut out,
        )
        .unwrap();
        assert_eq!(out.len(), 6);
        let two = push_plan(Scenario::PushObstacle, 7, vec![[1.0, 2.0], [3.0, 4.0]]);
        let e = enc.encode(&two, &mut out).unwrap_err();
        assert!(
            e.to_string().contains("expected 1 intermediate keyframes"),
            "{e}"
        );
        let e = enc
            .encode(&push_plan(Scenario::PushBasic, 7, vec![]), &mut out)
            .unwrap_err();
        assert!(e.to_string().contains("push-basic plan"), "{e}");

        let enc = PlanEncoder::new(Encoding::None, Scenario::Maze, 20, 0, false).unwrap();
        assert_eq!(enc.dim(), 40);
        out.clear();
        enc.encode(&maze_plan(20), &mut out).unwrap();
        assert_eq!(out.len(), 40);
        let e = enc.encode(&maze_plan(19), &mut out).unwrap_err();
        assert!(e.to_string().contains("plan.length"), "{e}");

        // without weights the vae encoder has its dimension but cannot encode
        let vae = PlanEncoder::new(Encoding::Vae, Scenario::PushBasic, 50, 0, false).unwrap();
        assert_eq!(vae.dim(), VAE_LATENT_DIM);
        let plan = push_plan(Scenario::PushBasic, 50, vec![]);
        assert!(vae.encode(&plan, &mut Vec::new()).is_err());
        assert!(PlanEncoder::new(Encoding::Analytical, Scenario::Maze, 20, 0, false).is_err());
    }

    #[test]
    fn names_and_defaults() {
        for e in Encoding::ALL {
            assert_eq!(e.name().parse::<Encoding>().unwrap(), e);
        }
        assert!("config".parse::<Encoding>().is_err());
        assert_eq!(
            Encoding::default_for(Scenario::PushBasic),
            Encoding::Analytical
        );
        assert_eq!(
            Encoding::default_for(Scenario::PushObstacle),
            Encoding::Analytical
        );
        assert_eq!(Encoding::default_for(Scenario::Maze), Encoding::None);
    }
}
