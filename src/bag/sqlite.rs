//! sqlite3 storage (rosbag2's default until Iron): tables `topics` and `messages`, and
//! from schema version 4 `message_definitions`.

use super::{Bag, BagError, BagMessage, Connection, Storage};
use rusqlite::{Connection as Db, OpenFlags};
use std::collections::BTreeMap;
use std::path::Path;

/// Reads a `.db3` file. Fails when the file is not an sqlite3 rosbag2 database; a
/// database damaged part-way gives the messages before the damage and a warning.
/// Messages are in insertion order, not sorted.
pub fn read_sqlite(path: &Path) -> Result<Bag, BagError> {
    let not_bag = |reason: String| BagError::NotABag {
        path: path.to_path_buf(),
        reason,
    };
    let db = Db::open_with_flags(
        path,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| not_bag(e.to_string()))?;
    let mut bag = Bag {
        storage: Some(Storage::Sqlite3),
        ..Bag::default()
    };
    // sqlite3 refuses a whole file whose header counts more pages than it holds (a
    // recording cut short) unless the schema is writable; the connection is read-only,
    // so this only lets it read the pages that are left.
    if let Some(w) = truncation(path) {
        bag.warnings.push(w);
        db.pragma_update(None, "writable_schema", true)
            .map_err(|e| not_bag(e.to_string()))?;
    }
    // Definitions by type, when the bag has them (schema version 4 and later).
    let mut defs: BTreeMap<String, String> = BTreeMap::new();
    let has_defs: bool = db
        .query_row(
            "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'message_definitions'",
            [],
            |r| r.get::<_, i64>(0),
        )
        .map(|n| n > 0)
        .map_err(|e| not_bag(e.to_string()))?;
    if has_defs {
        let mut q = db
            .prepare(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions",
            )
            .map_err(|e| not_bag(e.to_string()))?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                ))
            })
            .map_err(|e| not_bag(e.to_string()))?;
        for row in rows {
            match row {
                Ok((ty, enc, text)) if enc == "ros2msg" && !text.is_empty() => {
                    defs.insert(ty, text);
                }
                Ok(_) => {}
                Err(e) => {
                    bag.warnings
                        .push(format!("message_definitions unreadable: {e}"));
                    break;
                }
            }
        }
    }
    let mut topics: BTreeMap<i64, usize> = BTreeMap::new();
    {
        let mut q = db
            .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
            .map_err(|e| not_bag(format!("no rosbag2 `topics` table: {e}")))?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                ))
            })
            .map_err(|e| not_bag(e.to_string()))?;
        for row in rows {
            let (id, name, ty, fmt) = row.map_err(|e| not_bag(format!("topics: {e}")))?;
            let definition = defs.get(&ty).cloned();
            let i = bag.intern(Connection {
                topic: name,
                type_name: ty,
                encoding: fmt,
                definition,
            });
            topics.insert(id, i);
        }
    }
    // In insertion order (a table scan): a damaged page then ends the read after every
    // message stored before it; the caller sorts by log time.
    let mut q = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
        .map_err(|e| not_bag(format!("no rosbag2 `messages` table: {e}")))?;
    let mut rows = match q.query([]) {
        Ok(r) => r,
        Err(e) => {
            bag.warnings.push(format!("messages unreadable: {e}"));
            return Ok(bag);
        }
    };
    let mut unknown_topic = 0usize;
    loop {
        match rows.next() {
            Ok(Some(r)) => {
                let row: rusqlite::Result<(i64, i64, Vec<u8>)> =
                    (|| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))();
                match row {
                    Ok((tid, ts, data)) => match topics.get(&tid) {
                        Some(&c) => bag.messages.push(BagMessage {
                            connection: c,
                            log_time_ns: u64::try_from(ts).unwrap_or(0),
                            data,
                        }),
                        None => unknown_topic += 1,
                    },
                    Err(e) => {
                        bag.warnings.push(format!(
                            "message row {} unreadable: {e}",
                            bag.messages.len() + 1
                        ));
                    }
                }
            }
            Ok(None) => break,
            Err(e) => {
                bag.warnings.push(format!(
                    "sqlite3 database damaged after {} message(s): {e}; the messages before the damage are used",
                    bag.messages.len()
                ));
                break;
            }
        }
    }
    if unknown_topic > 0 {
        bag.warnings.push(format!(
            "{unknown_topic} message(s) name a topic id missing from `topics`; skipped"
        ));
    }
    Ok(bag)
}

/// A warning if the file is shorter than its header says (a valid in-header size:
/// the change counter matches the version-valid-for number).
fn truncation(path: &Path) -> Option<String> {
    use std::io::Read as _;
    let mut head = [0u8; 100];
    let mut f = std::fs::File::open(path).ok()?;
    f.read_exact(&mut head).ok()?;
    let len = f.metadata().ok()?.len();
    let be32 = |i: usize| u32::from_be_bytes([head[i], head[i + 1], head[i + 2], head[i + 3]]);
    let page_size = match u16::from_be_bytes([head[16], head[17]]) {
        1 => 65536,
        n => u64::from(n),
    };
    let expected = u64::from(be32(28)) * page_size;
    (be32(24) == be32(92) && expected > len).then(|| {
        format!("sqlite3 file is truncated ({len} of {expected} bytes); the messages on the pages left are used")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rosbag2 sqlite3 bag of `n` messages of 200 bytes on one topic.
    fn write_db(path: &Path, n: i64) {
        let db = Db::open(path).unwrap();
        db.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
               serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, \
               timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             CREATE INDEX timestamp_idx ON messages (timestamp ASC);
             INSERT INTO topics VALUES (1, '/t', 'std_msgs/msg/Float64', 'cdr', '');",
        )
        .unwrap();
        for i in 0..n {
            db.execute(
                "INSERT INTO messages (topic_id, timestamp, data) VALUES (1, ?1, ?2)",
                (i * 1000, vec![i as u8; 200]),
            )
            .unwrap();
        }
    }

    #[test]
    fn a_truncated_database_gives_the_messages_left_and_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bag.db3");
        write_db(&path, 400);
        assert_eq!(read_sqlite(&path).unwrap().messages.len(), 400);
        // Cut at 60 %, on a page boundary: sqlite3 alone calls the whole file malformed.
        // (A cut inside a page leaves that page's missing cells as rows of NULLs, skipped
        // with a warning each.)
        let bytes = std::fs::read(&path).unwrap();
        let page = 4096;
        std::fs::write(&path, &bytes[..bytes.len() * 6 / 10 / page * page]).unwrap();
        let bag = read_sqlite(&path).unwrap();
        let n = bag.messages.len();
        assert!(n > 0 && n < 400, "{n} messages");
        for (i, m) in bag.messages.iter().enumerate() {
            assert_eq!(m.log_time_ns, i as u64 * 1000);
            assert_eq!(m.data, vec![i as u8; 200]);
        }
        assert!(
            bag.warnings.iter().any(|w| w.contains("truncated")),
            "{:?}",
            bag.warnings
        );
    }
}
