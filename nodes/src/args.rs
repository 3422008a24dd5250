//! Command-line arguments of every node: the node's own options, then the standard ROS 2 ones.
//!
//! ```text
//! NODE [--config FILE.toml] [--print-config] [--help]
//!      [--ros-args [-r FROM:=TO]... [-p NAME:=VALUE]... [--params-file FILE.yaml]... [--log-level LEVEL] [--]]
//! ```
//!
//! * `-r __ns:=/ns`, `-r __node:=name` set the namespace and node name; `-r from:=to` remaps a
//!   topic (relative names resolve against the namespace, as in ROS 2); `-r node:from:=to` applies
//!   to the named node only.
//! * `-p name:=value` sets a configuration key (dotted for nested tables: `-p detection.tile_px:=64`);
//!   values are YAML scalars, as for `ros2 run`.
//! * `--params-file` is a ROS 2 parameters YAML (`/node_name: ros__parameters: {...}`, `/**` for every
//!   node); keys map onto the same configuration.

use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Parsed arguments.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeArgs {
    /// `--config FILE.toml`.
    pub config: Option<PathBuf>,
    /// `--print-config`: print the effective configuration as TOML and exit.
    pub print_config: bool,
    /// `--help`.
    pub help: bool,
    /// The `--ros-args` part.
    pub ros: RosArgs,
}

/// The standard ROS 2 arguments.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __ns:=...`.
    pub namespace: Option<String>,
    /// `-r __node:=...`.
    pub node_name: Option<String>,
    /// `-r [node:]from:=to`: `(node, from, to)`.
    pub remaps: Vec<(Option<String>, String, String)>,
    /// `-p name:=value`, in order.
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL`.
    pub log_level: Option<String>,
}

fn split_assignment<'a>(flag: &str, s: &'a str) -> Result<(&'a str, &'a str)> {
    match s.split_once(":=") {
        Some((a, b)) if !a.is_empty() && !b.is_empty() => Ok((a, b)),
        _ => bail!("{flag} expects NAME:=VALUE, got '{s}'"),
    }
}

impl NodeArgs {
    /// Parse `args` (without the program name).
    pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<NodeArgs> {
        let mut out = NodeArgs::default();
        let mut it = args.into_iter();
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            let mut value = |flag: &str| it.next().with_context(|| format!("{flag} needs a value"));
            if in_ros {
                match arg.as_str() {
                    "--" => in_ros = false,
                    "--ros-args" => {}
                    "-r" | "--remap" => {
                        let v = value(&arg)?;
                        let (from, to) = split_assignment(&arg, &v)?;
                        match from {
                            "__ns" => out.ros.namespace = Some(to.to_string()),
                            "__node" | "__name" => out.ros.node_name = Some(to.to_string()),
                            _ => {
                                let (node, from) = match from.split_once(':') {
                                    Some((n, f)) => (Some(n.to_string()), f.to_string()),
                                    None => (None, from.to_string()),
                                };
                                out.ros.remaps.push((node, from, to.to_string()));
                            }
                        }
                    }
                    "-p" | "--param" => {
                        let v = value(&arg)?;
                        let (name, val) = split_assignment(&arg, &v)?;
                        out.ros.params.push((name.to_string(), val.to_string()));
                    }
                    "--params-file" => out.ros.params_files.push(PathBuf::from(value(&arg)?)),
                    "--log-level" => out.ros.log_level = Some(value(&arg)?),
                    "-e" | "--enclave" => {
                        value(&arg)?;
                        log::warn!("--enclave is ignored (no DDS security in Sextant's nodes)");
                    }
                    other => bail!(
                        "unknown ROS argument '{other}' (supported: -r FROM:=TO, -p NAME:=VALUE, --params-file FILE, --log-level LEVEL)"
                    ),
                }
            } else {
                match arg.as_str() {
                    "--ros-args" => in_ros = true,
                    "--config" => out.config = Some(PathBuf::from(value(&arg)?)),
                    "--print-config" => out.print_config = true,
                    "-h" | "--help" => out.help = true,
                    other => bail!("unknown argument '{other}' (supported: --config FILE.toml, --print-config, --help, --ros-args ...)"),
                }
            }
        }
        Ok(out)
    }

    /// The usage text of node `name`.
    pub fn usage(name: &str, about: &str) -> String {
        format!(
            "{name}: {about}\n\n\
             usage: {name} [--config FILE.toml] [--print-config] [--help]\n\
             \x20      [--ros-args [-r __ns:=/NS] [-r __node:=NAME] [-r FROM:=TO]... [-p KEY:=VALUE]...\n\
             \x20                  [--params-file FILE.yaml]... [--log-level LEVEL]]\n\n\
             Configuration: defaults, then --config, then --params-file, then -p (dotted keys for nested\n\
             tables). `{name} --print-config` prints the result. Environment: ROS_DOMAIN_ID (0-232),\n\
             RUST_LOG (overrides --log-level). Documentation: docs/nodes.md.\n"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<NodeArgs> {
        NodeArgs::parse(s.split_whitespace().map(String::from))
    }

    #[test]
    fn parses_the_standard_ros_arguments() {
        let a = parse(
            "--config c.toml --ros-args -r __ns:=/alg/iwcog -r __node:=c2 -r star_tracker/image:=/star_tracker/image \
             -r other:a:=b -p algorithm:=iwcog -p detection.tile_px:=64 --params-file p.yaml --log-level debug",
        )
        .unwrap();
        assert_eq!(a.config, Some(PathBuf::from("c.toml")));
        assert_eq!(a.ros.namespace.as_deref(), Some("/alg/iwcog"));
        assert_eq!(a.ros.node_name.as_deref(), Some("c2"));
        assert_eq!(
            a.ros.remaps,
            vec![
                (None, "star_tracker/image".to_string(), "/star_tracker/image".to_string()),
                (Some("other".to_string()), "a".to_string(), "b".to_string())
            ]
        );
        assert_eq!(a.ros.params, vec![("algorithm".into(), "iwcog".into()), ("detection.tile_px".into(), "64".into())]);
        assert_eq!(a.ros.params_files, vec![PathBuf::from("p.yaml")]);
        assert_eq!(a.ros.log_level.as_deref(), Some("debug"));
    }

    #[test]
    fn bad_arguments_say_what_is_wrong() {
        assert!(parse("--frobnicate").unwrap_err().to_string().contains("unknown argument '--frobnicate'"));
        assert!(parse("--ros-args -p algorithm").unwrap_err().to_string().contains("NAME:=VALUE"));
        assert!(parse("--ros-args -r").unwrap_err().to_string().contains("needs a value"));
        assert!(parse("--ros-args --bogus").unwrap_err().to_string().contains("unknown ROS argument"));
        // `--` ends the ROS arguments.
        assert!(parse("--ros-args -p a:=1 -- --print-config").unwrap().print_config);
    }
}
