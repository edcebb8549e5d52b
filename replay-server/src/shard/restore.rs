//! Restore (snapshot, then the log generations after it) and snapshots of a shard.

use super::{Pool, Shard};
use crate::error::{Error, Result};
use crate::snapshot::{self, Snapshot, SnapshotKeys, SnapshotPlan, snapshot_path, wal_path};
use crate::store::{Copies, StoredEpisode};
use crate::wal::{Recovery, Wal, WalRecord, kind};
use l2e_core::relabel::{GoalPair, PlanId, PlanPool};
use l2e_proto::v1 as pb;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use tracing::{info, warn};

/// Plan ids of logged records across records lost to damage. Each record
/// names its own plan's pool id, assigned in push order; the records of a
/// damaged region leave a gap there. The ids after a gap move down over it
/// (the pool stays contiguous) and copies of a lost plan are dropped.
#[derive(Debug, Default)]
struct PlanIds {
    /// Lost ranges of logged ids, ascending, with the ids lost below each range's end.
    lost: Vec<(PlanId, PlanId, u64)>,
}

impl PlanIds {
    fn shift_below(&self, id: PlanId) -> Option<u64> {
        let mut shift = 0;
        for &(start, end, below) in &self.lost {
            if id < start {
                break;
            }
            if id < end {
                return None;
            }
            shift = below;
        }
        Some(shift)
    }

    /// `rec` with its ids in the pool's numbering, `next` being the pool's next id.
    fn renumber(&mut self, mut rec: WalRecord, next: PlanId) -> Result<WalRecord> {
        let lost_so_far = self.lost.last().map_or(0, |l| l.2);
        let expected = next + lost_so_far;
        if rec.plan_id < expected {
            return Err(Error::internal(format!(
                "plan id {} out of order (expected {expected} or later)",
                rec.plan_id
            )));
        }
        if rec.plan_id > expected {
            let gap = rec.plan_id - expected;
            self.lost.push((expected, rec.plan_id, lost_so_far + gap));
            warn!(
                first = expected,
                plans = gap,
                "plans of damaged log records are lost; later ids move down"
            );
        }
        if self.lost.is_empty() {
            return Ok(rec);
        }
        rec.plan_id = next;
        rec.copy_plans = rec
            .copy_plans
            .iter()
            .filter_map(|&id| self.shift_below(id).map(|s| id - s))
            .collect();
        Ok(rec)
    }
}

impl Shard {
    /// Loads the snapshot (if any) and replays the log generations after it.
    pub(super) fn restore(&mut self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir)?;
        let id = self.config.shard_id;
        let fsync = self.config.run.replay().fsync;
        let started = Instant::now();
        let mut first_gen = 0;
        let snap_path = snapshot_path(dir, id);
        if let Some(snap) = snapshot::read(&snap_path)? {
            first_gen = snap.generation;
            self.load_snapshot(snap, &snap_path)?;
        }
        let gens = snapshot::generations(dir, id)?;
        for &g in gens.iter().filter(|&&g| g < first_gen) {
            // left behind by a crash between writing a snapshot and deleting them
            let _ = std::fs::remove_file(wal_path(dir, id, g));
        }
        let gens: Vec<u64> = gens.into_iter().filter(|&g| g >= first_gen).collect();
        let mut recovery = Recovery::default();
        let mut current: Option<(u64, Wal)> = None;
        let mut ids = PlanIds::default();
        for (i, &g) in gens.iter().enumerate() {
            let path = wal_path(dir, id, g);
            let (wal, records, r) = Wal::open(&path, fsync)?;
            let commit = self.commit.get_mut().expect("commit lock");
            let pool = self.pool.get_mut().expect("pool lock");
            let store = self.store.get_mut().expect("store lock");
            for (k, rec) in records.into_iter().enumerate() {
                let in_file = |e: Error| Error::Wal {
                    path: path.display().to_string(),
                    reason: format!("record {k}: {e}"),
                };
                let rec = ids.renumber(rec, pool.next_id()).map_err(in_file)?;
                Self::apply(&self.stats, rec, pool, store, &mut commit.dedup).map_err(in_file)?;
            }
            recovery.records += r.records;
            recovery.cut_bytes += r.cut_bytes;
            recovery.damaged_regions += r.damaged_regions;
            recovery.damaged_bytes += r.damaged_bytes;
            current = Some((g, wal));
            if r.cut_bytes > 0 {
                warn!(path = %path.display(), cut_bytes = r.cut_bytes, "cut a torn or corrupt log tail");
                for &later in &gens[i + 1..] {
                    // records after a cut cannot follow the lost ones
                    warn!(generation = later, "dropping a log generation after a cut");
                    let _ = std::fs::remove_file(wal_path(dir, id, later));
                }
                break;
            }
        }
        let (generation, wal) = match current {
            Some(c) => c,
            None => (
                first_gen,
                Wal::open(&wal_path(dir, id, first_gen), fsync)?.0,
            ),
        };
        let commit = self.commit.get_mut().expect("commit lock");
        commit.wal = Some(wal);
        commit.generation = generation;
        self.recovery = recovery;
        self.stats.recovered(&recovery);
        let store = self.store.read().expect("store lock");
        self.stats.limiter.restore(self.stats.env_steps());
        info!(
            dir = %dir.display(),
            shard = id,
            generation,
            records = recovery.records,
            episodes = store.episodes_len(),
            real = store.real(),
            relabelled = store.relabelled(),
            took_ms = started.elapsed().as_secs_f64() * 1e3,
            "restored"
        );
        Ok(())
    }

    fn load_snapshot(&mut self, snap: Snapshot, path: &Path) -> Result<()> {
        let bad = |what: &str| Error::Wal {
            path: path.display().to_string(),
            reason: what.into(),
        };
        let (l, d, e) = (
            self.layout.plan_len,
            self.layout.goal_dim,
            self.layout.enc_dim,
        );
        let pool = self.pool.get_mut().expect("pool lock");
        let cap = pool.plans.capacity();
        *pool = Pool::new(
            PlanPool::new(self.layout.scenario, l, cap)?,
            e,
            snap.pool_first_id,
        );
        let n = snap.pool_states.len() / (l * d);
        if snap.pool_states.len() != n * l * d || snap.pool_encodings.len() != n * e {
            return Err(bad("pool sizes do not match the shard's plans"));
        }
        for i in 0..n {
            pool.push(
                &snap.pool_states[i * l * d..(i + 1) * l * d],
                &snap.pool_encodings[i * e..(i + 1) * e],
            )?;
        }
        let plans: HashMap<PlanId, (Vec<f32>, Vec<f32>)> = snap
            .plans
            .into_iter()
            .map(|p| (p.id, (p.states, p.encoding)))
            .collect();
        let lookup = |id: PlanId| plans.get(&id).map(|(s, e)| (&s[..], &e[..]));
        let commit = self.commit.get_mut().expect("commit lock");
        let store = self.store.get_mut().expect("store lock");
        store.reset_counters(snap.first_eid, snap.evicted);
        let mut counts = HashMap::new();
        for k in snap.keys {
            let actor: Arc<str> = Arc::from(k.actor.as_str());
            commit
                .dedup
                .actors
                .insert(actor.clone(), (k.below, k.above.into_iter().collect()));
            counts.insert(actor, k.inserted);
        }
        for rec in snap.episodes {
            let ep = rec.episode.as_ref().ok_or_else(|| bad("episode missing"))?;
            let actor = commit
                .dedup
                .actors
                .get_key_value(ep.actor_id.as_str())
                .map(|(k, _)| k.clone())
                .unwrap_or_else(|| Arc::from(ep.actor_id.as_str()));
            let plan_id = rec.plan_id;
            let stored = Self::stored_episode(rec, actor, plan_id)?;
            store.insert(stored, &lookup)?;
        }
        self.stats.restore(counts, snap.env_steps, store);
        Ok(())
    }

    /// Takes a snapshot (durable shards only; `None` otherwise): copies the
    /// state and starts a new log generation under the commit lock, then
    /// writes the file and deletes the older generations.
    pub fn snapshot(&self) -> Result<Option<PathBuf>> {
        let Some(dir) = self.config.data_dir.clone() else {
            return Ok(None);
        };
        let id = self.config.shard_id;
        let started = Instant::now();
        let mut commit = self.commit.lock().expect("commit lock");
        let generation = commit.generation + 1;
        let snap = {
            let pool = self.pool.read().expect("pool lock");
            let store = self.store.read().expect("store lock");
            let ids = pool.ids();
            let mut pool_states = Vec::with_capacity(
                (ids.end - ids.start) as usize * self.layout.plan_len * self.layout.goal_dim,
            );
            let mut pool_encodings = Vec::new();
            for pid in ids.clone() {
                let (s, e) = pool.get(pid).expect("id in the pool");
                pool_states.extend_from_slice(s);
                pool_encodings.extend_from_slice(e);
            }
            let plans = store
                .plans()
                .iter()
                .map(|(&pid, p)| SnapshotPlan {
                    id: pid,
                    states: p.states.to_vec(),
                    encoding: p.encoding.to_vec(),
                })
                .collect();
            let episodes = store.episodes().map(|ep| self.record_of(ep)).collect();
            let counts = self.stats.actor_counts();
            let keys = commit
                .dedup
                .actors
                .iter()
                .map(|(a, (below, above))| SnapshotKeys {
                    actor: a.to_string(),
                    below: *below,
                    above: above.iter().copied().collect(),
                    inserted: counts.get(a).copied().unwrap_or(0),
                })
                .collect();
            Snapshot {
                generation,
                pool_first_id: ids.start,
                pool_states,
                pool_encodings,
                plans,
                episodes,
                first_eid: store.episodes().next().map_or(store.next_eid(), |e| e.eid),
                evicted: store.evicted(),
                env_steps: self.stats.env_steps(),
                keys,
            }
        };
        if let Some(wal) = commit.wal.as_mut() {
            wal.sync()?;
        }
        let fsync = self.config.run.replay().fsync;
        commit.wal = Some(Wal::open(&wal_path(&dir, id, generation), fsync)?.0);
        commit.generation = generation;
        drop(commit);
        let path = snapshot_path(&dir, id);
        snapshot::write(&path, &snap)?;
        for g in snapshot::generations(&dir, id)? {
            if g < generation {
                let _ = std::fs::remove_file(wal_path(&dir, id, g));
            }
        }
        info!(
            path = %path.display(),
            generation,
            episodes = snap.episodes.len(),
            took_ms = started.elapsed().as_secs_f64() * 1e3,
            "snapshot written"
        );
        Ok(Some(path))
    }

    /// The log form of a stored episode (without its plan, which the snapshot's table holds).
    fn record_of(&self, ep: &StoredEpisode) -> WalRecord {
        let (k, copy_plans, goal_pairs) = match &ep.copies {
            Copies::None => (kind::NONE, vec![], vec![]),
            Copies::Plans(ids) => (kind::PLANS, ids.to_vec(), vec![]),
            Copies::Goals(pairs) => (
                kind::GOALS,
                vec![],
                pairs
                    .iter()
                    .map(|p| (u32::from(p.transition) << 16) | u32::from(p.goal))
                    .collect(),
            ),
        };
        WalRecord {
            episode: Some(pb::Episode {
                actor_id: ep.actor_id.to_string(),
                sequence: ep.sequence,
                scenario: pb::Scenario::from(self.layout.scenario) as i32,
                steps: ep.steps as u32,
                obs_dim: self.layout.obs_dim as u32,
                observations: ep.observations.to_vec(),
                action_dim: self.layout.action_dim as u32,
                actions: ep.actions.to_vec(),
                goal_dim: self.layout.goal_dim as u32,
                achieved_goals: ep.achieved.to_vec(),
                success: ep.success,
                terminated: ep.terminated,
                ..Default::default()
            }),
            plan_id: ep.plan_id,
            kind: k,
            copy_plans,
            goal_pairs,
        }
    }

    /// The stored form of a logged episode.
    pub(super) fn stored_episode(
        rec: WalRecord,
        actor_id: Arc<str>,
        plan_id: PlanId,
    ) -> Result<StoredEpisode> {
        let ep = rec.episode.ok_or_else(|| Error::Wal {
            path: "record".into(),
            reason: "record without an episode".into(),
        })?;
        let copies = match rec.kind {
            kind::PLANS => Copies::Plans(rec.copy_plans.into_boxed_slice()),
            kind::GOALS => Copies::Goals(
                rec.goal_pairs
                    .iter()
                    .map(|&p| GoalPair {
                        transition: (p >> 16) as u16,
                        goal: (p & 0xffff) as u16,
                    })
                    .collect(),
            ),
            _ => Copies::None,
        };
        Ok(StoredEpisode {
            eid: 0,
            actor_id,
            sequence: ep.sequence,
            steps: ep.steps as usize,
            plan_id,
            observations: ep.observations.into(),
            actions: ep.actions.into(),
            achieved: ep.achieved_goals.into(),
            terminated: ep.terminated,
            success: ep.success,
            copies,
        })
    }
}
