//! What a problem that leaves something unset is planned with: the run's plan settings for its own scenario, the scenario's published ones for another, and the bounds on what a problem may ask.

use l2e_core::Scenario;
use l2e_core::config::RunConfig;
use l2e_core::encoder::Encoding;

/// Most intermediate keyframes a push problem may ask for (as `plan.keyframes` in the run config).
pub const MAX_KEYFRAMES: usize = 16;
/// The planner service's default bound on the plan length L a problem may ask for.
pub const DEFAULT_MAX_PLAN_LEN: usize = 10_000;

/// The defaults and bounds a [`crate::problem::Task`] is validated and solved with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanDefaults<'a> {
    /// The run whose plan settings apply to its own scenario.
    pub run: &'a RunConfig,
    /// The longest plan a problem may ask for.
    pub max_plan_len: usize,
}

impl PlanDefaults<'_> {
    /// Plan length for `scenario`: the run's for its own scenario, else the
    /// scenario's published default.
    pub fn default_len(&self, scenario: Scenario) -> usize {
        if scenario == self.run.scenario() {
            self.run.plan().length
        } else {
            scenario.default_plan_len()
        }
    }

    /// Intermediate keyframes for `scenario` (as [`Self::default_len`]).
    pub fn default_keyframes(&self, scenario: Scenario) -> usize {
        if scenario == self.run.scenario() {
            self.run.plan().keyframes
        } else {
            scenario.default_keyframes()
        }
    }

    /// The plan encoding for `scenario` and whether the finger start is random
    /// (the run's for its own scenario, else the scenario's default, fixed finger).
    pub fn encoding(&self, scenario: Scenario) -> (Encoding, bool) {
        if scenario == self.run.scenario() {
            (self.run.plan().encoding, self.run.env().random_finger_start)
        } else {
            (Encoding::default_for(scenario), false)
        }
    }
}
