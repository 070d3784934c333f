//! rosbag2 recordings: reading MCAP and sqlite3 bags, writing MCAP bags.
//!
//! This module is a shell, not planning code: it reads and writes files. The replay and
//! the simulator use it; the advisor never sees it.
//!
//! # Reading
//! [`read`] takes a bag directory (with `metadata.yaml`, possibly several files) or a
//! bare `.mcap` / `.db3` file (recognised by its first bytes, whatever its name). Every
//! message readable before any damage is returned; damage (a truncated file, a corrupt
//! chunk, a malformed database page) ends the read with a warning in
//! [`Bag::warnings`], not an error. Messages are returned in log-time order, as
//! `ros2 bag play` plays them (stable: equal times keep their file order); messages that
//! were out of order in the file are counted in a warning.
//!
//! # Writing
//! [`BagWriter`] writes the MCAP storage of rosbag2 (profile `ros2`, `ros2msg` schemas
//! with their dependencies, `cdr` channels, the same QoS in the channel metadata and in
//! `metadata.yaml`, zstd chunks) and, for a directory, the `metadata.yaml` that
//! `ros2 bag info`/`ros2 bag play` and the `rosbags` library read. Chunks are small
//! ([`CHUNK_SIZE`]) so that a writer killed part-way leaves a file that MCAP readers read
//! up to its last complete chunk. Output is deterministic: the same calls give the same
//! bytes.

pub mod definitions;
mod mcap_io;
mod sqlite;

pub use crate::msgs::{decode_cdr as decode, CdrError};
pub use mcap_io::{read_mcap, BagWriter, WriteSummary, CHUNK_SIZE};
pub use sqlite::read_sqlite;

use std::path::{Path, PathBuf};

/// Errors reading or writing a bag. Damage inside a readable bag is a warning, not an
/// error (see [`Bag::warnings`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BagError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// `metadata.yaml` names a storage this reader does not know.
    #[error("{path}: unknown storage_identifier `{id}` (known: mcap, sqlite3)")]
    UnknownStorage {
        /// The metadata file.
        path: PathBuf,
        /// The identifier.
        id: String,
    },
    /// `metadata.yaml` is malformed.
    #[error("{path}: {message}")]
    Metadata {
        /// The metadata file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The file is neither MCAP nor sqlite3, or is unreadable from its first record.
    #[error("{path}: not a rosbag2 file: {reason}")]
    NotABag {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The output could not be written.
    #[error("writing {path}: {message}")]
    Write {
        /// The output.
        path: PathBuf,
        /// What failed.
        message: String,
    },
}

/// The storage format of a bag file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// MCAP (rosbag2's default since Iron).
    Mcap,
    /// sqlite3 (`.db3`, Humble's default).
    Sqlite3,
}

impl Storage {
    /// The rosbag2 `storage_identifier`.
    pub fn id(self) -> &'static str {
        match self {
            Storage::Mcap => "mcap",
            Storage::Sqlite3 => "sqlite3",
        }
    }
}

/// A topic of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    /// Topic name.
    pub topic: String,
    /// Message type, `pkg/msg/Type`.
    pub type_name: String,
    /// Serialization format (`cdr`).
    pub encoding: String,
    /// The embedded `ros2msg` definition, when the bag has one.
    pub definition: Option<String>,
}

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct BagMessage {
    /// Index into [`Bag::connections`].
    pub connection: usize,
    /// Receive time, ns since the epoch (the clock of the recording).
    pub log_time_ns: u64,
    /// Serialized message (CDR with its 4-byte encapsulation header).
    pub data: Vec<u8>,
}

/// A bag read into memory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Bag {
    /// Storage of the (first) file.
    pub storage: Option<Storage>,
    /// Topics.
    pub connections: Vec<Connection>,
    /// Messages in log-time order.
    pub messages: Vec<BagMessage>,
    /// Damage and oddities found while reading, one line each.
    pub warnings: Vec<String>,
}

impl Bag {
    /// The index of the connection of `topic`, if any.
    pub fn connection(&self, topic: &str) -> Option<usize> {
        self.connections.iter().position(|c| c.topic == topic)
    }

    /// Index of the connection with this topic and type, added if new.
    pub(crate) fn intern(&mut self, c: Connection) -> usize {
        if let Some(i) = self
            .connections
            .iter()
            .position(|k| k.topic == c.topic && k.type_name == c.type_name)
        {
            if self.connections[i].definition.is_none() {
                self.connections[i].definition = c.definition;
            }
            i
        } else {
            self.connections.push(c);
            self.connections.len() - 1
        }
    }

    /// Sorts the messages by log time (stable) and warns if the file order was not.
    pub(crate) fn sort(&mut self) {
        let late = self
            .messages
            .windows(2)
            .filter(|w| w[1].log_time_ns < w[0].log_time_ns)
            .count();
        if late > 0 {
            self.warnings.push(format!(
                "{late} message(s) were out of log-time order in the file; read in log-time order"
            ));
            self.messages.sort_by_key(|m| m.log_time_ns);
        }
    }

    fn append(&mut self, other: Bag) {
        let map: Vec<usize> = other
            .connections
            .into_iter()
            .map(|c| self.intern(c))
            .collect();
        self.storage = self.storage.or(other.storage);
        self.messages
            .extend(other.messages.into_iter().map(|m| BagMessage {
                connection: map[m.connection],
                ..m
            }));
        self.warnings.extend(other.warnings);
    }
}

/// Encodes one of the project's message types as little-endian CDR with its header
/// ([`crate::msgs::encode_cdr`]; these plain structs always encode — should one not, the
/// payload is the bare header, which every reader rejects as a short message).
pub fn encode<T: serde::Serialize>(value: &T) -> Vec<u8> {
    crate::msgs::encode_cdr(value).unwrap_or_else(|_| vec![0, 1, 0, 0])
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> BagError + '_ {
    move |source| BagError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads one bag file, recognised by its first bytes.
pub fn read_file(path: &Path) -> Result<Bag, BagError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    if bytes.starts_with(MCAP_MAGIC) {
        read_mcap(&bytes).map_err(|reason| BagError::NotABag {
            path: path.to_path_buf(),
            reason,
        })
    } else if bytes.starts_with(SQLITE_MAGIC) {
        drop(bytes);
        read_sqlite(path)
    } else {
        Err(BagError::NotABag {
            path: path.to_path_buf(),
            reason: if bytes.is_empty() {
                "the file is empty".into()
            } else {
                "it starts with neither the MCAP magic nor `SQLite format 3`".into()
            },
        })
    }
}

/// Reads a bag: a directory with `metadata.yaml`, or a bare `.mcap`/`.db3` file.
pub fn read(path: &Path) -> Result<Bag, BagError> {
    if !path.is_dir() {
        let mut bag = read_file(path)?;
        bag.sort();
        return Ok(bag);
    }
    let meta_path = path.join("metadata.yaml");
    let files = if meta_path.exists() {
        let text = std::fs::read_to_string(&meta_path).map_err(io_err(&meta_path))?;
        metadata_files(&text, &meta_path)?
    } else {
        // No metadata: every bag file in the directory, in name order.
        let mut files: Vec<String> = std::fs::read_dir(path)
            .map_err(io_err(path))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".mcap") || n.ends_with(".db3"))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(BagError::NotABag {
                path: path.to_path_buf(),
                reason: "a directory without metadata.yaml or .mcap/.db3 files".into(),
            });
        }
        files
    };
    let mut bag = Bag::default();
    for f in files {
        let p = path.join(&f);
        match read_file(&p) {
            Ok(b) => bag.append(b),
            Err(e @ BagError::Io { .. }) if bag.messages.is_empty() => return Err(e),
            Err(e) => bag.warnings.push(e.to_string()),
        }
    }
    bag.sort();
    Ok(bag)
}

/// The files `metadata.yaml` lists, after checking its storage identifier.
fn metadata_files(text: &str, path: &Path) -> Result<Vec<String>, BagError> {
    let meta = |message: String| BagError::Metadata {
        path: path.to_path_buf(),
        message,
    };
    let doc: serde_norway::Value =
        serde_norway::from_str(text).map_err(|e| meta(format!("not YAML: {e}")))?;
    let info = doc
        .get("rosbag2_bagfile_information")
        .ok_or_else(|| meta("no `rosbag2_bagfile_information`".into()))?;
    let id = info
        .get("storage_identifier")
        .and_then(|v| v.as_str())
        .ok_or_else(|| meta("no `storage_identifier`".into()))?;
    if id != "mcap" && id != "sqlite3" {
        return Err(BagError::UnknownStorage {
            path: path.to_path_buf(),
            id: id.to_string(),
        });
    }
    let files: Vec<String> = info
        .get("relative_file_paths")
        .and_then(|v| v.as_sequence())
        .ok_or_else(|| meta("no `relative_file_paths` list".into()))?
        .iter()
        .map(|v| {
            v.as_str()
                .map(String::from)
                .ok_or_else(|| meta(format!("`relative_file_paths` entry {v:?} is not a string")))
        })
        .collect::<Result<_, _>>()?;
    if let Some(bad) = files
        .iter()
        .find(|f| f.contains("..") || f.starts_with('/'))
    {
        return Err(meta(format!(
            "`relative_file_paths` entry `{bad}` leaves the bag directory"
        )));
    }
    Ok(files)
}

/// The QoS a topic is offered with, as rosbag2 records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (else volatile).
    pub transient_local: bool,
    /// History depth (keep last).
    pub depth: u32,
}

impl Qos {
    /// Inputs and most outputs: reliable, volatile, depth 10.
    pub const DEFAULT: Qos = Qos {
        reliable: true,
        transient_local: false,
        depth: 10,
    };
    /// Latched outputs: reliable, transient local, depth 1.
    pub const LATCHED: Qos = Qos {
        reliable: true,
        transient_local: true,
        depth: 1,
    };

    /// The profile as one YAML list item (keys sorted, as rosbags writes it), every line
    /// indented by `indent` spaces.
    pub fn yaml_item(&self, indent: usize) -> String {
        let zero = "\n    nsec: 0\n    sec: 0";
        let text = format!(
            "- avoid_ros_namespace_conventions: false\n  deadline:{zero}\n  depth: {}\n  durability: {}\n  history: keep_last\n  lifespan:{zero}\n  liveliness: automatic\n  liveliness_lease_duration:{zero}\n  reliability: {}",
            self.depth,
            if self.transient_local { "transient_local" } else { "volatile" },
            if self.reliable { "reliable" } else { "best_effort" },
        );
        let pad = " ".repeat(indent);
        text.lines()
            .map(|l| format!("{pad}{l}"))
            .collect::<Vec<_>>()
            .join("\n")
    }
}
