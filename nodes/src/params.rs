//! Every setting of a node as a declared ROS 2 parameter with a descriptor, so `ros2 param
//! list/describe/get/dump` (or rclpy's parameter services) show the configuration the node runs
//! with, and `ros2 param set/load` change what can change while it runs.
//!
//! The parameters are the node's typed configuration after all its layers (defaults, `--config`
//! TOML, `--params-file` YAML, `-p`; [`crate::config`]), flattened to dotted names
//! (`model.camera.focal_length_mm`) exactly as `-p` and the YAML files spell them, so the three
//! views agree by construction. The descriptor of each comes from the configuration type's JSON
//! schema (the `schema` feature of `sextant-core`/`sextant-pipeline`): its doc comment is the
//! description, an enum's variants are the allowed values (`additional_constraints`), a
//! `minimum`/`maximum` is the range. Settings the node applies on the fly are writable; every
//! other one is **read-only** (a change needs a restart: set it with `-p` or a params file), and
//! a set is refused with that reason. Optional settings that are unset are declared `NOT_SET`.
//!
//! Values map as TOML to ROS: boolean → bool, integer → integer, float → double, string →
//! string, arrays of one of those → the array type (an empty array takes its type from the
//! schema).

use anyhow::{bail, Result};
use ros2_client::{NodeOptions, NumericRange, ParameterDescriptor, ParameterValue};
use serde::Serialize;
use serde_json::Value as Json;
use toml::Value;

/// One declared parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Declared {
    /// Its value at start-up (`NotSet` for an unset optional setting).
    pub value: ParameterValue,
    /// Its descriptor (name, type, description, constraints, read-only).
    pub descriptor: ParameterDescriptor,
}

/// The parameters of configuration `cfg` (its schema from `T`); `writable` names the ones the
/// node applies while it runs.
pub fn declare<T: Serialize + schemars::JsonSchema>(cfg: &T, writable: &[&str]) -> Result<Vec<Declared>> {
    declare_under(cfg, "", writable)
}

/// [`declare`] with every name under `prefix` (`"dds."`).
pub fn declare_under<T: Serialize + schemars::JsonSchema>(
    cfg: &T,
    prefix: &str,
    writable: &[&str],
) -> Result<Vec<Declared>> {
    let table = toml::Table::try_from(cfg)?;
    let schema = serde_json::to_value(schemars::schema_for!(T))?;
    let mut out = Vec::new();
    walk(&table, &schema, &schema, prefix, writable, &mut out)?;
    out.sort_by(|a, b| a.descriptor.name.cmp(&b.descriptor.name));
    Ok(out)
}

/// The parameters of a loaded node configuration: its own settings and `dds.*`.
pub fn for_node<T: Serialize + schemars::JsonSchema>(
    loaded: &crate::config::Loaded<T>,
    writable: &[&str],
) -> Result<Vec<Declared>> {
    let mut out = declare(&loaded.node, writable)?;
    out.extend(declare_under(&loaded.dds, "dds.", writable)?);
    Ok(out)
}

/// Node options declaring `params` (with their descriptors).
pub fn options(params: &[Declared]) -> NodeOptions {
    params
        .iter()
        .fold(NodeOptions::new(), |o, p| o.declare_parameter_with_descriptor(p.value.clone(), p.descriptor.clone()))
}

/// The declared parameters as a table in the TOML shape of the configuration (unset optional
/// ones left out): the inverse of [`declare`], used to check that the views agree.
pub fn to_table(params: &[Declared]) -> Result<toml::Table> {
    let mut t = toml::Table::new();
    for p in params {
        let v = match &p.value {
            ParameterValue::NotSet => continue,
            ParameterValue::Boolean(b) => Value::Boolean(*b),
            ParameterValue::Integer(i) => Value::Integer(*i),
            ParameterValue::Double(d) => Value::Float(*d),
            ParameterValue::String(s) => Value::String(s.clone()),
            ParameterValue::BooleanArray(a) => Value::Array(a.iter().map(|b| Value::Boolean(*b)).collect()),
            ParameterValue::IntegerArray(a) => Value::Array(a.iter().map(|i| Value::Integer(*i)).collect()),
            ParameterValue::DoubleArray(a) => Value::Array(a.iter().map(|d| Value::Float(*d)).collect()),
            ParameterValue::StringArray(a) => Value::Array(a.iter().map(|s| Value::String(s.clone())).collect()),
            ParameterValue::ByteArray(a) => Value::Array(a.iter().map(|b| Value::Integer(i64::from(*b))).collect()),
        };
        crate::config::set_dotted(&mut t, &p.descriptor.name, v)?;
    }
    Ok(t)
}

/// `$ref` resolved against the root's `$defs`.
fn resolve<'a>(root: &'a Json, node: &'a Json) -> &'a Json {
    let mut n = node;
    for _ in 0..16 {
        match n.get("$ref").and_then(Json::as_str) {
            Some(r) => match r.strip_prefix("#/$defs/").and_then(|name| root.get("$defs")?.get(name)) {
                Some(target) => n = target,
                None => return n,
            },
            None => return n,
        }
    }
    n
}

/// The sub-schemas `node` is a choice or combination of (itself first).
fn alternatives<'a>(root: &'a Json, node: &'a Json) -> Vec<&'a Json> {
    let node = resolve(root, node);
    let mut out = vec![node];
    for key in ["oneOf", "anyOf", "allOf"] {
        if let Some(Json::Array(items)) = node.get(key) {
            for item in items {
                out.extend(alternatives(root, item));
            }
        }
    }
    out
}

/// The schema of property `key` of an object schema `node`, preferring the variant of a tagged
/// enum whose tag (`kind`, `model`) matches `table`'s.
fn property<'a>(root: &'a Json, node: &'a Json, key: &str, table: &toml::Table) -> Option<&'a Json> {
    let alts = alternatives(root, node);
    let tag_matches = |alt: &Json| {
        let Some(props) = alt.get("properties").and_then(Json::as_object) else { return false };
        props.iter().all(|(k, p)| match (p.get("const"), table.get(k)) {
            (Some(Json::String(c)), Some(Value::String(v))) => c == v,
            (Some(Json::String(_)), _) => false,
            _ => true,
        })
    };
    alts.iter().filter(|a| tag_matches(a)).chain(alts.iter()).find_map(|a| a.get("properties").and_then(|p| p.get(key)))
}

/// Properties of an object schema (the tag-matching variant's for a tagged enum).
fn properties<'a>(root: &'a Json, node: &'a Json, table: &toml::Table) -> Vec<(&'a str, &'a Json)> {
    let mut out: Vec<(&str, &Json)> = Vec::new();
    for alt in alternatives(root, node) {
        if let Some(props) = alt.get("properties").and_then(Json::as_object) {
            let tagged_elsewhere = props.iter().any(|(k, p)| {
                matches!((p.get("const"), table.get(k)), (Some(Json::String(c)), Some(Value::String(v))) if c != v)
            });
            if tagged_elsewhere {
                continue;
            }
            for (k, p) in props {
                if !out.iter().any(|(o, _)| o == k) {
                    out.push((k, p));
                }
            }
        }
    }
    out
}

fn description(root: &Json, prop: &Json) -> String {
    let text = prop
        .get("description")
        .or_else(|| resolve(root, prop).get("description"))
        .and_then(Json::as_str)
        .unwrap_or("")
        .trim();
    // One paragraph per line is the doc comment's wrapping; a descriptor reads as one line.
    text.split("\n\n").map(|p| p.split_whitespace().collect::<Vec<_>>().join(" ")).collect::<Vec<_>>().join("\n")
}

/// Allowed values of an enum schema, if it is one.
fn allowed(root: &Json, prop: &Json) -> Vec<String> {
    let mut out = Vec::new();
    for alt in alternatives(root, prop) {
        if let Some(Json::Array(vals)) = alt.get("enum") {
            out.extend(vals.iter().filter_map(|v| v.as_str().map(str::to_string)));
        }
        if let Some(Json::String(c)) = alt.get("const") {
            out.push(c.clone());
        }
    }
    out.dedup();
    out
}

fn range(root: &Json, prop: &Json, value: &ParameterValue) -> NumericRange {
    let s = alternatives(root, prop);
    let get = |k: &str| s.iter().find_map(|a| a.get(k).and_then(Json::as_f64));
    let (lo, hi) = (get("minimum").or(get("exclusiveMinimum")), get("maximum").or(get("exclusiveMaximum")));
    if lo.is_none() && hi.is_none() {
        return NumericRange::NotSpecified;
    }
    match value {
        ParameterValue::Integer(_) => NumericRange::IntegerRange {
            from_value: lo.map_or(i64::MIN, |v| v.ceil() as i64),
            to_value: hi.map_or(i64::MAX, |v| v.floor() as i64),
            step: 0,
        },
        ParameterValue::Double(_) => NumericRange::FloatingPointRange {
            from_value: lo.unwrap_or(f64::MIN),
            to_value: hi.unwrap_or(f64::MAX),
            step: 0.0,
        },
        _ => NumericRange::NotSpecified,
    }
}

fn item_type(root: &Json, prop: &Json) -> Option<String> {
    alternatives(root, prop).iter().find_map(|a| {
        let items = resolve(root, a.get("items")?);
        match items.get("type")? {
            Json::String(t) => Some(t.clone()),
            Json::Array(ts) => ts.iter().filter_map(Json::as_str).find(|t| *t != "null").map(str::to_string),
            _ => None,
        }
    })
}

fn param_value(name: &str, v: &Value, root: &Json, prop: &Json) -> Result<ParameterValue> {
    Ok(match v {
        Value::Boolean(b) => ParameterValue::Boolean(*b),
        Value::Integer(i) => ParameterValue::Integer(*i),
        Value::Float(f) => ParameterValue::Double(*f),
        Value::String(s) => ParameterValue::String(s.clone()),
        Value::Datetime(d) => ParameterValue::String(d.to_string()),
        Value::Array(a) if a.is_empty() => match item_type(root, prop).as_deref() {
            Some("number") => ParameterValue::DoubleArray(Vec::new()),
            Some("integer") => ParameterValue::IntegerArray(Vec::new()),
            Some("boolean") => ParameterValue::BooleanArray(Vec::new()),
            _ => ParameterValue::StringArray(Vec::new()),
        },
        Value::Array(a) => {
            if let Some(b) = a.iter().map(Value::as_bool).collect::<Option<Vec<_>>>() {
                ParameterValue::BooleanArray(b)
            } else if let Some(i) = a.iter().map(Value::as_integer).collect::<Option<Vec<_>>>() {
                if item_type(root, prop).as_deref() == Some("number") {
                    ParameterValue::DoubleArray(i.iter().map(|&x| x as f64).collect())
                } else {
                    ParameterValue::IntegerArray(i)
                }
            } else if let Some(f) =
                a.iter().map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64))).collect::<Option<Vec<_>>>()
            {
                ParameterValue::DoubleArray(f)
            } else if let Some(s) = a.iter().map(|x| x.as_str().map(str::to_string)).collect::<Option<Vec<_>>>() {
                ParameterValue::StringArray(s)
            } else {
                bail!("setting '{name}' is an array of mixed or nested values, which a ROS 2 parameter cannot hold")
            }
        }
        Value::Table(_) => bail!("setting '{name}' is a table, not a value"),
    })
}

/// The values a tagged enum's tag `key` takes across the variants of `node` (`kind`: `slew`,
/// `inertial_hold`, ...); empty when `key` is not a tag.
fn tag_values(root: &Json, node: &Json, key: &str) -> Vec<String> {
    let mut out: Vec<String> = alternatives(root, node)
        .iter()
        .filter_map(|a| a.get("properties")?.get(key)?.get("const")?.as_str().map(str::to_string))
        .collect();
    out.dedup();
    out
}

fn descriptor(
    name: &str,
    value: &ParameterValue,
    root: &Json,
    prop: &Json,
    choices: Vec<String>,
    writable: &[&str],
) -> ParameterDescriptor {
    let mut text = description(root, prop);
    if text.is_empty() && choices.len() > 1 {
        // A tagged table's tag: it names the variant, whose own fields follow it.
        let table = name.rsplit_once('.').map_or("the configuration", |(t, _)| t);
        text =
            format!("Which variant `{table}` is; a change replaces the table's other fields with the new variant's.");
    }
    let mut d = ParameterDescriptor::new(name, value, &text);
    let values = if choices.len() > 1 { choices } else { allowed(root, prop) };
    let mut constraints = Vec::new();
    if !values.is_empty() {
        constraints.push(format!("one of: {}", values.join(", ")));
    }
    d.read_only = !writable.contains(&name);
    if d.read_only {
        constraints.push("read-only while the node runs (set it with -p or a params file, then restart)".into());
    } else {
        constraints.push("changeable at run time".into());
    }
    d.additional_constraints = constraints.join("; ");
    d.range = range(root, prop, value);
    d
}

fn walk(
    table: &toml::Table,
    root: &Json,
    node: &Json,
    prefix: &str,
    writable: &[&str],
    out: &mut Vec<Declared>,
) -> Result<()> {
    let empty = Json::Object(Default::default());
    for (k, v) in table {
        let name = format!("{prefix}{k}");
        let prop = property(root, node, k, table).unwrap_or(&empty);
        match v {
            Value::Table(t) => walk(t, root, prop, &format!("{name}."), writable, out)?,
            v => {
                let value = param_value(&name, v, root, prop)?;
                let mut descriptor = descriptor(&name, &value, root, prop, tag_values(root, node, k), writable);
                if descriptor.description.is_empty() {
                    // The field of an enum variant (`sampling = { sub_grid = 10 }`): the variant's doc.
                    descriptor.description = alternatives(root, node)
                        .iter()
                        .find(|a| a.get("properties").and_then(|p| p.get(k.as_str())).is_some())
                        .map(|a| description(root, a))
                        .unwrap_or_default();
                }
                out.push(Declared { value, descriptor });
            }
        }
    }
    // Optional settings left unset: declared NOT_SET, so they are listed and described.
    for (k, prop) in properties(root, node, table) {
        if table.contains_key(k) {
            continue;
        }
        let is_object = alternatives(root, prop)
            .iter()
            .any(|a| a.get("properties").is_some() || a.get("type").and_then(Json::as_str) == Some("object"));
        if !is_object {
            let name = format!("{prefix}{k}");
            let descriptor = descriptor(&name, &ParameterValue::NotSet, root, prop, Vec::new(), writable);
            out.push(Declared { value: ParameterValue::NotSet, descriptor });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    /// A mode.
    #[derive(Clone, Copy, Debug, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        /// Fast.
        Fast,
        /// Slow.
        Slow,
    }

    /// Motion.
    #[derive(Clone, Debug, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
    enum Motion {
        /// Hold.
        Hold {
            /// Where, deg.
            ra_deg: f64,
        },
        /// Slew.
        Slew {
            /// Rate of the slew, deg/s.
            rate_deg_s: f64,
        },
    }

    /// Inner.
    #[derive(Clone, Debug, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        /// Tile size, px.
        #[schemars(range(min = 8, max = 256))]
        tile_px: i64,
        /// Gains.
        gains: Vec<f64>,
        /// Names.
        names: Vec<String>,
    }

    /// Cfg.
    #[derive(Clone, Debug, Serialize, Deserialize, schemars::JsonSchema)]
    #[serde(deny_unknown_fields)]
    struct Cfg {
        /// The algorithm
        /// (wrapped doc comment).
        algorithm: String,
        /// Speed.
        mode: Mode,
        /// A file, if any.
        file: Option<String>,
        /// Quaternion (x, y, z, w).
        q_xyzw: [f64; 4],
        /// Detection.
        detection: Inner,
        /// Motion.
        motion: Motion,
    }

    fn cfg() -> Cfg {
        Cfg {
            algorithm: "gauss_fit".into(),
            mode: Mode::Slow,
            file: None,
            q_xyzw: [0.0, 0.0, 0.0, 1.0],
            detection: Inner { tile_px: 32, gains: vec![], names: vec!["a".into()] },
            motion: Motion::Slew { rate_deg_s: 0.5 },
        }
    }

    fn find<'a>(ps: &'a [Declared], name: &str) -> &'a Declared {
        ps.iter().find(|p| p.descriptor.name == name).unwrap_or_else(|| panic!("{name} not declared"))
    }

    #[test]
    fn every_setting_is_declared_with_its_doc_type_and_constraints() {
        let ps = declare(&cfg(), &["algorithm"]).unwrap();
        let names: Vec<&str> = ps.iter().map(|p| p.descriptor.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "algorithm",
                "detection.gains",
                "detection.names",
                "detection.tile_px",
                "file",
                "mode",
                "motion.kind",
                "motion.rate_deg_s",
                "q_xyzw"
            ]
        );
        let a = find(&ps, "algorithm");
        assert_eq!(a.value, ParameterValue::String("gauss_fit".into()));
        assert_eq!(a.descriptor.description, "The algorithm (wrapped doc comment).");
        assert!(!a.descriptor.read_only);
        let m = find(&ps, "mode");
        assert!(m.descriptor.read_only);
        assert!(m.descriptor.additional_constraints.contains("one of: fast, slow"), "{:?}", m.descriptor);
        assert!(m.descriptor.additional_constraints.contains("read-only"));
        let t = find(&ps, "detection.tile_px");
        assert_eq!(t.descriptor.description, "Tile size, px.");
        assert_eq!(t.descriptor.range, NumericRange::IntegerRange { from_value: 8, to_value: 256, step: 0 });
        assert_eq!(find(&ps, "detection.gains").value, ParameterValue::DoubleArray(vec![]));
        assert_eq!(find(&ps, "detection.names").value, ParameterValue::StringArray(vec!["a".into()]));
        assert_eq!(find(&ps, "q_xyzw").value, ParameterValue::DoubleArray(vec![0.0, 0.0, 0.0, 1.0]));
        assert_eq!(find(&ps, "file").value, ParameterValue::NotSet);
        assert_eq!(find(&ps, "file").descriptor.description, "A file, if any.");
        // The tagged table: the slew's field, described, and the tag with its choices.
        assert_eq!(find(&ps, "motion.rate_deg_s").descriptor.description, "Rate of the slew, deg/s.");
        assert!(find(&ps, "motion.kind").descriptor.additional_constraints.contains("hold, slew"));
        assert!(ps.iter().all(|p| p.descriptor.name != "motion.ra_deg"), "the other variant's field is not declared");
    }

    #[test]
    fn the_parameter_view_is_the_configuration() {
        let c = cfg();
        let ps = declare(&c, &[]).unwrap();
        let back: Cfg = to_table(&ps).unwrap().try_into().unwrap();
        assert_eq!(toml::to_string(&back).unwrap(), toml::to_string(&c).unwrap());
    }
}

#[cfg(test)]
mod node_configs {
    use super::*;

    /// Every setting of every node has a description (a field without a doc comment fails here).
    #[test]
    fn every_node_setting_is_described() {
        let mut undescribed = Vec::new();
        let mut check = |ps: Vec<Declared>| {
            for p in ps {
                if p.descriptor.description.trim().is_empty() {
                    undescribed.push(p.descriptor.name);
                }
            }
        };
        check(declare(&sextant_pipeline::centroider::CentroiderConfig::default(), &[]).unwrap());
        check(declare(&sextant_pipeline::estimator::EstimatorConfig::default(), &[]).unwrap());
        check(declare(&sextant_pipeline::sky_simulator::SkySimulatorConfig::default(), &[]).unwrap());
        check(declare(&sextant_pipeline::evaluator::EvaluatorConfig::default(), &[]).unwrap());
        check(declare(&crate::recorder::RecorderConfig::default(), &[]).unwrap());
        check(declare_under(&crate::config::DdsConfig::default(), "dds.", &[]).unwrap());
        assert!(undescribed.is_empty(), "settings without a description: {undescribed:?}");
    }
}
