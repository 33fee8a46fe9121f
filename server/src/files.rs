//! A job's files under `data/jobs/<id>/`: the lattice, the frames (append-only, with an index),
//! and the message log (one JSON text message per line: curve points and crack events).
//!
//! Frames are stored as a keyframe every [`KEYFRAME_EVERY`] frames and deltas to the previous
//! frame in between, in the core's encoding, so a stream can send the stored bytes unchanged.
//! Readers only look at the first `frames`/`log_bytes` the runner has published, so they never
//! see a half-written record.

use dlsm::frame::{decode, Snapshot, KIND_KEYFRAME};
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

pub const KEYFRAME_EVERY: u64 = 10;
/// Index record: offset u64, length u32, kind u8, 3 bytes padding.
const INDEX_RECORD: u64 = 16;

pub struct JobFiles {
    pub dir: PathBuf,
}

impl JobFiles {
    pub fn new(jobs_dir: &Path, id: &str) -> JobFiles {
        JobFiles {
            dir: jobs_dir.join(id),
        }
    }
    pub fn lattice(&self) -> PathBuf {
        self.dir.join("lattice.bin")
    }
    pub fn frames(&self) -> PathBuf {
        self.dir.join("frames.bin")
    }
    pub fn index(&self) -> PathBuf {
        self.dir.join("frames.idx")
    }
    pub fn log(&self) -> PathBuf {
        self.dir.join("messages.jsonl")
    }
    pub fn vtk_zip(&self) -> PathBuf {
        self.dir.join("vtk.zip")
    }

    /// Start a run afresh: an earlier, interrupted attempt's files are dropped.
    pub fn reset(&self) -> io::Result<()> {
        if self.dir.exists() {
            fs::remove_dir_all(&self.dir)?;
        }
        fs::create_dir_all(&self.dir)
    }
}

pub struct FrameWriter {
    data: File,
    index: File,
    offset: u64,
    pub count: u64,
    last: Option<Snapshot>,
}

impl FrameWriter {
    pub fn create(files: &JobFiles) -> io::Result<FrameWriter> {
        Ok(FrameWriter {
            data: File::create(files.frames())?,
            index: File::create(files.index())?,
            offset: 0,
            count: 0,
            last: None,
        })
    }

    pub fn last_step(&self) -> Option<u64> {
        self.last.as_ref().map(|s| s.step)
    }

    pub fn append(&mut self, snap: Snapshot) -> io::Result<()> {
        let bytes = match &self.last {
            Some(base) if !self.count.is_multiple_of(KEYFRAME_EVERY) => snap.encode_delta(base),
            _ => snap.encode_keyframe(),
        };
        self.data.write_all(&bytes)?;
        let mut rec = [0u8; INDEX_RECORD as usize];
        rec[..8].copy_from_slice(&self.offset.to_le_bytes());
        rec[8..12].copy_from_slice(&(bytes.len() as u32).to_le_bytes());
        rec[12] = bytes[5];
        self.index.write_all(&rec)?;
        self.offset += bytes.len() as u64;
        self.count += 1;
        self.last = Some(snap);
        Ok(())
    }

    pub fn sync(&mut self) -> io::Result<()> {
        self.data.flush()?;
        self.index.flush()
    }
}

/// Reads published frames; keeps the files open.
pub struct FrameReader {
    data: File,
    index: File,
}

impl FrameReader {
    pub fn open(files: &JobFiles) -> io::Result<FrameReader> {
        Ok(FrameReader {
            data: File::open(files.frames())?,
            index: File::open(files.index())?,
        })
    }

    /// Frames in the index (may include one not yet published: callers bound by `frames`).
    pub fn stored(&self) -> io::Result<u64> {
        Ok(self.index.metadata()?.len() / INDEX_RECORD)
    }

    /// The stored bytes of frame `n` and their kind.
    pub fn raw(&mut self, n: u64) -> io::Result<(u8, Vec<u8>)> {
        let mut rec = [0u8; INDEX_RECORD as usize];
        self.index.seek(SeekFrom::Start(n * INDEX_RECORD))?;
        self.index.read_exact(&mut rec)?;
        let offset = u64::from_le_bytes(rec[..8].try_into().unwrap());
        let len = u32::from_le_bytes(rec[8..12].try_into().unwrap()) as usize;
        let mut buf = vec![0u8; len];
        self.data.seek(SeekFrom::Start(offset))?;
        self.data.read_exact(&mut buf)?;
        Ok((rec[12], buf))
    }

    /// Frame `n` in full, rebuilt from its keyframe and the deltas after it.
    pub fn snapshot(&mut self, n: u64) -> io::Result<Snapshot> {
        let key = n - n % KEYFRAME_EVERY;
        let mut snap: Option<Snapshot> = None;
        for k in key..=n {
            let (kind, bytes) = self.raw(k)?;
            debug_assert!(k != key || kind == KIND_KEYFRAME);
            let next = decode(&bytes, snap.as_ref())
                .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e.to_string()))?;
            snap = Some(next);
        }
        Ok(snap.expect("at least one frame decoded"))
    }
}

/// The message log a runner appends to.
pub struct LogWriter {
    file: File,
    pub bytes: u64,
}

impl LogWriter {
    pub fn create(files: &JobFiles) -> io::Result<LogWriter> {
        Ok(LogWriter {
            file: OpenOptions::new()
                .create(true)
                .write(true)
                .truncate(true)
                .open(files.log())?,
            bytes: 0,
        })
    }

    pub fn append(&mut self, msg: &serde_json::Value) -> io::Result<()> {
        let mut line = serde_json::to_vec(msg)?;
        line.push(b'\n');
        self.file.write_all(&line)?;
        self.bytes += line.len() as u64;
        Ok(())
    }
}

/// Whole log lines from byte `from` up to the published length `to`, at most about
/// [`LOG_CHUNK_BYTES`] at a time; returns the lines and the offset after them.
pub fn read_log(files: &JobFiles, from: u64, to: u64) -> io::Result<(Vec<String>, u64)> {
    if to <= from {
        return Ok((Vec::new(), from));
    }
    let mut f = File::open(files.log())?;
    f.seek(SeekFrom::Start(from))?;
    let len = (to - from).min(LOG_CHUNK_BYTES);
    let mut buf = vec![0u8; len as usize];
    f.read_exact(&mut buf)?;
    let end = match buf.iter().rposition(|&b| b == b'\n') {
        Some(i) => i + 1,
        None if len == to - from => buf.len(),
        // One line longer than a chunk: take it whole.
        None => {
            let mut rest = Vec::new();
            f.take(to - from - len).read_to_end(&mut rest)?;
            buf.extend_from_slice(&rest);
            buf.len()
        }
    };
    buf.truncate(end);
    let text = String::from_utf8(buf).map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
    Ok((
        text.lines().map(str::to_string).collect(),
        from + end as u64,
    ))
}

pub const LOG_CHUNK_BYTES: u64 = 1 << 20;
