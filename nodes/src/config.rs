//! Typed node configuration from layers: the config type's defaults, `--config FILE.toml`, ROS 2
//! `--params-file` YAML, then `-p key:=value`. Each layer is merged into a TOML table (nested tables
//! merge key by key), and the result is deserialised into the node's config type, whose
//! `deny_unknown_fields` turns a typo into an error naming the key.
//!
//! Tagged tables (serde's internally tagged enums: a string `kind`, as `scenario`, or `model`, as
//! `camera.distortion`) are variants, not bags of keys: a layer that changes the tag starts the
//! table anew, so `-p scenario.kind:=inertial_hold` over the default slew does not drag the slew's
//! `rate_deg_s` along. Within one layer the tag is applied first, so `-p scenario.ra_deg:=10
//! -p scenario.kind:=inertial_hold` keeps the right ascension whatever the order.

use crate::args::NodeArgs;
use anyhow::{bail, Context, Result};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use toml::{Table, Value};

/// The keys that name the variant of a tagged table (when their value is a string).
const TAG_KEYS: [&str; 2] = ["kind", "model"];

/// Whether setting `key` to `value` in `table` changes the table's variant.
fn changes_variant(table: &Table, key: &str, value: &Value) -> bool {
    TAG_KEYS.contains(&key)
        && matches!((table.get(key), value), (Some(Value::String(old)), Value::String(new)) if old != new)
}

/// Deep-merge `over` into `base` (a changed tag replaces the table, see the module docs).
pub fn merge(base: &mut Table, over: Table) {
    if over.iter().any(|(k, v)| changes_variant(base, k, v)) {
        base.clear();
    }
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Set `dotted.key` to `value` in `table`, creating intermediate tables.
pub fn set_dotted(table: &mut Table, key: &str, value: Value) -> Result<()> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().filter(|s| !s.is_empty()).with_context(|| format!("empty parameter name '{key}'"))?;
    let mut t = table;
    for p in parts {
        let entry = t.entry(p.to_string()).or_insert_with(|| Value::Table(Table::new()));
        t = match entry {
            Value::Table(t) => t,
            _ => bail!("parameter '{key}': '{p}' is not a table"),
        };
    }
    if changes_variant(t, last, &value) {
        t.clear();
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// A YAML value as TOML (ROS parameter values are YAML).
pub fn yaml_to_toml(v: serde_yaml::Value) -> Result<Value> {
    use serde_yaml::Value as Y;
    Ok(match v {
        Y::Null => bail!("null is not a parameter value"),
        Y::Bool(b) => Value::Boolean(b),
        Y::Number(n) => match n.as_i64() {
            Some(i) => Value::Integer(i),
            None => Value::Float(n.as_f64().context("number out of range")?),
        },
        Y::String(s) => Value::String(s),
        Y::Sequence(s) => Value::Array(s.into_iter().map(yaml_to_toml).collect::<Result<_>>()?),
        Y::Mapping(m) => {
            let mut t = Table::new();
            for (k, v) in m {
                let k = match k {
                    Y::String(s) => s,
                    other => bail!("parameter key {other:?} is not a string"),
                };
                t.insert(k, yaml_to_toml(v)?);
            }
            Value::Table(t)
        }
        Y::Tagged(t) => yaml_to_toml(t.value)?,
    })
}

/// One `-p` value: a YAML scalar or list.
pub fn parse_param_value(text: &str) -> Result<Value> {
    let y: serde_yaml::Value = serde_yaml::from_str(text).with_context(|| format!("parameter value '{text}'"))?;
    yaml_to_toml(y)
}

/// The `ros__parameters` of a ROS 2 parameters file that apply to node `fq_name` (`/ns/name`):
/// sections `/**`, `**`, the fully qualified name, and the bare name, merged in that order.
pub fn params_file_table(text: &str, fq_name: &str) -> Result<Table> {
    let doc: serde_yaml::Value = serde_yaml::from_str(text).context("parsing YAML")?;
    let serde_yaml::Value::Mapping(map) = doc else { bail!("a parameters file is a mapping of node names") };
    let base = fq_name.rsplit('/').next().unwrap_or(fq_name);
    let mut out = Table::new();
    for wanted in ["/**", "**", fq_name, fq_name.trim_start_matches('/'), base] {
        for (k, v) in &map {
            if k.as_str() != Some(wanted) {
                continue;
            }
            let params =
                v.get("ros__parameters").with_context(|| format!("section '{wanted}' has no ros__parameters"))?;
            match yaml_to_toml(params.clone())? {
                Value::Table(t) => merge(&mut out, t),
                _ => bail!("'{wanted}: ros__parameters' is not a mapping"),
            }
        }
    }
    Ok(out)
}

/// DDS settings every node has beside its own configuration, under `dds.` (`-p
/// dds.send_rate_mb_s:=0`, a `[dds]` table in `--config`, `dds:` in a params file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DdsConfig {
    /// Pace every writer of the node to this rate, MB/s (10^6 bytes), with bursts of
    /// `send_burst_kib`: large samples (2 MiB images) then reach readers with default socket
    /// buffers (a stock ROS 2 subscriber: 208 KiB on Linux) instead of overflowing them. 0 sends
    /// at full speed. docs/nodes.md ("Images that arrive") has the measurements behind the
    /// default and what it costs in latency.
    #[schemars(range(min = 0.0))]
    pub send_rate_mb_s: f64,
    /// Largest burst sent back to back, KiB (a 208 KiB receive buffer holds about half its size
    /// of datagrams: the kernel counts its bookkeeping against it).
    #[schemars(range(min = 0.0))]
    pub send_burst_kib: f64,
    /// Pace also while every matched reader is a rustdds one (Sextant's own nodes, which ask
    /// for 8 MiB socket buffers and take a frame in one burst). Default false: a Sextant-only
    /// graph sends at full speed, and pacing starts when a reader of another DDS implementation
    /// (Fast DDS, Cyclone DDS: a stock ROS 2 subscriber) matches.
    pub pace_rustdds_readers: bool,
}

impl Default for DdsConfig {
    fn default() -> Self {
        DdsConfig {
            send_rate_mb_s: DEFAULT_SEND_RATE_MB_S,
            send_burst_kib: DEFAULT_SEND_BURST_KIB,
            pace_rustdds_readers: false,
        }
    }
}

/// Default pacing rate (see [`DdsConfig::send_rate_mb_s`]).
pub const DEFAULT_SEND_RATE_MB_S: f64 = 200.0;
/// Default pacing burst (see [`DdsConfig::send_burst_kib`]).
pub const DEFAULT_SEND_BURST_KIB: f64 = 96.0;

impl DdsConfig {
    /// Reject unusable settings.
    pub fn validate(&self) -> Result<()> {
        if !(self.send_rate_mb_s.is_finite() && self.send_rate_mb_s >= 0.0) {
            bail!("dds.send_rate_mb_s = {} must be finite and >= 0", self.send_rate_mb_s);
        }
        if !(self.send_burst_kib.is_finite() && self.send_burst_kib >= 0.0) {
            bail!("dds.send_burst_kib = {} must be finite and >= 0", self.send_burst_kib);
        }
        Ok(())
    }
}

/// A node's configuration and its DDS settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded<T> {
    /// The node's own configuration.
    pub node: T,
    /// The DDS settings (`dds.*`).
    pub dds: DdsConfig,
}

impl<T: Serialize> Loaded<T> {
    /// The effective configuration as TOML (`--print-config`): the node's, then `[dds]`.
    pub fn to_toml(&self) -> Result<String> {
        let mut t = Table::try_from(&self.node)?;
        t.insert("dds".into(), Value::Table(Table::try_from(&self.dds)?));
        Ok(toml::to_string_pretty(&t)?)
    }
}

/// Build the configuration of node `fq_name` from `args`, with its DDS settings.
pub fn load_node<T: Serialize + DeserializeOwned + Default>(args: &NodeArgs, fq_name: &str) -> Result<Loaded<T>> {
    let mut table =
        layered(Table::try_from(T::default()).context("serialising the default configuration")?, args, fq_name)?;
    let dds = match table.remove("dds") {
        None => DdsConfig::default(),
        Some(Value::Table(t)) => {
            let mut base = Table::try_from(DdsConfig::default())?;
            merge(&mut base, t);
            DdsConfig::deserialize(Value::Table(base)).map_err(|e| anyhow::anyhow!("configuration: dds: {e}"))?
        }
        Some(other) => bail!("configuration: dds must be a table, not {other}"),
    };
    dds.validate()?;
    let node = T::deserialize(Value::Table(table)).map_err(|e| anyhow::anyhow!("configuration: {e}"))?;
    Ok(Loaded { node, dds })
}

/// Build the configuration of node `fq_name` from `args`.
pub fn load<T: Serialize + DeserializeOwned + Default>(args: &NodeArgs, fq_name: &str) -> Result<T> {
    let table =
        layered(Table::try_from(T::default()).context("serialising the default configuration")?, args, fq_name)?;
    T::deserialize(Value::Table(table)).map_err(|e| anyhow::anyhow!("configuration: {e}"))
}

/// `table` (the defaults) with the layers of `args` merged in.
fn layered(mut table: Table, args: &NodeArgs, fq_name: &str) -> Result<Table> {
    if let Some(path) = &args.config {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading config {}", path.display()))?;
        let file: Table = toml::from_str(&text).with_context(|| format!("parsing config {}", path.display()))?;
        merge(&mut table, file);
    }
    for path in &args.ros.params_files {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading params file {}", path.display()))?;
        let t = params_file_table(&text, fq_name).with_context(|| format!("params file {}", path.display()))?;
        // `use_sim_time` is a ROS-wide parameter that Sextant's nodes do not need (they use stamps).
        let mut t = t;
        t.remove("use_sim_time");
        merge(&mut table, t);
    }
    // Tags first, so that a variant change does not drop the fields set beside it.
    let mut params: Vec<&(String, String)> = args.ros.params.iter().collect();
    params.sort_by_key(|(k, _)| !TAG_KEYS.contains(&k.rsplit('.').next().unwrap_or(k)));
    for (k, v) in params {
        if k == "use_sim_time" {
            continue;
        }
        set_dotted(&mut table, k, parse_param_value(v)?)?;
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        tile_px: i64,
        k: f64,
    }
    impl Default for Inner {
        fn default() -> Self {
            Inner { tile_px: 32, k: 5.0 }
        }
    }
    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Cfg {
        algorithm: String,
        rate_hz: f64,
        detection: Inner,
    }
    impl Default for Cfg {
        fn default() -> Self {
            Cfg { algorithm: "gauss_fit".into(), rate_hz: 10.0, detection: Inner::default() }
        }
    }

    #[test]
    fn layers_apply_in_order_and_typos_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let toml_path = dir.path().join("c.toml");
        std::fs::write(&toml_path, "rate_hz = 30.0\n[detection]\nk = 4.0\n").unwrap();
        let yaml_path = dir.path().join("p.yaml");
        std::fs::write(
            &yaml_path,
            "/**:\n  ros__parameters:\n    use_sim_time: true\n    algorithm: cog\n/alg/centroider:\n  ros__parameters:\n    algorithm: iwc\n    detection:\n      tile_px: 64\nother:\n  ros__parameters:\n    rate_hz: 1.0\n",
        )
        .unwrap();
        let args = NodeArgs::parse(
            [
                "--config",
                toml_path.to_str().unwrap(),
                "--ros-args",
                "--params-file",
                yaml_path.to_str().unwrap(),
                "-p",
                "detection.k:=3.5",
            ]
            .map(String::from),
        )
        .unwrap();
        let cfg: Cfg = load(&args, "/alg/centroider").unwrap();
        assert_eq!(cfg, Cfg { algorithm: "iwc".into(), rate_hz: 30.0, detection: Inner { tile_px: 64, k: 3.5 } });

        let args = NodeArgs::parse(["--ros-args", "-p", "detection.tile:=3"].map(String::from)).unwrap();
        let err = load::<Cfg>(&args, "/c").unwrap_err().to_string();
        assert!(err.contains("unknown field `tile`"), "{err}");
        let args = NodeArgs::parse(["--ros-args", "-p", "rate_hz:=fast"].map(String::from)).unwrap();
        assert!(load::<Cfg>(&args, "/c").is_err());
        let args = NodeArgs::parse(["--config", "/nonexistent.toml"].map(String::from)).unwrap();
        assert!(load::<Cfg>(&args, "/c").unwrap_err().to_string().contains("/nonexistent.toml"));
    }

    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
    enum Motion {
        Hold {
            #[serde(default)]
            ra_deg: f64,
        },
        Slew {
            ra_deg: f64,
            rate_deg_s: f64,
        },
    }
    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct WithScenario {
        scenario: Motion,
        rate_hz: f64,
    }
    impl Default for WithScenario {
        fn default() -> Self {
            WithScenario { scenario: Motion::Slew { ra_deg: 83.8, rate_deg_s: 0.1 }, rate_hz: 10.0 }
        }
    }

    /// The documented `-p scenario.kind:=inertial_hold` over a default slew (the bug of issue
    /// 13): the variant changes, the slew's other fields go; fields set beside the tag stay in
    /// either order; TOML and YAML layers behave the same; the same tag keeps merging.
    #[test]
    fn a_changed_tag_replaces_the_variant() {
        let load_with = |argv: &[&str]| -> Result<WithScenario> {
            load(&NodeArgs::parse(argv.iter().map(|s| s.to_string())).unwrap(), "/sky_simulator")
        };
        let hold = load_with(&["--ros-args", "-p", "scenario.kind:=hold"]).unwrap();
        assert_eq!(hold.scenario, Motion::Hold { ra_deg: 0.0 });
        for argv in [
            ["--ros-args", "-p", "scenario.ra_deg:=10.0", "-p", "scenario.kind:=hold"],
            ["--ros-args", "-p", "scenario.kind:=hold", "-p", "scenario.ra_deg:=10.0"],
        ] {
            assert_eq!(load_with(&argv).unwrap().scenario, Motion::Hold { ra_deg: 10.0 }, "{argv:?}");
        }
        let same = load_with(&["--ros-args", "-p", "scenario.kind:=slew", "-p", "scenario.rate_deg_s:=0.5"]).unwrap();
        assert_eq!(same.scenario, Motion::Slew { ra_deg: 83.8, rate_deg_s: 0.5 });
        let dir = tempfile::tempdir().unwrap();
        let toml_path = dir.path().join("c.toml");
        std::fs::write(&toml_path, "[scenario]\nkind = \"hold\"\nra_deg = 5.0\n").unwrap();
        let from_toml = load_with(&["--config", toml_path.to_str().unwrap()]).unwrap();
        assert_eq!(from_toml.scenario, Motion::Hold { ra_deg: 5.0 });
        let yaml_path = dir.path().join("p.yaml");
        std::fs::write(&yaml_path, "/**:\n  ros__parameters:\n    scenario:\n      kind: hold\n").unwrap();
        let from_yaml = load_with(&["--ros-args", "--params-file", yaml_path.to_str().unwrap()]).unwrap();
        assert_eq!(from_yaml.scenario, Motion::Hold { ra_deg: 0.0 });
        // A typo is still an error naming the key.
        let e = load_with(&["--ros-args", "-p", "scenario.kind:=hold", "-p", "scenario.rate:=1.0"]).unwrap_err();
        assert!(e.to_string().contains("unknown field `rate`"), "{e}");
    }

    #[test]
    fn integer_parameters_fill_float_fields() {
        // `-p rate_hz:=30` is an integer in YAML; TOML deserialisation into f64 must accept it.
        let args = NodeArgs::parse(["--ros-args", "-p", "rate_hz:=30"].map(String::from)).unwrap();
        let cfg: Cfg = load(&args, "/c").unwrap();
        assert_eq!(cfg.rate_hz, 30.0);
    }
}
