//! ROS 2 name resolution for topics: namespaces, relative names and remapping.
//!
//! A relative name (`star_tracker/image`) resolves against the node's namespace (`/alg/iwcog` gives
//! `/alg/iwcog/star_tracker/image`); an absolute one (`/clock`) stays; `~/x` is private to the node
//! (`/ns/node/x`). A remap `from:=to` applies when `from`, resolved the same way, equals the
//! resolved topic name; the result is `to`, resolved.

use anyhow::{bail, Result};

/// A node's identity and remapping rules.
#[derive(Clone, Debug, PartialEq)]
pub struct Names {
    /// Absolute namespace, `/` for the root.
    pub namespace: String,
    /// Node name.
    pub node: String,
    /// `(from, to)` remaps that apply to this node.
    pub remaps: Vec<(String, String)>,
}

fn valid_token(t: &str) -> bool {
    !t.is_empty()
        && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !t.starts_with(|c: char| c.is_ascii_digit())
}

impl Names {
    /// Validate and normalise (`ns` gains a leading `/`, loses a trailing one).
    pub fn new(namespace: &str, node: &str, remaps: Vec<(String, String)>) -> Result<Names> {
        let ns = format!("/{}", namespace.trim_matches('/'));
        if ns != "/" && !ns[1..].split('/').all(valid_token) {
            bail!("namespace '{namespace}' is not a valid ROS 2 namespace (tokens of letters, digits and '_')");
        }
        if !valid_token(node) {
            bail!("node name '{node}' is not a valid ROS 2 node name");
        }
        Ok(Names { namespace: ns, node: node.to_string(), remaps })
    }

    /// Fully qualified node name, `/ns/node`.
    pub fn fully_qualified(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.node)
        } else {
            format!("{}/{}", self.namespace, self.node)
        }
    }

    fn expand(&self, name: &str) -> String {
        if name.starts_with('/') {
            name.to_string()
        } else if let Some(rest) = name.strip_prefix("~/") {
            format!("{}/{rest}", self.fully_qualified())
        } else if self.namespace == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.namespace)
        }
    }

    /// The absolute topic name `name` resolves to, after remapping.
    pub fn resolve(&self, name: &str) -> Result<String> {
        let abs = self.expand(name);
        let out =
            self.remaps.iter().find(|(from, _)| self.expand(from) == abs).map(|(_, to)| self.expand(to)).unwrap_or(abs);
        if out.len() < 2 || !out[1..].split('/').all(valid_token) {
            bail!("topic name '{out}' (from '{name}') is not a valid ROS 2 name");
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolves_like_ros2() {
        let n = Names::new(
            "alg/iwcog/",
            "centroider",
            vec![("star_tracker/image".into(), "/star_tracker/image".into()), ("/clock".into(), "sim_clock".into())],
        )
        .unwrap();
        assert_eq!(n.namespace, "/alg/iwcog");
        assert_eq!(n.fully_qualified(), "/alg/iwcog/centroider");
        assert_eq!(n.resolve("star_tracker/image").unwrap(), "/star_tracker/image");
        assert_eq!(n.resolve("star_tracker/stars").unwrap(), "/alg/iwcog/star_tracker/stars");
        assert_eq!(n.resolve("~/debug").unwrap(), "/alg/iwcog/centroider/debug");
        assert_eq!(n.resolve("/clock").unwrap(), "/alg/iwcog/sim_clock");
        let root = Names::new("/", "sky_simulator", vec![]).unwrap();
        assert_eq!(root.resolve("star_tracker/image").unwrap(), "/star_tracker/image");
        assert_eq!(root.fully_qualified(), "/sky_simulator");
        assert!(Names::new("/a b", "n", vec![]).is_err());
        assert!(Names::new("/", "9lives", vec![]).is_err());
        assert!(root.resolve("bad//name").is_err());
    }
}
