//! ROS 2 bags in MCAP for Sextant.
//!
//! * [`cdr`]: a message to and from the bytes ROS 2 puts on the wire and in bags: the 4-byte
//!   encapsulation header `00 01 00 00` (CDR, little endian) then the CDR body, aligned from after
//!   the header.
//! * [`BagWriter`]: MCAP as rosbag2 writes it — profile `ros2`, one `ros2msg` schema per type (its
//!   `.msg` text with every dependency), channels with `cdr` encoding and rosbag2's
//!   `offered_qos_profiles` metadata, zstd or lz4 chunks — so `ros2 bag`, rosbags, the mcap tools and
//!   Foxglove/Rerun read it.
//! * [`read_bag`]: a reader for any MCAP, streaming, that never panics or aborts: records are
//!   length-checked against the file and a limit before anything is allocated, chunk CRCs are
//!   checked, a corrupt chunk is reported by offset and skipped, a truncated file is read up to the
//!   cut (the report says how much was recovered).

pub mod cdr;
mod reader;
mod writer;

pub use reader::{read_bag, BagMessage, Flow, ReadReport};
pub use writer::{BagWriter, Compression, Qos, WriterOptions};

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What failed.
        source: std::io::Error,
    },
    /// The file is not an MCAP file, or is empty.
    #[error("{path}: not an MCAP file ({reason})")]
    NotMcap {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The MCAP library refused something.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded or decoded.
    #[error("CDR: {0}")]
    Cdr(String),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, Error>;
