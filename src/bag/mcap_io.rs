//! MCAP storage: reading (tolerant of damage) and writing (rosbag2 layout).

use super::{Bag, BagError, BagMessage, Connection, Qos, Storage};
use mcap::read::{MessageStream, Options};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Target size of an uncompressed chunk, bytes. Small, so that a writer killed part-way
/// loses at most this much.
pub const CHUNK_SIZE: u64 = 64 * 1024;

/// Reads an MCAP file from memory. Fails only when not even the start is readable;
/// damage later ends the read with a warning.
pub fn read_mcap(bytes: &[u8]) -> Result<Bag, String> {
    let stream = MessageStream::new_with_options(bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| e.to_string())?;
    let mut bag = Bag {
        storage: Some(Storage::Mcap),
        ..Bag::default()
    };
    let mut by_channel: BTreeMap<u16, usize> = BTreeMap::new();
    for item in stream {
        match item {
            Ok(m) => {
                let ch = &m.channel;
                let conn = match by_channel.get(&ch.id) {
                    Some(&i) => i,
                    None => {
                        let (type_name, definition) = match &ch.schema {
                            Some(s) => (
                                s.name.clone(),
                                (s.encoding == "ros2msg")
                                    .then(|| String::from_utf8_lossy(&s.data).into_owned()),
                            ),
                            None => (String::new(), None),
                        };
                        let i = bag.intern(Connection {
                            topic: ch.topic.clone(),
                            type_name,
                            encoding: ch.message_encoding.clone(),
                            definition,
                        });
                        by_channel.insert(ch.id, i);
                        i
                    }
                };
                bag.messages.push(BagMessage {
                    connection: conn,
                    log_time_ns: m.log_time,
                    data: m.data.into_owned(),
                });
            }
            Err(e) => {
                bag.warnings.push(format!(
                    "MCAP damaged after {} message(s): {e}; the messages before the damage are used",
                    bag.messages.len()
                ));
                return Ok(bag);
            }
        }
    }
    if !bytes.ends_with(super::MCAP_MAGIC) || bytes.len() < 2 * super::MCAP_MAGIC.len() {
        bag.warnings.push(format!(
            "MCAP file is truncated (no end magic); {} message(s) read before the end",
            bag.messages.len()
        ));
    }
    Ok(bag)
}

#[derive(Debug)]
struct Topic {
    name: String,
    type_name: String,
    qos: Qos,
    channel: u16,
    count: u64,
}

/// What [`BagWriter::finish`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct WriteSummary {
    /// The MCAP file.
    pub file: PathBuf,
    /// Messages per topic, in the order the topics were added.
    pub counts: Vec<(String, u64)>,
    /// All messages.
    pub total: u64,
}

/// Writes a rosbag2 MCAP bag: a directory `NAME/` with `NAME_0.mcap` and
/// `metadata.yaml`, or a bare file when the path ends in `.mcap`.
pub struct BagWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    dir: Option<PathBuf>,
    file: PathBuf,
    topics: Vec<Topic>,
    first_ns: Option<u64>,
    last_ns: u64,
    sequence: u32,
}

impl std::fmt::Debug for BagWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BagWriter")
            .field("file", &self.file)
            .field("topics", &self.topics)
            .finish_non_exhaustive()
    }
}

impl BagWriter {
    /// Creates the bag. An existing path is an error unless `overwrite` is set.
    pub fn create(path: &Path, overwrite: bool) -> Result<Self, BagError> {
        let werr = |message: String| BagError::Write {
            path: path.to_path_buf(),
            message,
        };
        if path.exists() {
            if !overwrite {
                return Err(werr("it exists (pass --overwrite to replace it)".into()));
            }
            let r = if path.is_dir() {
                std::fs::remove_dir_all(path)
            } else {
                std::fs::remove_file(path)
            };
            r.map_err(|e| werr(format!("cannot replace it: {e}")))?;
        }
        let bare = path.extension().is_some_and(|e| e == "mcap");
        let (dir, file) = if bare {
            (None, path.to_path_buf())
        } else {
            std::fs::create_dir_all(path).map_err(|e| werr(e.to_string()))?;
            let stem = path
                .file_name()
                .map_or("bag".into(), |n| n.to_string_lossy().into_owned());
            (
                Some(path.to_path_buf()),
                path.join(format!("{stem}_0.mcap")),
            )
        };
        let f = File::create(&file).map_err(|e| werr(e.to_string()))?;
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("speed-advisor-", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .create(BufWriter::new(f))
            .map_err(|e| werr(e.to_string()))?;
        Ok(Self {
            writer: Some(writer),
            dir,
            file,
            topics: Vec::new(),
            first_ns: None,
            last_ns: 0,
            sequence: 0,
        })
    }

    fn werr(&self, e: impl std::fmt::Display) -> BagError {
        BagError::Write {
            path: self.file.clone(),
            message: e.to_string(),
        }
    }

    /// Adds a topic; `definition` is its `ros2msg` text (see
    /// [`definitions`](super::definitions)), `None` for a type without one (written
    /// schemaless). Returns the topic's handle for [`write`](Self::write).
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        definition: Option<&str>,
        qos: Qos,
    ) -> Result<usize, BagError> {
        if let Some(i) = self.topics.iter().position(|t| t.name == name) {
            return Ok(i);
        }
        let file = self.file.clone();
        let finished = move || BagError::Write {
            path: file,
            message: "the bag is finished".into(),
        };
        let w = self.writer.as_mut().ok_or_else(finished.clone())?;
        let type_name = super::definitions::full_name(type_name);
        let schema = match definition {
            Some(d) => w.add_schema(&type_name, "ros2msg", d.as_bytes()),
            None => Ok(0),
        };
        let schema = schema.map_err(|e| BagError::Write {
            path: PathBuf::from(&type_name),
            message: e.to_string(),
        })?;
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), qos.yaml_item(0));
        let channel = w
            .add_channel(schema, name, "cdr", &meta)
            .map_err(|e| BagError::Write {
                path: PathBuf::from(name),
                message: e.to_string(),
            })?;
        self.topics.push(Topic {
            name: name.to_string(),
            type_name,
            qos,
            channel,
            count: 0,
        });
        Ok(self.topics.len() - 1)
    }

    /// Writes one message (CDR with its header) at `log_time_ns`.
    pub fn write(&mut self, topic: usize, log_time_ns: u64, data: &[u8]) -> Result<(), BagError> {
        let Some(t) = self.topics.get_mut(topic) else {
            return Err(BagError::Write {
                path: self.file.clone(),
                message: format!("no topic {topic}"),
            });
        };
        t.count += 1;
        let channel = t.channel;
        self.sequence = self.sequence.wrapping_add(1);
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let Some(w) = self.writer.as_mut() else {
            return Err(self.werr("the bag is finished"));
        };
        w.write_to_known_channel(&header, data)
            .map_err(|e| BagError::Write {
                path: PathBuf::from(&self.file),
                message: e.to_string(),
            })
    }

    /// Messages written so far.
    pub fn count(&self) -> u64 {
        self.topics.iter().map(|t| t.count).sum()
    }

    /// Ends the MCAP file (summary, footer) and writes `metadata.yaml`.
    pub fn finish(mut self) -> Result<WriteSummary, BagError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(|e| self.werr(e))?;
            let mut inner = w.into_inner();
            use std::io::Write as _;
            inner.flush().map_err(|e| self.werr(e))?;
        }
        let total = self.count();
        if let Some(dir) = &self.dir {
            let text = self.metadata_yaml(total);
            let p = dir.join("metadata.yaml");
            std::fs::write(&p, text).map_err(|e| BagError::Write {
                path: p.clone(),
                message: e.to_string(),
            })?;
        }
        Ok(WriteSummary {
            file: self.file.clone(),
            counts: self
                .topics
                .iter()
                .map(|t| (t.name.clone(), t.count))
                .collect(),
            total,
        })
    }

    fn metadata_yaml(&self, total: u64) -> String {
        let start = self.first_ns.unwrap_or(0);
        let duration = self.last_ns.saturating_sub(start);
        let file = self
            .file
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        let mut s = String::from("rosbag2_bagfile_information:\n");
        s += "  version: 9\n  storage_identifier: mcap\n";
        s += &format!("  duration:\n    nanoseconds: {duration}\n");
        s += &format!("  starting_time:\n    nanoseconds_since_epoch: {start}\n");
        s += &format!("  message_count: {total}\n  topics_with_message_count:\n");
        for t in &self.topics {
            s += &format!(
                "  - topic_metadata:\n      name: {}\n      type: {}\n      serialization_format: cdr\n      offered_qos_profiles:\n{}\n      type_description_hash: ''\n    message_count: {}\n",
                t.name,
                t.type_name,
                t.qos.yaml_item(6),
                t.count
            );
        }
        s += "  compression_format: ''\n  compression_mode: ''\n";
        s += &format!("  relative_file_paths:\n  - {file}\n");
        s += &format!(
            "  files:\n  - path: {file}\n    starting_time:\n      nanoseconds_since_epoch: {start}\n    duration:\n      nanoseconds: {duration}\n    message_count: {total}\n"
        );
        s += "  custom_data: {}\n  ros_distro: jazzy\n";
        s
    }
}
