//! The sweep's files: `sweep.json` (the definition) and one append-only
//! `trials-<I>.jsonl` per shard, one JSON object per line, written with one `write` per
//! line so a killed shard leaves at most a truncated last line.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::sweep::Sweep;

/// `out/trials-<index>.jsonl`.
pub fn shard_path(out: &Path, index: usize) -> PathBuf {
    out.join(format!("trials-{index}.jsonl"))
}

/// Writes `out/sweep.json` (through a temporary file and a rename, so shards starting
/// together never see half a file), or checks that the one there is the same sweep.
///
/// # Errors
///
/// A message if an existing `sweep.json` defines another sweep, or on I/O failure.
pub fn write_definition(out: &Path, sweep: &Sweep) -> Result<(), String> {
    let path = out.join("sweep.json");
    if let Ok(existing) = read_definition(out) {
        if existing == *sweep {
            return Ok(());
        }
        return Err(format!(
            "{} defines another sweep (hash {}, this one {}): use another --out",
            path.display(),
            existing.hash(),
            sweep.hash()
        ));
    }
    let text = serde_json::to_string_pretty(&sweep.to_json()).expect("JSON") + "\n";
    let tmp = out.join(format!("sweep.json.{}.tmp", std::process::id()));
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

/// The definition in `out/sweep.json`.
///
/// # Errors
///
/// A message if the file is missing or malformed.
pub fn read_definition(out: &Path) -> Result<Sweep, String> {
    let path = out.join("sweep.json");
    let text =
        std::fs::read_to_string(&path).map_err(|e| format!("reading {}: {e}", path.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    Sweep::from_json(&v)
}

/// The complete lines of a shard file and, if its last line is incomplete (no newline,
/// or not JSON), that line's number and byte offset.
pub struct ShardFile {
    pub records: Vec<Value>,
    pub truncated: Option<(usize, u64)>,
}

/// Parses `path` (an absent file is empty).
///
/// # Errors
///
/// A message naming the file and line if a line before the last is not a trial record.
pub fn read_shard(path: &Path) -> Result<ShardFile, String> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(format!("reading {}: {e}", path.display())),
    };
    let mut records = Vec::new();
    let mut offset = 0usize;
    let mut line_no = 0usize;
    while offset < bytes.len() {
        line_no += 1;
        let end = bytes[offset..].iter().position(|&b| b == b'\n');
        let parsed =
            end.and_then(|e| serde_json::from_slice::<Value>(&bytes[offset..offset + e]).ok());
        match (end, parsed) {
            (Some(e), Some(v)) if v.get("trial").is_some_and(Value::is_u64) => {
                records.push(v);
                offset += e + 1;
            }
            (None, _) => {
                return Ok(ShardFile {
                    records,
                    truncated: Some((line_no, offset as u64)),
                });
            }
            (Some(e), _) if offset + e + 1 == bytes.len() => {
                // A last line that has its newline but is not a record: a torn write.
                return Ok(ShardFile {
                    records,
                    truncated: Some((line_no, offset as u64)),
                });
            }
            _ => {
                return Err(format!(
                    "{} line {line_no} is not a trial record (and not the last line): the file is damaged",
                    path.display()
                ));
            }
        }
    }
    Ok(ShardFile {
        records,
        truncated: None,
    })
}

/// Reads a shard file before (re)running it: the trial indices it holds, after cutting
/// off a truncated last line (reported in the returned note; that trial is redone).
///
/// # Errors
///
/// A message if a record belongs to another sweep (hash mismatch) or the file is damaged.
pub fn load_and_repair(
    path: &Path,
    hash: &str,
) -> Result<(std::collections::BTreeSet<usize>, Option<String>), String> {
    let file = read_shard(path)?;
    let mut done = std::collections::BTreeSet::new();
    for (n, r) in file.records.iter().enumerate() {
        check_hash(path, n + 1, r, hash)?;
        done.insert(trial_index(r));
    }
    let note = match file.truncated {
        Some((line, offset)) => {
            let f = OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| format!("opening {}: {e}", path.display()))?;
            f.set_len(offset)
                .map_err(|e| format!("truncating {}: {e}", path.display()))?;
            Some(format!(
                "{}: line {line} was cut off mid-write (a killed run): removed, its trial is redone",
                path.display()
            ))
        }
        None => None,
    };
    Ok((done, note))
}

fn check_hash(path: &Path, line: usize, record: &Value, hash: &str) -> Result<(), String> {
    match record.get("sweep").and_then(Value::as_str) {
        Some(h) if h == hash => Ok(()),
        other => Err(format!(
            "{} line {line} belongs to another sweep definition (hash {}, this sweep {hash}): use another --out",
            path.display(),
            other.unwrap_or("none")
        )),
    }
}

fn trial_index(record: &Value) -> usize {
    record["trial"].as_u64().expect("checked when read") as usize
}

/// Appends whole lines to a shard file.
pub struct Appender {
    file: File,
    path: PathBuf,
}

impl Appender {
    /// Opens (creates) `path` for appending.
    ///
    /// # Errors
    ///
    /// A message on I/O failure.
    pub fn open(path: &Path) -> Result<Self, String> {
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| format!("opening {}: {e}", path.display()))?;
        Ok(Appender {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Writes `record` and a newline in one `write`, then syncs the data.
    ///
    /// # Errors
    ///
    /// A message on I/O failure.
    pub fn append(&mut self, record: &Value) -> Result<(), String> {
        let mut line = record.to_string();
        line.push('\n');
        self.file
            .write_all(line.as_bytes())
            .and_then(|()| self.file.sync_data())
            .map_err(|e| format!("writing {}: {e}", self.path.display()))
    }
}

/// The shard files in `out`, by name.
fn shard_files(out: &Path) -> Result<Vec<PathBuf>, String> {
    let mut names: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(|e| format!("reading {}: {e}", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("trials-") && n.ends_with(".jsonl"))
        })
        .collect();
    names.sort();
    Ok(names)
}

/// The trials recorded in the other shard files of `out` (complete lines only), so that a
/// rerun with another number of shards, or an extra process, does not redo them.
///
/// # Errors
///
/// As [`read_shard`], or a message if a record belongs to another sweep.
pub fn recorded_elsewhere(
    out: &Path,
    own: &Path,
    hash: &str,
) -> Result<std::collections::BTreeSet<usize>, String> {
    let mut done = std::collections::BTreeSet::new();
    for path in shard_files(out)?.into_iter().filter(|p| p != own) {
        for (n, r) in read_shard(&path)?.records.iter().enumerate() {
            check_hash(&path, n + 1, r, hash)?;
            done.insert(trial_index(r));
        }
    }
    Ok(done)
}

/// Every shard file's records in `out`, checked: none truncated, all of sweep `hash`,
/// duplicates identical apart from timing. Keyed by trial index.
///
/// # Errors
///
/// A message naming the file and line at fault.
pub fn read_all(out: &Path, hash: &str) -> Result<BTreeMap<usize, Value>, String> {
    let mut all = BTreeMap::new();
    for path in shard_files(out)? {
        let file = read_shard(&path)?;
        if let Some((line, _)) = file.truncated {
            return Err(format!(
                "{} line {line} is truncated (a killed shard): rerun that shard to redo it before merging",
                path.display()
            ));
        }
        for (n, r) in file.records.into_iter().enumerate() {
            check_hash(&path, n + 1, &r, hash)?;
            let i = trial_index(&r);
            if let Some(previous) = all.get(&i)
                && without_timing(previous) != without_timing(&r)
            {
                return Err(format!(
                    "{} line {}: trial {i} is recorded twice with different results",
                    path.display(),
                    n + 1
                ));
            }
            all.entry(i).or_insert(r);
        }
    }
    Ok(all)
}

/// A record without its timing fields.
pub fn without_timing(record: &Value) -> Value {
    let mut r = record.clone();
    if let Some(m) = r.as_object_mut() {
        m.remove("wall_seconds");
        m.remove("refit_seconds");
    }
    r
}
