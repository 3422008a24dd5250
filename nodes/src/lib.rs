//! # sextant-nodes
//!
//! Sextant's ROS 2 nodes on ros2-client + rustdds: the DDS side only. The node logic (plain
//! structs, messages in, messages out) lives in `sextant-pipeline`; here are the runtime that
//! wires it to DDS ([`runtime`]: node, spinner, shutdown, signals), the graph's one table of
//! topics, types and QoS ([`graph`]), ROS 2 name resolution ([`names`]), the command line of
//! every node ([`args`]) and its layered configuration ([`config`]), and the two DDS tools
//! behind `sextant record` and `sextant play` ([`recorder`], [`player`]).
//!
//! Every binary in `src/bin/` is a thin `main` over a `sextant-pipeline` struct: parse the
//! arguments, load the typed configuration, start the node, take topics from [`graph`], loop.
//! `rerun_bridge` needs the `rerun` feature (it pulls in the Rerun SDK). The graph and its
//! parameters: `docs/nodes.md`.

pub mod args;
pub mod config;
pub mod diagnostics;
pub mod graph;
pub mod names;
pub mod params;
pub mod player;
pub mod recorder;
pub mod runtime;
