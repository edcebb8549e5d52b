//! The write-ahead log: an append-only file of accepted episodes with their relabelling outcome, a CRC-32 per record, torn tails cut on open.
//!
//! File layout: the 8-byte magic `L2EWAL01`, then records of
//! `[payload length u32 LE][crc32(payload) u32 LE][payload]`, the payload a
//! prost-encoded [`WalRecord`]. A record is written with one `write` call
//! before its episode is acknowledged, so it survives a killed process;
//! `fsync` decides when it also survives a lost machine. On open, the first
//! record that is short, fails its checksum or does not decode ends the log:
//! the file is cut there and nothing after it is restored.

use crate::crc::crc32;
use crate::error::{Error, Result};
use l2e_core::config::Fsync;
use l2e_proto::v1 as pb;
use prost::Message;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The magic at the start of every log file.
pub const MAGIC: &[u8; 8] = b"L2EWAL01";
/// Largest payload a record may have (a sanity bound for a corrupt length).
pub const MAX_RECORD_BYTES: usize = 1 << 30;

/// Kinds of relabelling outcome in a [`WalRecord`].
pub mod kind {
    /// No relabelled copies.
    pub const NONE: u32 = 0;
    /// Plan copies (`copy_plans`).
    pub const PLANS: u32 = 1;
    /// HER goal pairs (`goal_pairs`).
    pub const GOALS: u32 = 2;
}

/// One accepted episode and everything needed to restore it exactly.
#[derive(Clone, PartialEq, Message)]
pub struct WalRecord {
    /// The episode, its plan's encoding filled in and `plan.id` its pool id.
    #[prost(message, optional, tag = "1")]
    pub episode: Option<pb::Episode>,
    /// Pool id of the episode's own plan (the push order must reproduce it).
    #[prost(uint64, tag = "2")]
    pub plan_id: u64,
    /// What the relabelling produced ([`kind`]).
    #[prost(uint32, tag = "3")]
    pub kind: u32,
    /// Pool ids of the kept plans, one per copy.
    #[prost(uint64, repeated, tag = "4")]
    pub copy_plans: Vec<u64>,
    /// HER pairs as `transition << 16 | goal`.
    #[prost(uint32, repeated, tag = "5")]
    pub goal_pairs: Vec<u32>,
}

/// What opening a log found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Recovery {
    /// Records restored.
    pub records: usize,
    /// Bytes cut from a torn or corrupt tail.
    pub cut_bytes: u64,
}

/// An open log, positioned at its end.
#[derive(Debug)]
pub struct Wal {
    path: PathBuf,
    file: File,
    fsync: Fsync,
    dirty: bool,
    len: u64,
}

fn wal_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Wal {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

impl Wal {
    /// Opens (or creates) the log at `path`, returns its valid records and cuts
    /// a torn or corrupt tail.
    pub fn open(path: &Path, fsync: Fsync) -> Result<(Wal, Vec<WalRecord>, Recovery)> {
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)
            .map_err(|e| wal_err(path, e))?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(|e| wal_err(path, e))?;
        let mut records = Vec::new();
        let mut good = 0usize;
        if bytes.len() >= MAGIC.len() && &bytes[..MAGIC.len()] == MAGIC {
            good = MAGIC.len();
            loop {
                let rest = &bytes[good..];
                if rest.len() < 8 {
                    break;
                }
                let len = u32::from_le_bytes(rest[0..4].try_into().expect("4 bytes")) as usize;
                let crc = u32::from_le_bytes(rest[4..8].try_into().expect("4 bytes"));
                if len > MAX_RECORD_BYTES || rest.len() < 8 + len {
                    break;
                }
                let payload = &rest[8..8 + len];
                if crc32(payload) != crc {
                    break;
                }
                let Ok(rec) = WalRecord::decode(payload) else {
                    break;
                };
                records.push(rec);
                good += 8 + len;
            }
        } else if !bytes.is_empty() && !MAGIC.starts_with(&bytes[..bytes.len().min(MAGIC.len())]) {
            return Err(wal_err(path, "not an l2e write-ahead log (bad magic)"));
        }
        let cut = (bytes.len() - good) as u64;
        if good < MAGIC.len() {
            file.set_len(0).map_err(|e| wal_err(path, e))?;
            file.seek(SeekFrom::Start(0))
                .map_err(|e| wal_err(path, e))?;
            file.write_all(MAGIC).map_err(|e| wal_err(path, e))?;
            file.sync_all().map_err(|e| wal_err(path, e))?;
            good = MAGIC.len();
        } else if cut > 0 {
            file.set_len(good as u64).map_err(|e| wal_err(path, e))?;
            file.sync_all().map_err(|e| wal_err(path, e))?;
        }
        file.seek(SeekFrom::Start(good as u64))
            .map_err(|e| wal_err(path, e))?;
        let recovery = Recovery {
            records: records.len(),
            cut_bytes: if bytes.len() < MAGIC.len() { 0 } else { cut },
        };
        Ok((
            Wal {
                path: path.to_owned(),
                file,
                fsync,
                dirty: false,
                len: good as u64,
            },
            records,
            recovery,
        ))
    }

    /// Appends one record with a single write (and fsyncs with `fsync = always`).
    pub fn append(&mut self, rec: &WalRecord) -> Result<()> {
        let len = rec.encoded_len();
        let mut buf = Vec::with_capacity(8 + len);
        buf.extend_from_slice(&(len as u32).to_le_bytes());
        buf.extend_from_slice(&[0; 4]);
        rec.encode(&mut buf).map_err(|e| wal_err(&self.path, e))?;
        let crc = crc32(&buf[8..]);
        buf[4..8].copy_from_slice(&crc.to_le_bytes());
        if let Err(e) = self.file.write_all(&buf) {
            // leave no partial record behind for the next append
            let _ = self.file.set_len(self.len);
            let _ = self.file.seek(SeekFrom::Start(self.len));
            return Err(wal_err(&self.path, e));
        }
        self.len += buf.len() as u64;
        self.dirty = true;
        if self.fsync == Fsync::Always {
            self.sync()?;
        }
        Ok(())
    }

    /// Flushes written records to disk if any are not yet.
    pub fn sync(&mut self) -> Result<()> {
        if self.dirty {
            self.file.sync_data().map_err(|e| wal_err(&self.path, e))?;
            self.dirty = false;
        }
        Ok(())
    }

    /// Bytes in the log.
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the log holds no record.
    pub fn is_empty(&self) -> bool {
        self.len <= MAGIC.len() as u64
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(i: u64) -> WalRecord {
        WalRecord {
            episode: Some(pb::Episode {
                actor_id: "a".into(),
                sequence: i,
                ..Default::default()
            }),
            plan_id: i,
            kind: kind::PLANS,
            copy_plans: vec![i, i + 1],
            goal_pairs: vec![],
        }
    }

    #[test]
    fn round_trip_and_torn_tail() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("wal.log");
        {
            let (mut w, recs, r) = Wal::open(&path, Fsync::Never).unwrap();
            assert!(recs.is_empty() && r == Recovery::default() && w.is_empty());
            for i in 0..5 {
                w.append(&rec(i)).unwrap();
            }
        }
        let full = std::fs::metadata(&path).unwrap().len();
        // torn: cut the last record in half
        let f = OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(full - 7).unwrap();
        drop(f);
        let (mut w, recs, r) = Wal::open(&path, Fsync::Always).unwrap();
        assert_eq!(recs, (0..4).map(rec).collect::<Vec<_>>());
        assert_eq!(r.records, 4);
        assert!(r.cut_bytes > 0);
        w.append(&rec(9)).unwrap();
        drop(w);
        // corrupt: flip a byte in the last record's payload
        let mut bytes = std::fs::read(&path).unwrap();
        let n = bytes.len();
        bytes[n - 2] ^= 0xff;
        std::fs::write(&path, &bytes).unwrap();
        let (_, recs, r) = Wal::open(&path, Fsync::Never).unwrap();
        assert_eq!(recs.len(), 4);
        assert!(r.cut_bytes > 0);
        std::fs::write(&path, b"garbage!garbage").unwrap();
        assert!(Wal::open(&path, Fsync::Never).is_err());
    }
}
