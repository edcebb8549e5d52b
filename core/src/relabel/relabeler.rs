//! The relabeler: scores candidate plans against one episode and applies a
//! [`Strategy`], reusing its scratch buffers from call to call.

use crate::error::{Error, Result};
use crate::relabel::bias::select_biased;
use crate::relabel::her::her_pairs;
use crate::relabel::kernel::{self, KernelKind, Soa};
use crate::relabel::pool::{Candidates, PlanId, PlanPool};
use crate::relabel::strategy::{PlanRelabelling, Relabelling, Strategy};
use crate::reward::{RewardFn, Shaping};
use rand::Rng;

/// Scores plans against episodes and relabels them.
///
/// One relabeler per worker thread (it is `Send`, and cheap to create); the
/// buffers it keeps grow to the largest episode and candidate count seen and
/// are reused, so scoring allocates nothing per candidate.
#[derive(Debug, Clone)]
pub struct Relabeler {
    reward: RewardFn,
    kernel: KernelKind,
    scorer: Scorer,
    returns: Vec<f64>,
    rewards: Vec<f32>,
    ids: Vec<PlanId>,
}

impl Relabeler {
    /// A relabeler for `reward`, with the fastest kernel this CPU runs.
    pub fn new(reward: RewardFn) -> Self {
        Relabeler {
            reward,
            kernel: KernelKind::detect(),
            scorer: Scorer::default(),
            returns: Vec::new(),
            rewards: Vec::new(),
            ids: Vec::new(),
        }
    }

    /// A relabeler that runs the given kernel (for tests and benchmarks).
    pub fn with_kernel(reward: RewardFn, kernel: KernelKind) -> Result<Self> {
        if !kernel.is_available() {
            return Err(Error::invalid(
                "kernel",
                format!("the {} kernel is not available on this CPU", kernel.name()),
            ));
        }
        Ok(Relabeler {
            kernel,
            ..Relabeler::new(reward)
        })
    }

    /// The reward function plans are scored with.
    pub fn reward_fn(&self) -> &RewardFn {
        &self.reward
    }

    /// The kernel in use.
    pub fn kernel(&self) -> KernelKind {
        self.kernel
    }

    /// Rewards of reaching each achieved goal (T x D, row-major) under `plan`
    /// (row-major, L x D), written to `out` (length T); returns their sum
    /// (in step order, f64). Equal bit for bit to [`RewardFn::reward`] per
    /// step (potential-based shaping: the first step's previous goal is
    /// taken to be its own).
    pub fn plan_rewards(&mut self, achieved: &[f32], plan: &[f32], out: &mut [f32]) -> Result<f64> {
        let steps = self.prepare(achieved)?;
        let dim = self.scorer.dim;
        if !plan.len().is_multiple_of(dim) || plan.len() < 2 * dim {
            return Err(Error::invalid(
                "plan",
                format!("{} numbers are not at least 2 states of {dim}", plan.len()),
            ));
        }
        if out.len() != steps {
            return Err(Error::invalid(
                "out",
                format!("holds {} rewards, the episode has {steps} steps", out.len()),
            ));
        }
        Ok(self
            .scorer
            .score(&self.reward, self.kernel, achieved, plan, out))
    }

    /// The return of the episode (achieved goals T x D, row-major) under each
    /// pool plan in `ids`, in order: `returns[i]` = sum over t of the reward
    /// of step t under plan `ids[i]` (f64, step order). Their per-step rewards
    /// are then available from [`Relabeler::candidate_rewards`] until the
    /// next call. With [`select_biased`] this is S^bias on given candidates.
    pub fn candidate_returns(
        &mut self,
        achieved: &[f32],
        pool: &PlanPool,
        ids: &[PlanId],
    ) -> Result<&[f64]> {
        self.check_pool(pool)?;
        self.prepare(achieved)?;
        if let Some(i) = ids.iter().position(|&id| !pool.contains(id)) {
            return Err(Error::invalid(
                format!("ids[{i}]"),
                format!("plan {} is not in the pool", ids[i]),
            ));
        }
        self.score_all(achieved, &Candidates::pool(pool), ids)?;
        Ok(&self.returns)
    }

    /// Per-step rewards of candidate `i` of the last [`Relabeler::candidate_returns`] call.
    pub fn candidate_rewards(&self, i: usize) -> &[f32] {
        let t = self.scorer.steps;
        &self.rewards[i * t..(i + 1) * t]
    }

    /// Applies `strategy` to an episode with achieved goals `achieved`
    /// (T x D, row-major; step t's is measured after transition t). Plans are
    /// drawn from `pool` with `rng`; a given rng state gives the same output.
    ///
    /// - [`Strategy::None`] gives [`Relabelling::None`];
    /// - S^uni_n: n ids drawn uniformly with replacement, all kept in draw order;
    /// - S^bias_{n,m}: m ids drawn uniformly with replacement, kept by
    ///   [`select_biased`] (ascending candidate order);
    /// - HER: [`her_pairs`] (the pool is not used).
    pub fn relabel<R: Rng + ?Sized>(
        &mut self,
        strategy: Strategy,
        achieved: &[f32],
        pool: &PlanPool,
        rng: &mut R,
    ) -> Result<Relabelling> {
        self.relabel_among(strategy, achieved, &Candidates::pool(pool), rng)
    }

    /// [`Relabeler::relabel`] drawing from `candidates`: with the episode's
    /// own plan among them, copies relabelled with it carry [`OWN_PLAN`]
    /// (`replay.own_plan_joins_pool = "before"`).
    ///
    /// [`OWN_PLAN`]: crate::relabel::OWN_PLAN
    pub fn relabel_among<R: Rng + ?Sized>(
        &mut self,
        strategy: Strategy,
        achieved: &[f32],
        candidates: &Candidates<'_>,
        rng: &mut R,
    ) -> Result<Relabelling> {
        strategy.validate()?;
        match strategy {
            Strategy::None => Ok(Relabelling::None),
            Strategy::Her { goals, k } => {
                let steps = self.prepare(achieved)?;
                Ok(Relabelling::Goals(her_pairs(goals, k, steps, rng)?))
            }
            Strategy::Uniform { n } => {
                let steps = self.start_plans(achieved, candidates)?;
                self.draw(candidates, n, rng);
                let ids = std::mem::take(&mut self.ids);
                let scored = self.score_all(achieved, candidates, &ids);
                self.ids = ids;
                scored?;
                Ok(Relabelling::Plans(PlanRelabelling {
                    steps,
                    plan_ids: self.ids.clone(),
                    returns: self.returns.clone(),
                    rewards: self.rewards[..n * steps].to_vec(),
                }))
            }
            Strategy::Biased { n, m } => {
                let steps = self.start_plans(achieved, candidates)?;
                self.draw(candidates, m, rng);
                let ids = std::mem::take(&mut self.ids);
                let scored = self.score_all(achieved, candidates, &ids);
                self.ids = ids;
                scored?;
                let keep = select_biased(&self.returns, n);
                let mut rewards = Vec::with_capacity(keep.len() * steps);
                for &i in &keep {
                    rewards.extend_from_slice(&self.rewards[i * steps..(i + 1) * steps]);
                }
                Ok(Relabelling::Plans(PlanRelabelling {
                    steps,
                    plan_ids: keep.iter().map(|&i| self.ids[i]).collect(),
                    returns: keep.iter().map(|&i| self.returns[i]).collect(),
                    rewards,
                }))
            }
        }
    }

    /// Checks the candidates and the episode for a plan strategy; returns T.
    fn start_plans(&mut self, achieved: &[f32], pool: &Candidates<'_>) -> Result<usize> {
        self.check_pool(pool.plans())?;
        if pool.is_empty() {
            return Err(Error::invalid("pool", "the plan pool is empty"));
        }
        self.prepare(achieved)
    }

    fn check_pool(&self, pool: &PlanPool) -> Result<()> {
        if pool.scenario() != self.reward.scenario() {
            return Err(Error::invalid(
                "pool",
                format!(
                    "holds {} plans, the reward is for {}",
                    pool.scenario(),
                    self.reward.scenario()
                ),
            ));
        }
        Ok(())
    }

    /// `count` ids drawn uniformly with replacement into `self.ids`.
    fn draw<R: Rng + ?Sized>(&mut self, pool: &Candidates<'_>, count: usize, rng: &mut R) {
        self.ids.clear();
        self.ids
            .extend((0..count).map(|_| pool.sample(rng).expect("pool is not empty")));
    }

    /// Validates the achieved goals and loads them into the scorer; returns T.
    fn prepare(&mut self, achieved: &[f32]) -> Result<usize> {
        let dim = self.reward.scenario().state_dim();
        if achieved.is_empty() || !achieved.len().is_multiple_of(dim) {
            return Err(Error::invalid(
                "achieved",
                format!(
                    "{} numbers are not a positive number of {dim}-D goals",
                    achieved.len()
                ),
            ));
        }
        let steps = achieved.len() / dim;
        if u32::try_from(steps).is_err() {
            return Err(Error::invalid(
                "achieved",
                format!("{steps} steps are too many"),
            ));
        }
        if let Some(i) = achieved.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("achieved[{}][{}]", i / dim, i % dim),
                "not a finite number",
            ));
        }
        self.scorer.load(achieved, dim);
        Ok(steps)
    }

    /// Scores every id (all candidates) into `self.returns` / `self.rewards`.
    fn score_all(&mut self, achieved: &[f32], pool: &Candidates<'_>, ids: &[PlanId]) -> Result<()> {
        let steps = self.scorer.steps;
        let total = ids
            .len()
            .checked_mul(steps)
            .ok_or_else(|| Error::invalid("replay.m", "too many candidates"))?;
        self.returns.clear();
        self.rewards.resize(total, 0.0);
        for (i, (&id, out)) in ids
            .iter()
            .zip(self.rewards.chunks_exact_mut(steps))
            .enumerate()
        {
            // the plan after next: its lines arrive while this one and the next are scored
            let ahead = ids.get(i + PREFETCH_AHEAD).and_then(|&n| pool.get(n));
            let plan = pool.get(id).expect("id is a candidate");
            self.scorer.rewards(
                &self.reward,
                self.kernel,
                achieved,
                plan,
                ahead.unwrap_or(&[]),
                out,
            );
        }
        sums(&self.rewards[..total], steps, &mut self.returns);
        Ok(())
    }
}

/// How many candidates ahead [`Relabeler::score_all`] prefetches plans (the
/// pool is far larger than the caches; 2 measured best, 1 close, 0 about 10%
/// slower on S^bias_{100,1000}).
const PREFETCH_AHEAD: usize = 2;

/// Scratch for scoring plans against one prepared episode.
#[derive(Debug, Clone, Default)]
struct Scorer {
    dim: usize,
    steps: usize,
    /// Every step of the episode.
    all: Soa,
    /// The steps that are not successes under the current plan (when many are).
    live_soa: Soa,
    live: Vec<u32>,
    success: Vec<bool>,
    best: Vec<f32>,
    idx: Vec<u32>,
    /// Bonuses of the scored steps (padded like `best`).
    tmp: Vec<f32>,
    /// `offset + k / L` for k = 0..L, as [`RewardFn::gauss_bonus`] computes it.
    ramp: Vec<f32>,
    ramp_key: Option<(usize, u32)>,
}

impl Scorer {
    fn load(&mut self, achieved: &[f32], dim: usize) {
        self.dim = dim;
        self.steps = achieved.len() / dim;
        self.all.load(achieved, dim);
        let n = self.all.stride();
        if self.best.len() < n {
            self.best.resize(n, 0.0);
            self.idx.resize(n, 0);
            self.success.resize(n, false);
            self.tmp.resize(n, 0.0);
        }
    }

    /// Rewards of the loaded episode under `plan` into `out` (length T); returns their f64 sum.
    fn score(
        &mut self,
        rf: &RewardFn,
        kind: KernelKind,
        achieved: &[f32],
        plan: &[f32],
        out: &mut [f32],
    ) -> f64 {
        self.rewards(rf, kind, achieved, plan, &[], out);
        sum(out)
    }

    /// Rewards of the loaded episode under `plan` into `out` (length T),
    /// prefetching `ahead` (a plan scored later) meanwhile.
    fn rewards(
        &mut self,
        rf: &RewardFn,
        kind: KernelKind,
        achieved: &[f32],
        plan: &[f32],
        ahead: &[f32],
        out: &mut [f32],
    ) {
        let (dim, steps) = (self.dim, self.steps);
        let len = plan.len() / dim;
        let p = rf.params();
        if !matches!(p.shaping, Shaping::Relaxed | Shaping::CutOff) {
            kernel::prefetch(ahead);
            rf.episode_rewards(plan, None, achieved, out);
            return;
        }
        let key = (len, p.offset.to_bits());
        if self.ramp_key != Some(key) {
            self.ramp.clear();
            self.ramp
                .extend((0..len).map(|k| p.offset + k as f32 / len as f32));
            self.ramp_key = Some(key);
        }
        let bonus = Bonus {
            kind,
            scale: p.scale,
            neg: rf.neg_inv_two_w2(),
            ramp: &self.ramp,
            cutoff: (p.shaping == Shaping::CutOff).then_some(p.cutoff),
        };
        let last = &plan[(len - 1) * dim..];
        let hits = kernel::successes(kind, &self.all, rf.scenario(), last, &mut self.success);
        if hits == steps {
            kernel::prefetch(ahead);
            out.fill(1.0);
        } else if hits * 8 <= steps {
            // few successes: score every step, then set the successes to 1
            let (best, idx) = (&mut self.best, &mut self.idx);
            kernel::nearest_prefetching(kind, &self.all, plan, ahead, best, idx);
            let padded = self.all.stride();
            let buf = &mut self.tmp[..padded];
            bonus.apply(&self.best[..padded], &self.idx[..padded], buf);
            out.copy_from_slice(&buf[..steps]);
            if hits > 0 {
                for (r, &hit) in out.iter_mut().zip(&self.success) {
                    if hit {
                        *r = 1.0;
                    }
                }
            }
        } else {
            // many successes: skip their distance work, score the others only
            self.live.clear();
            for (t, (&hit, r)) in self.success.iter().zip(out.iter_mut()).enumerate() {
                if hit {
                    *r = 1.0;
                } else {
                    self.live.push(t as u32);
                }
            }
            self.live_soa.gather(achieved, dim, &self.live);
            let (best, idx) = (&mut self.best, &mut self.idx);
            kernel::nearest_prefetching(kind, &self.live_soa, plan, ahead, best, idx);
            let padded = self.live_soa.stride();
            let buf = &mut self.tmp[..padded];
            bonus.apply(&self.best[..padded], &self.idx[..padded], buf);
            for (&t, &r) in self.live.iter().zip(buf.iter()) {
                out[t as usize] = r;
            }
        }
    }
}

/// [`RewardFn::gauss_bonus`] (and the cut-off variant of [`RewardFn::reward`])
/// with the division looked up: the same operations in the same order.
struct Bonus<'a> {
    kind: KernelKind,
    scale: f32,
    neg: f32,
    ramp: &'a [f32],
    cutoff: Option<f32>,
}

impl Bonus<'_> {
    /// `buf[j]` = the bonus of nearest index `idx[j]` at squared distance
    /// `best[j]`, for every j of the padded block (padding lanes hold finite
    /// distances too; their bonuses are computed and ignored, so that the exp
    /// runs on whole vectors). In passes: exponent, exp (vectorised where it
    /// is exact, [`kernel::exp_in_place`]), products, cut-off.
    #[inline]
    fn apply(&self, best: &[f32], idx: &[u32], buf: &mut [f32]) {
        for (o, &d2) in buf.iter_mut().zip(best) {
            *o = d2 * self.neg;
        }
        kernel::exp_in_place(self.kind, buf);
        for (o, &k) in buf.iter_mut().zip(idx) {
            *o = self.scale * *o * self.ramp[k as usize];
        }
        if let Some(c) = self.cutoff {
            for (o, &d2) in buf.iter_mut().zip(best) {
                if d2.sqrt() > c {
                    *o = 0.0;
                }
            }
        }
    }
}

/// Sum in step order, in f64.
fn sum(rewards: &[f32]) -> f64 {
    rewards.iter().fold(0.0, |s, &r| s + f64::from(r))
}

/// [`sum`] of every `steps`-long chunk of `rewards`, appended to `out`. Eight
/// chunks at a time, so that eight independent add chains overlap (each one
/// still in step order: the same numbers as [`sum`]).
fn sums(rewards: &[f32], steps: usize, out: &mut Vec<f64>) {
    const G: usize = 8;
    let mut groups = rewards.chunks_exact(G * steps);
    for group in &mut groups {
        let rows: [&[f32]; G] = std::array::from_fn(|c| &group[c * steps..(c + 1) * steps]);
        let mut acc = [0.0f64; G];
        for t in 0..steps {
            for (a, row) in acc.iter_mut().zip(&rows) {
                *a += f64::from(row[t]);
            }
        }
        out.extend_from_slice(&acc);
    }
    out.extend(groups.remainder().chunks_exact(steps).map(sum));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::relabel::OWN_PLAN;
    use crate::relabel::strategy::HerGoals;
    use crate::reward::RewardParams;
    use crate::scenario::Scenario;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn random(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-1.3..1.3)).collect()
    }

    fn setup(scenario: Scenario, plans: usize, steps: usize) -> (PlanPool, Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (d, l) = (scenario.state_dim(), scenario.default_plan_len());
        let mut pool = PlanPool::new(scenario, l, plans).unwrap();
        for _ in 0..plans {
            pool.push(&random(&mut rng, l * d)).unwrap();
        }
        (pool, random(&mut rng, steps * d))
    }

    #[test]
    fn every_shaping_matches_the_reward_function() {
        let shapings = [
            Shaping::Relaxed,
            Shaping::CutOff,
            Shaping::Sum,
            Shaping::BoxDistance,
            Shaping::Potential,
        ];
        // no success, a few (scored, then overwritten), many (skipped), all
        let patterns: [Vec<usize>; 4] = [
            vec![],
            vec![0, 5, 6, 39],
            (0..40).step_by(2).collect(),
            (0..40).collect(),
        ];
        for shaping in shapings {
            for scenario in Scenario::ALL {
                for (pi, pattern) in patterns.iter().enumerate() {
                    let params = RewardParams {
                        shaping,
                        ..RewardParams::published(scenario)
                    };
                    let rf = RewardFn::new(scenario, params).unwrap();
                    let (pool, mut ach) = setup(scenario, 8, 40);
                    // make the pattern's steps successes under plan 0
                    let plan0 = pool.get(0).unwrap().to_vec();
                    let (d, l) = (scenario.state_dim(), pool.plan_len());
                    for &t in pattern {
                        ach[t * d..(t + 1) * d].copy_from_slice(&plan0[(l - 1) * d..]);
                    }
                    for kind in KernelKind::available() {
                        let mut rl = Relabeler::with_kernel(rf, kind).unwrap();
                        let ids: Vec<PlanId> = pool.ids().collect();
                        let returns = rl.candidate_returns(&ach, &pool, &ids).unwrap().to_vec();
                        for (i, &id) in ids.iter().enumerate() {
                            let mut want = vec![0.0; 40];
                            rf.episode_rewards(pool.get(id).unwrap(), None, &ach, &mut want);
                            let got = rl.candidate_rewards(i);
                            assert_eq!(
                                got.iter().map(|r| r.to_bits()).collect::<Vec<_>>(),
                                want.iter().map(|r| r.to_bits()).collect::<Vec<_>>(),
                                "{kind:?} {shaping:?} {scenario} pattern {pi} plan {id}"
                            );
                            assert_eq!(returns[i].to_bits(), sum(&want).to_bits());
                        }
                        if shaping != Shaping::Potential {
                            for &t in pattern {
                                assert_eq!(rl.candidate_rewards(0)[t], 1.0, "{shaping:?} success");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn grouped_sums_equal_the_sequential_sum() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (chunks, steps) in [(19, 37), (8, 1), (3, 250), (0, 5)] {
            // magnitudes far apart, so that the order of the additions matters
            let r: Vec<f32> = (0..chunks * steps)
                .map(|_| rng.random_range(0.0f32..1.0).powi(rng.random_range(1..40)))
                .collect();
            let mut got = Vec::new();
            sums(&r, steps, &mut got);
            let want: Vec<u64> = r.chunks_exact(steps).map(|c| sum(c).to_bits()).collect();
            assert_eq!(got.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), want);
        }
    }

    #[test]
    fn plan_strategies_sizes() {
        let (pool, ach) = setup(Scenario::PushBasic, 50, 30);
        let mut rl = Relabeler::new(RewardFn::published(Scenario::PushBasic));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let Relabelling::Plans(u) = rl
            .relabel(Strategy::Uniform { n: 20 }, &ach, &pool, &mut rng)
            .unwrap()
        else {
            panic!("plans expected")
        };
        assert_eq!(
            (u.plan_ids.len(), u.returns.len(), u.rewards.len()),
            (20, 20, 20 * 30)
        );
        assert!(u.plan_ids.iter().all(|&id| pool.contains(id)));
        let Relabelling::Plans(b) = rl
            .relabel(Strategy::Biased { n: 5, m: 40 }, &ach, &pool, &mut rng)
            .unwrap()
        else {
            panic!("plans expected")
        };
        assert_eq!((b.plan_ids.len(), b.rewards.len()), (5, 5 * 30));
        for i in 0..5 {
            let mut want = vec![0.0; 30];
            let plan = pool.get(b.plan_ids[i]).unwrap();
            let ret = rl.plan_rewards(&ach, plan, &mut want).unwrap();
            assert_eq!(b.rewards_of(i), &want[..]);
            assert_eq!(b.returns[i], ret);
        }
        let r = rl
            .relabel(Strategy::Biased { n: 50, m: 10 }, &ach, &pool, &mut rng)
            .unwrap();
        assert_eq!(r.len(), 10, "m <= n keeps all");
        let r = rl.relabel(Strategy::None, &ach, &pool, &mut rng).unwrap();
        assert!(r.is_empty());
    }

    #[test]
    fn the_own_plan_is_drawn_and_scored_when_it_is_a_candidate() {
        let (pool, ach) = setup(Scenario::PushBasic, 4, 30);
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let own: Vec<f32> = random(&mut rng, pool.stride());
        let mut rl = Relabeler::new(RewardFn::published(Scenario::PushBasic));
        let uni = Strategy::Uniform { n: 200 };
        let with = Candidates::with_own(&pool, &own).unwrap();
        let Relabelling::Plans(u) = rl.relabel_among(uni, &ach, &with, &mut rng).unwrap() else {
            panic!("plans expected")
        };
        let own_copies: Vec<usize> = (0..200).filter(|&i| u.plan_ids[i] == OWN_PLAN).collect();
        // a full pool of 4 after the push: the own plan is one of 4 candidates
        assert!(
            (20..80).contains(&own_copies.len()),
            "{} of 200",
            own_copies.len()
        );
        let mut want = vec![0.0; 30];
        let ret = rl.plan_rewards(&ach, &own, &mut want).unwrap();
        for &i in &own_copies {
            assert_eq!(u.rewards_of(i), &want[..]);
            assert_eq!(u.returns[i], ret);
        }
        assert!(!u.plan_ids.contains(&0), "the push evicts the oldest plan");
        // without it: never drawn
        let Relabelling::Plans(p) = rl.relabel(uni, &ach, &pool, &mut rng).unwrap() else {
            panic!("plans expected")
        };
        assert!(p.plan_ids.iter().all(|&id| pool.contains(id)));
        // an empty pool: every copy is the episode's own plan
        let empty = PlanPool::new(Scenario::PushBasic, pool.plan_len(), 8).unwrap();
        let alone = Candidates::with_own(&empty, &own).unwrap();
        let bias = Strategy::Biased { n: 3, m: 10 };
        let Relabelling::Plans(b) = rl.relabel_among(bias, &ach, &alone, &mut rng).unwrap() else {
            panic!("plans expected")
        };
        assert_eq!(b.plan_ids, vec![OWN_PLAN; 3]);
    }

    #[test]
    fn her_through_the_relabeler() {
        let (pool, ach) = setup(Scenario::Maze, 1, 12);
        let mut rl = Relabeler::new(RewardFn::published(Scenario::Maze));
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let s = Strategy::Her {
            goals: HerGoals::Future,
            k: 2,
        };
        let Relabelling::Goals(g) = rl.relabel(s, &ach, &pool, &mut rng).unwrap() else {
            panic!("goals expected")
        };
        assert_eq!((g.steps, g.pairs.len()), (12, 22));
        let empty = PlanPool::new(Scenario::Maze, 20, 4).unwrap();
        assert!(
            rl.relabel(s, &ach, &empty, &mut rng).is_ok(),
            "HER needs no plans"
        );
    }

    #[test]
    fn invalid_inputs_are_named() {
        let (pool, ach) = setup(Scenario::PushBasic, 3, 10);
        let mut rl = Relabeler::new(RewardFn::published(Scenario::PushBasic));
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let field = |r: Result<Relabelling>| match r.unwrap_err() {
            Error::Invalid { field, .. } => field,
            e => panic!("{e}"),
        };
        let bias = Strategy::Biased { n: 2, m: 4 };
        assert_eq!(
            field(rl.relabel(bias, &ach[..59], &pool, &mut rng)),
            "achieved"
        );
        assert_eq!(field(rl.relabel(bias, &[], &pool, &mut rng)), "achieved");
        let mut bad = ach.clone();
        bad[13] = f32::INFINITY;
        assert_eq!(
            field(rl.relabel(bias, &bad, &pool, &mut rng)),
            "achieved[2][1]"
        );
        let empty = PlanPool::new(Scenario::PushBasic, 50, 4).unwrap();
        assert_eq!(field(rl.relabel(bias, &ach, &empty, &mut rng)), "pool");
        let maze = PlanPool::new(Scenario::Maze, 20, 4).unwrap();
        assert_eq!(field(rl.relabel(bias, &ach, &maze, &mut rng)), "pool");
        let s = Strategy::Biased { n: 0, m: 4 };
        assert_eq!(field(rl.relabel(s, &ach, &pool, &mut rng)), "replay.n");
        let s = Strategy::Biased { n: 1, m: 0 };
        assert_eq!(field(rl.relabel(s, &ach, &pool, &mut rng)), "replay.m");
        let s = Strategy::Uniform { n: 0 };
        assert_eq!(field(rl.relabel(s, &ach, &pool, &mut rng)), "replay.n");
        let e = rl.candidate_returns(&ach, &pool, &[0, 7]).unwrap_err();
        assert!(e.to_string().contains("ids[1]"), "{e}");
        let mut out = vec![0.0; 9];
        assert!(
            rl.plan_rewards(&ach, pool.get(0).unwrap(), &mut out)
                .is_err()
        );
        assert!(rl.plan_rewards(&ach, &[0.0; 6], &mut [0.0; 10]).is_err());
    }

    #[test]
    fn deterministic_per_seed() {
        let (pool, ach) = setup(Scenario::PushBasic, 200, 25);
        let mut rl = Relabeler::new(RewardFn::published(Scenario::PushBasic));
        let run = |rl: &mut Relabeler, s: Strategy, seed| {
            rl.relabel(s, &ach, &pool, &mut ChaCha8Rng::seed_from_u64(seed))
                .unwrap()
        };
        for s in [
            Strategy::Uniform { n: 10 },
            Strategy::Biased { n: 5, m: 50 },
            Strategy::Her {
                goals: HerGoals::Episode,
                k: 3,
            },
        ] {
            assert_eq!(run(&mut rl, s, 11), run(&mut rl, s, 11), "{s}");
            assert_ne!(run(&mut rl, s, 11), run(&mut rl, s, 12), "{s}");
        }
    }
}
