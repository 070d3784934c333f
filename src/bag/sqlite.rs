//! sqlite3 storage (rosbag2's default until Iron): tables `topics` and `messages`, and
//! from schema version 4 `message_definitions`.

use super::{Bag, BagError, BagMessage, Connection, Storage};
use rusqlite::{Connection as Db, OpenFlags};
use std::collections::BTreeMap;
use std::path::Path;

/// Reads a `.db3` file. Fails when the file is not an sqlite3 rosbag2 database; a
/// database damaged part-way gives the messages before the damage and a warning.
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
    let mut q = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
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
