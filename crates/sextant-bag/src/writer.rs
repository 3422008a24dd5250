//! A rosbag2-compatible MCAP writer.

use crate::{cdr, Error, Result};
use serde::Serialize;
use sextant_msgs::RosMessage;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Chunk compression.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Compression {
    /// None.
    None,
    /// LZ4 frames: fast (~280 MB/s here for 2 MiB frames, ratio ~1.5).
    Lz4,
    /// Zstandard level 1: smaller (ratio ~2.3), ~210 MB/s. The default.
    #[default]
    Zstd,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "none" => Ok(Compression::None),
            "lz4" => Ok(Compression::Lz4),
            "zstd" => Ok(Compression::Zstd),
            other => Err(format!("compression '{other}' is not one of none, lz4, zstd")),
        }
    }
}

/// Writer settings.
#[derive(Clone, Debug)]
pub struct WriterOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Target uncompressed chunk size, bytes (default 4 MiB: two frames).
    pub chunk_size: u64,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions { compression: Compression::Zstd, chunk_size: 4 << 20 }
    }
}

/// The QoS a topic was offered with, stored as rosbag2 does (`offered_qos_profiles` metadata).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (else volatile).
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: u32,
}

impl Qos {
    /// rosbag2's YAML: a list of one profile (history 1 = keep last; reliability 1 = reliable,
    /// 2 = best effort; durability 1 = transient local, 2 = volatile; infinite durations).
    pub fn to_rosbag2_yaml(&self) -> String {
        let inf = "{sec: 2147483647, nsec: 4294967295}";
        format!(
            "- history: 1\n  depth: {}\n  reliability: {}\n  durability: {}\n  deadline: {inf}\n  lifespan: {inf}\n  liveliness: 1\n  liveliness_lease_duration: {inf}\n  avoid_ros_namespace_conventions: false\n",
            self.depth,
            if self.reliable { 1 } else { 2 },
            if self.transient_local { 1 } else { 2 },
        )
    }
}

/// An MCAP bag being written. Call [`BagWriter::finish`]: dropping it leaves the summary unwritten
/// (readers then fall back to a linear scan).
pub struct BagWriter {
    inner: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, (u16, String)>,
    sequence: u32,
    bytes: u64,
    messages: u64,
}

impl BagWriter {
    /// Create `path` (overwriting).
    pub fn create(path: &Path, opts: &WriterOptions) -> Result<BagWriter> {
        let file = File::create(path).map_err(|source| Error::Io { path: path.display().to_string(), source })?;
        let compression = match opts.compression {
            Compression::None => None,
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::Zstd => Some(mcap::Compression::Zstd),
        };
        let inner = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("sextant-bag {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_level(1)
            .chunk_size(Some(opts.chunk_size))
            .create(BufWriter::with_capacity(1 << 20, file))?;
        Ok(BagWriter {
            inner,
            path: path.to_path_buf(),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            bytes: 0,
            messages: 0,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Message bytes written so far (before compression).
    pub fn bytes_written(&self) -> u64 {
        self.bytes
    }

    /// Messages written so far.
    pub fn messages_written(&self) -> u64 {
        self.messages
    }

    /// Declare `topic` carrying `M` (idempotent). Errors when the topic was declared with
    /// another type.
    pub fn add_topic<M: RosMessage>(&mut self, topic: &str, qos: Qos) -> Result<u16> {
        let ros_name = M::ros_name();
        if let Some((id, ty)) = self.channels.get(topic) {
            if *ty != ros_name {
                return Err(Error::Cdr(format!("topic {topic} already carries {ty}, not {ros_name}")));
            }
            return Ok(*id);
        }
        let schema = match self.schemas.get(&ros_name) {
            Some(&id) => id,
            None => {
                let id = self.inner.add_schema(&ros_name, "ros2msg", M::schema_text().as_bytes())?;
                self.schemas.insert(ros_name.clone(), id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        meta.insert("offered_qos_profiles".to_string(), qos.to_rosbag2_yaml());
        let id = self.inner.add_channel(schema, topic, "cdr", &meta)?;
        self.channels.insert(topic.to_string(), (id, ros_name));
        Ok(id)
    }

    /// Write already-serialized message bytes (encapsulation header + CDR) on a declared topic.
    pub fn write_serialized(&mut self, topic: &str, log_time_ns: u64, publish_time_ns: u64, data: &[u8]) -> Result<()> {
        let (id, _) = self
            .channels
            .get(topic)
            .ok_or_else(|| Error::Cdr(format!("topic {topic} was not declared (add_topic first)")))?;
        let header = mcap::records::MessageHeader {
            channel_id: *id,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.inner.write_to_known_channel(&header, data)?;
        self.bytes += data.len() as u64;
        self.messages += 1;
        Ok(())
    }

    /// Serialize and write `msg` on `topic` (declared on first use with `qos`).
    pub fn write<M: RosMessage + Serialize>(&mut self, topic: &str, qos: Qos, log_time_ns: u64, msg: &M) -> Result<()> {
        self.add_topic::<M>(topic, qos)?;
        let data = cdr::encode(msg)?;
        self.write_serialized(topic, log_time_ns, log_time_ns, &data)
    }

    /// Write the summary and index and flush: the bag is complete.
    pub fn finish(mut self) -> Result<()> {
        self.inner.finish()?;
        Ok(())
    }
}
