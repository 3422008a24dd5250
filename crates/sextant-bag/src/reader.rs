//! A streaming MCAP reader that never panics or aborts on a damaged file.
//!
//! The top level is walked record by record here: every record's length is checked against what
//! is left of the file and against [`RECORD_LIMIT`] before its body is read, so no corrupt length
//! can trigger a huge allocation. A chunk is handed, alone, to the mcap crate's linear reader with
//! the same limit and CRC validation (checked before any message of it is yielded); a chunk that
//! fails is reported with its offset and skipped, and reading goes on with the next record. A file
//! cut short (a recorder killed mid-write) is read up to the last complete record.

use crate::{Error, Result};
use mcap::records::{op, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

/// No record (or decompressed chunk) may be larger than this: 1 GiB.
pub const RECORD_LIMIT: u64 = 1 << 30;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// One message of a bag.
#[derive(Clone, Debug, PartialEq)]
pub struct BagMessage {
    /// The channel's topic.
    pub topic: String,
    /// The schema's name (`sensor_msgs/msg/Image`); empty without a schema.
    pub schema_name: String,
    /// The channel's message encoding (`cdr` for ROS 2).
    pub encoding: String,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Publish time, ns.
    pub publish_time_ns: u64,
    /// The serialized message.
    pub data: Vec<u8>,
}

/// What the callback wants next.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// Stop reading (not an error).
    Stop,
}

/// How the read went.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReadReport {
    /// Messages handed to the callback.
    pub messages: u64,
    /// Bytes of the file read as complete records.
    pub bytes_recovered: u64,
    /// The file's size.
    pub file_bytes: u64,
    /// The file ends before its footer (cut short).
    pub truncated: bool,
    /// Chunks skipped because they were damaged.
    pub chunks_skipped: u64,
    /// Everything that was wrong, each with its offset.
    pub problems: Vec<String>,
}

impl ReadReport {
    /// A one-line summary for a warning ("recovered 1,234 messages (97.1 % of the file) ...").
    pub fn summary(&self) -> String {
        let pct = if self.file_bytes > 0 { 100.0 * self.bytes_recovered as f64 / self.file_bytes as f64 } else { 0.0 };
        format!(
            "{} messages read from {:.1} % of the file's {} bytes{}{}",
            self.messages,
            pct,
            self.file_bytes,
            if self.truncated { "; the file is truncated" } else { "" },
            if self.chunks_skipped > 0 {
                format!("; {} damaged chunk(s) skipped", self.chunks_skipped)
            } else {
                String::new()
            }
        )
    }
}

#[derive(Clone)]
struct ChannelInfo {
    topic: String,
    schema_id: u16,
    encoding: String,
}

#[derive(Default)]
struct State {
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, ChannelInfo>,
    unknown_channel: u64,
}

impl State {
    /// Handle one non-chunk record; returns the message if it is one.
    fn record(&mut self, rec: Record<'_>) -> Option<BagMessage> {
        match rec {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
                None
            }
            Record::Channel(c) => {
                self.channels
                    .insert(c.id, ChannelInfo { topic: c.topic, schema_id: c.schema_id, encoding: c.message_encoding });
                None
            }
            Record::Message { header, data } => match self.channels.get(&header.channel_id) {
                Some(ch) => Some(BagMessage {
                    topic: ch.topic.clone(),
                    schema_name: self.schemas.get(&ch.schema_id).cloned().unwrap_or_default(),
                    encoding: ch.encoding.clone(),
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    data: data.into_owned(),
                }),
                None => {
                    self.unknown_channel += 1;
                    None
                }
            },
            _ => None,
        }
    }
}

/// Check the length prefixes of a Schema or Channel record against its body before the `mcap`
/// crate parses it: its parser allocates each string at its prefix's length, so one damaged
/// prefix asked for 4 GB and aborted the process (found by the fuzz corpus,
/// `crates/sextant-cli/tests/fuzz.rs`). Other records have no length prefixes.
fn check_prefixes(opcode: u8, body: &[u8]) -> std::result::Result<(), String> {
    let (mut at, fields): (usize, &[&str]) = match opcode {
        op::SCHEMA => (2, &["name", "encoding", "data"]),
        op::CHANNEL => (4, &["topic", "message_encoding", "metadata"]),
        _ => return Ok(()),
    };
    // A u32 length and that many bytes inside `bytes` from `at`: the end of the field.
    let field = |bytes: &[u8], at: usize, name: &str| -> std::result::Result<usize, String> {
        let prefix = bytes
            .get(at..at + 4)
            .ok_or_else(|| format!("record 0x{opcode:02x} ends inside the length of its {name}"))?;
        let n = u32::from_le_bytes([prefix[0], prefix[1], prefix[2], prefix[3]]) as usize;
        let left = bytes.len() - (at + 4);
        if n > left {
            return Err(format!("record 0x{opcode:02x}: its {name} claims {n} bytes, {left} are left (damaged)"));
        }
        Ok(at + 4 + n)
    };
    for name in fields {
        let end = field(body, at, name)?;
        if *name == "metadata" {
            // The map's entries: a key and a value string each, within the map's bytes.
            let map = &body[at + 4..end];
            let mut p = 0;
            while p < map.len() {
                p = field(map, p, "metadata key")?;
                p = field(map, p, "metadata value")?;
            }
        }
        at = end;
    }
    Ok(())
}

/// Every record inside one chunk record (`bytes` = opcode, length, body), CRC-checked first.
fn chunk_records(bytes: &[u8], mut f: impl FnMut(Record<'_>)) -> std::result::Result<(), String> {
    let opts = LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(RECORD_LIMIT as usize);
    let mut reader = LinearReader::new_with_options(opts);
    let mut fed = false;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| e.to_string())? {
            LinearReadEvent::ReadRequest(_) => {
                if fed {
                    reader.notify_read(0);
                } else {
                    reader.insert(bytes.len()).copy_from_slice(bytes);
                    reader.notify_read(bytes.len());
                    fed = true;
                }
            }
            LinearReadEvent::Record { opcode, data } => {
                check_prefixes(opcode, data)?;
                f(mcap::parse_record(opcode, data).map_err(|e| e.to_string())?)
            }
        }
    }
    Ok(())
}

fn read_exact_or_eof(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Read every message of the MCAP file at `path` in file order, calling `f` for each. Errors
/// only when the file cannot be opened or is not MCAP at all (empty, wrong magic); damage inside
/// is reported in the [`ReadReport`] and the rest is read.
pub fn read_bag(path: &Path, mut f: impl FnMut(BagMessage) -> Flow) -> Result<ReadReport> {
    let name = path.display().to_string();
    let file = File::open(path).map_err(|source| Error::Io { path: name.clone(), source })?;
    let file_bytes = file.metadata().map_err(|source| Error::Io { path: name.clone(), source })?.len();
    let mut r = BufReader::with_capacity(1 << 20, file);
    let mut report = ReadReport { file_bytes, ..Default::default() };
    if file_bytes == 0 {
        return Err(Error::NotMcap { path: name, reason: "the file is empty".into() });
    }
    let mut magic = [0u8; 8];
    let n = read_exact_or_eof(&mut r, &mut magic).map_err(|source| Error::Io { path: name.clone(), source })?;
    if n < 8 || &magic != MAGIC {
        return Err(Error::NotMcap { path: name, reason: "it does not start with the MCAP magic".into() });
    }
    let mut pos = 8u64;
    report.bytes_recovered = 8;
    let mut state = State::default();
    let mut body = Vec::new();
    loop {
        let left = file_bytes - pos;
        if left == 0 {
            report.truncated = true;
            report.problems.push(format!("offset {pos}: the file ends without a footer (cut short)"));
            break;
        }
        let mut head = [0u8; 9];
        let n = read_exact_or_eof(&mut r, &mut head).map_err(|source| Error::Io { path: name.clone(), source })?;
        if n < 9 {
            report.truncated = true;
            report.problems.push(format!("offset {pos}: {n} bytes of a record header, then the end of the file"));
            break;
        }
        let opcode = head[0];
        let len = u64::from_le_bytes([head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8]]);
        if len > left - 9 {
            report.truncated = true;
            report.problems.push(format!(
                "offset {pos}: record 0x{opcode:02x} of {len} bytes, but only {} bytes are left: the file is cut short or damaged here",
                left - 9
            ));
            break;
        }
        if len > RECORD_LIMIT {
            report.problems.push(format!(
                "offset {pos}: record 0x{opcode:02x} of {len} bytes exceeds the {RECORD_LIMIT}-byte limit"
            ));
            break;
        }
        body.clear();
        body.resize(len as usize, 0);
        r.read_exact(&mut body).map_err(|source| Error::Io { path: name.clone(), source })?;
        let at = pos;
        pos += 9 + len;
        report.bytes_recovered = pos;
        let mut stop = false;
        match opcode {
            op::FOOTER => {
                let mut end = [0u8; 8];
                let n =
                    read_exact_or_eof(&mut r, &mut end).map_err(|source| Error::Io { path: name.clone(), source })?;
                if n < 8 || &end != MAGIC {
                    report.truncated = true;
                    report.problems.push(format!("offset {pos}: the closing MCAP magic is missing (cut short)"));
                } else {
                    report.bytes_recovered = pos + 8;
                }
                break;
            }
            op::CHUNK => {
                let mut bytes = Vec::with_capacity(9 + body.len());
                bytes.extend_from_slice(&head);
                bytes.extend_from_slice(&body);
                let mut msgs = Vec::new();
                match chunk_records(&bytes, |rec| {
                    if let Some(m) = state.record(rec) {
                        msgs.push(m);
                    }
                }) {
                    Ok(()) => {
                        for m in msgs {
                            report.messages += 1;
                            if f(m) == Flow::Stop {
                                stop = true;
                                break;
                            }
                        }
                    }
                    Err(e) => {
                        report.chunks_skipped += 1;
                        report.problems.push(format!("offset {at}: damaged chunk skipped: {e}"));
                    }
                }
            }
            op::SCHEMA | op::CHANNEL | op::MESSAGE => match check_prefixes(opcode, &body)
                .and_then(|()| mcap::parse_record(opcode, &body).map_err(|e| e.to_string()))
            {
                Ok(rec) => {
                    if let Some(m) = state.record(rec) {
                        report.messages += 1;
                        stop = f(m) == Flow::Stop;
                    }
                }
                Err(e) => report.problems.push(format!("offset {at}: unreadable record 0x{opcode:02x}: {e}")),
            },
            _ => {}
        }
        if stop {
            break;
        }
    }
    if state.unknown_channel > 0 {
        report.problems.push(format!("{} messages on channels never declared were skipped", state.unknown_channel));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &[u8]) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s);
        v
    }

    /// A Schema record whose name length was damaged to 0xFFFF_FF00 made the `mcap` crate
    /// allocate 4 GB and abort (fuzz case bag:1207); the prefixes are checked first.
    #[test]
    fn damaged_length_prefixes_are_errors_before_any_allocation() {
        let mut schema = 1u16.to_le_bytes().to_vec();
        schema.extend(string(b"sensor_msgs/msg/Image"));
        schema.extend(string(b"ros2msg"));
        schema.extend(string(b"uint32 height"));
        assert_eq!(check_prefixes(op::SCHEMA, &schema), Ok(()));
        let mut bad = schema.clone();
        bad[2..6].copy_from_slice(&0xFFFF_FF00u32.to_le_bytes());
        let e = check_prefixes(op::SCHEMA, &bad).unwrap_err();
        assert!(e.contains("its name claims 4294967040 bytes"), "{e}");
        assert!(check_prefixes(op::SCHEMA, &schema[..10]).is_err());
        let mut channel = [1u16.to_le_bytes(), 1u16.to_le_bytes()].concat();
        channel.extend(string(b"/star_tracker/image"));
        channel.extend(string(b"cdr"));
        let map = [string(b"offered_qos_profiles"), string(b"- history: 3")].concat();
        channel.extend(string(&map));
        assert_eq!(check_prefixes(op::CHANNEL, &channel), Ok(()));
        let mut bad = channel.clone();
        let key_at = channel.len() - map.len();
        bad[key_at..key_at + 4].copy_from_slice(&0x7FFF_FFFFu32.to_le_bytes());
        let e = check_prefixes(op::CHANNEL, &bad).unwrap_err();
        assert!(e.contains("metadata key claims 2147483647 bytes"), "{e}");
        assert_eq!(check_prefixes(op::MESSAGE, &[0; 3]), Ok(()));
    }
}
