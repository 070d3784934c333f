//! MCAP storage: reading (tolerant of damage) and writing (rosbag2 layout).

use super::{Bag, BagError, BagMessage, Connection, Qos, Storage};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Target size of an uncompressed chunk, bytes. Small, so that a writer killed part-way
/// loses at most this much.
pub const CHUNK_SIZE: u64 = 64 * 1024;

/// The largest record, chunk or decompressed chunk the reader accepts: 256 × the file's
/// size, at least 1 MiB and at most 128 MiB. A corrupt length therefore fails instead of
/// reserving memory for it (the mcap crate's `MessageStream` reserved whatever length a
/// chunk's record claimed: 2⁵² bytes in one fuzzed file).
fn record_limit(file_len: usize) -> usize {
    file_len.saturating_mul(256).clamp(1 << 20, 128 << 20)
}

const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;

/// A little-endian cursor over a record body; every read checks the bytes left.
struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if n > self.0.len() {
            return None;
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Some(head)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = usize::try_from(self.u32()?).ok()?;
        self.take(n)
    }
    fn string(&mut self) -> Option<String> {
        Some(String::from_utf8_lossy(self.bytes()?).into_owned())
    }
}

/// Schema record: id, name, encoding, data.
fn parse_schema(body: &[u8]) -> Option<(u16, String, String, &[u8])> {
    let mut c = Cursor(body);
    Some((c.u16()?, c.string()?, c.string()?, c.bytes()?))
}

/// Channel record: id, schema id, topic, message encoding (the metadata map is not
/// needed).
fn parse_channel(body: &[u8]) -> Option<(u16, u16, String, String)> {
    let mut c = Cursor(body);
    Some((c.u16()?, c.u16()?, c.string()?, c.string()?))
}

/// Message record: channel id, sequence, log time, publish time, then the payload.
fn parse_message(body: &[u8]) -> Option<(u16, u64, &[u8])> {
    let mut c = Cursor(body);
    let channel = c.u16()?;
    let _sequence = c.u32()?;
    let log_time = c.u64()?;
    let _publish_time = c.u64()?;
    Some((channel, log_time, c.0))
}

/// Reads an MCAP file from memory with the mcap crate's sans-io reader and a bounded
/// record length (256 × the file's size, at least 1 MiB and at most 128 MiB). Fails only when not even the start is readable;
/// damage later ends the read with a warning, keeping every message before it.
pub fn read_mcap(bytes: &[u8]) -> Result<Bag, String> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    if !bytes.starts_with(super::MCAP_MAGIC) {
        return Err("no MCAP magic at the start".into());
    }
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(record_limit(bytes.len())),
    );
    let mut bag = Bag {
        storage: Some(Storage::Mcap),
        ..Bag::default()
    };
    // Schema id → (name, encoding, text); channel id → (topic, schema id, encoding).
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (String, u16, String)> = BTreeMap::new();
    let mut by_channel: BTreeMap<u16, usize> = BTreeMap::new();
    let mut pos = 0usize;
    let mut unknown_channel = 0usize;
    let mut damage: Option<String> = None;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let k = n.min(bytes.len() - pos);
                reader.insert(k).copy_from_slice(&bytes[pos..pos + k]);
                reader.notify_read(k);
                pos += k;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                // Only the three records a replay needs are parsed, by hand: the mcap
                // crate's record parser reserves whatever length a string claims (1.6 GB
                // for one fuzzed metadata record) before reading it.
                let parsed = match opcode {
                    OP_SCHEMA => parse_schema(data).map(|(id, name, enc, text)| {
                        schemas.insert(id, (name, enc, text.to_vec()));
                    }),
                    OP_CHANNEL => parse_channel(data).map(|(id, schema, topic, enc)| {
                        channels.insert(id, (topic, schema, enc));
                    }),
                    OP_MESSAGE => parse_message(data).map(|(channel_id, log_time, payload)| {
                        let conn = match by_channel.get(&channel_id) {
                            Some(&i) => i,
                            None => {
                                let Some((topic, schema_id, encoding)) = channels.get(&channel_id)
                                else {
                                    unknown_channel += 1;
                                    return;
                                };
                                let (type_name, definition) = match schemas.get(schema_id) {
                                    Some((name, enc, text)) => (
                                        name.clone(),
                                        (enc == "ros2msg")
                                            .then(|| String::from_utf8_lossy(text).into_owned()),
                                    ),
                                    None => (String::new(), None),
                                };
                                let i = bag.intern(Connection {
                                    topic: topic.clone(),
                                    type_name,
                                    encoding: encoding.clone(),
                                    definition,
                                });
                                by_channel.insert(channel_id, i);
                                i
                            }
                        };
                        bag.messages.push(BagMessage {
                            connection: conn,
                            log_time_ns: log_time,
                            data: payload.to_vec(),
                        });
                    }),
                    _ => Some(()),
                };
                if parsed.is_none() {
                    damage = Some(format!("malformed record (opcode {opcode:#04x})"));
                    break;
                }
            }
            Err(e) => {
                damage = Some(e.to_string());
                break;
            }
        }
    }
    if unknown_channel > 0 {
        bag.warnings.push(format!(
            "{unknown_channel} message(s) name a channel the file never defines; skipped"
        ));
    }
    let truncated =
        !bytes.ends_with(super::MCAP_MAGIC) || bytes.len() < 2 * super::MCAP_MAGIC.len();
    match damage {
        Some(e) => bag.warnings.push(format!(
            "MCAP damaged{} after {} message(s): {e}; the messages before the damage are used",
            if truncated { " (truncated)" } else { "" },
            bag.messages.len()
        )),
        None if truncated => bag.warnings.push(format!(
            "MCAP file is truncated (no end magic); {} message(s) read before the end",
            bag.messages.len()
        )),
        None => {}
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
