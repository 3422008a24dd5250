//! Every Rust message struct against its `.msg` text, field by field: names, order, types (with
//! array sizes), and the constants. The Rust side is read off the types themselves by
//! serde-reflection, so a field added, dropped, renamed, reordered or retyped on either side fails.

use serde_reflection::{ContainerFormat, Format, Registry, Tracer, TracerConfig};
use sextant_msgs::*;

/// A `.msg` field or constant.
#[derive(Debug)]
enum Line {
    Field { ty: String, name: String },
    Constant { ty: String, name: String, value: String },
}

fn parse_msg(text: &str) -> Vec<Line> {
    let mut out = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(char::is_whitespace).expect("type and name");
        let rest = rest.trim();
        if let Some((name, value)) = rest.split_once('=') {
            out.push(Line::Constant { ty: ty.into(), name: name.trim().into(), value: value.trim().into() });
        } else {
            let name = rest.split_whitespace().next().expect("name");
            out.push(Line::Field { ty: ty.into(), name: name.into() });
        }
    }
    out
}

/// Does the `.msg` type `ty` (in package `pkg`) describe the serde `format`?
fn matches(ty: &str, format: &Format, registry: &Registry, pkg: &str) -> Result<(), String> {
    if let Some(elem) = ty.strip_suffix("[]") {
        return match (elem, format) {
            ("uint8", Format::Bytes) => Ok(()),
            ("uint8", other) => Err(format!("uint8[] must be serde_bytes, found {other:?}")),
            (_, Format::Seq(inner)) => matches(elem, inner, registry, pkg),
            (_, other) => Err(format!("{ty} must be a Vec, found {other:?}")),
        };
    }
    if let Some(open) = ty.find('[') {
        let size: usize = ty[open + 1..ty.len() - 1].parse().map_err(|_| format!("bad array type {ty}"))?;
        return match format {
            Format::TupleArray { content, size: s } if *s == size => matches(&ty[..open], content, registry, pkg),
            other => Err(format!("{ty} must be a [T; {size}], found {other:?}")),
        };
    }
    let primitive = match ty {
        "bool" => Some(Format::Bool),
        "uint8" | "byte" | "char" => Some(Format::U8),
        "int8" => Some(Format::I8),
        "uint16" => Some(Format::U16),
        "int16" => Some(Format::I16),
        "uint32" => Some(Format::U32),
        "int32" => Some(Format::I32),
        "uint64" => Some(Format::U64),
        "int64" => Some(Format::I64),
        "float32" => Some(Format::F32),
        "float64" => Some(Format::F64),
        "string" => Some(Format::Str),
        _ => None,
    };
    if let Some(p) = primitive {
        return if *format == p { Ok(()) } else { Err(format!("{ty} must be {p:?}, found {format:?}")) };
    }
    // A message type: `Name` (same package) or `pkg/Name`.
    let (_, name) = ty.rsplit_once('/').unwrap_or((pkg, ty));
    match format {
        Format::TypeName(rust) if rust == name => {
            if registry.contains_key(rust) {
                Ok(())
            } else {
                Err(format!("{rust} not traced"))
            }
        }
        other => Err(format!("{ty} must be the struct {name}, found {other:?}")),
    }
}

fn check<T: RosMessage>() -> Vec<String> {
    let mut tracer = Tracer::new(TracerConfig::default());
    tracer.trace_simple_type::<T>().expect("trace");
    let registry = tracer.registry().expect("registry");
    let ContainerFormat::Struct(fields) = &registry[T::NAME] else {
        return vec![format!("{} is not a struct", T::NAME)];
    };
    let msg: Vec<(String, String)> = parse_msg(T::DEFINITION)
        .into_iter()
        .filter_map(|l| match l {
            Line::Field { ty, name } => Some((ty, name)),
            Line::Constant { .. } => None,
        })
        .collect();
    let mut errors = Vec::new();
    if msg.len() != fields.len() {
        errors.push(format!("{}: .msg has {} fields, Rust {}", T::ros_name(), msg.len(), fields.len()));
    }
    for (i, ((ty, name), field)) in msg.iter().zip(fields).enumerate() {
        if *name != field.name {
            errors.push(format!("{} field {i}: .msg `{name}`, Rust `{}`", T::ros_name(), field.name));
        }
        if let Err(e) = matches(ty, &field.value, &registry, T::PACKAGE) {
            errors.push(format!("{}.{name}: {e}", T::ros_name()));
        }
    }
    errors
}

#[test]
fn every_struct_matches_its_msg_field_by_field() {
    let mut errors = Vec::new();
    errors.extend(check::<builtin_interfaces::Time>());
    errors.extend(check::<std_msgs::Header>());
    errors.extend(check::<sensor_msgs::Image>());
    errors.extend(check::<sensor_msgs::RegionOfInterest>());
    errors.extend(check::<sensor_msgs::CameraInfo>());
    errors.extend(check::<geometry_msgs::Vector3>());
    errors.extend(check::<geometry_msgs::Point>());
    errors.extend(check::<geometry_msgs::Quaternion>());
    errors.extend(check::<geometry_msgs::QuaternionStamped>());
    errors.extend(check::<geometry_msgs::Pose>());
    errors.extend(check::<geometry_msgs::PoseStamped>());
    errors.extend(check::<rosgraph_msgs::Clock>());
    errors.extend(check::<sensor_msgs::CompressedImage>());
    errors.extend(check::<sensor_msgs::Imu>());
    errors.extend(check::<geometry_msgs::Transform>());
    errors.extend(check::<geometry_msgs::TransformStamped>());
    errors.extend(check::<geometry_msgs::PoseWithCovariance>());
    errors.extend(check::<geometry_msgs::PoseWithCovarianceStamped>());
    errors.extend(check::<geometry_msgs::Twist>());
    errors.extend(check::<geometry_msgs::TwistWithCovariance>());
    errors.extend(check::<nav_msgs::Odometry>());
    errors.extend(check::<tf2_msgs::TFMessage>());
    errors.extend(check::<diagnostic_msgs::KeyValue>());
    errors.extend(check::<diagnostic_msgs::DiagnosticStatus>());
    errors.extend(check::<diagnostic_msgs::DiagnosticArray>());
    errors.extend(check::<sextant::TrueStar>());
    errors.extend(check::<sextant::TruePlanet>());
    errors.extend(check::<sextant::SkyTruth>());
    errors.extend(check::<sextant::StarObservation>());
    errors.extend(check::<sextant::StarObservations>());
    errors.extend(check::<sextant::AttitudeSolution>());
    errors.extend(check::<sextant::AttitudeError>());
    errors.extend(check::<sextant::CentroidError>());
    assert_eq!(all_definitions().len(), 33, "a type was added: check it here too");
    assert!(errors.is_empty(), "\n{}", errors.join("\n"));
}

#[test]
fn the_checker_catches_a_mismatch() {
    // A struct that disagrees with Header's .msg in its second field's name.
    #[derive(serde::Serialize, serde::Deserialize)]
    struct Header {
        stamp: builtin_interfaces::Time,
        frame: String,
    }
    impl RosMessage for Header {
        const PACKAGE: &'static str = "std_msgs";
        const NAME: &'static str = "Header";
        const DEFINITION: &'static str = <std_msgs::Header as RosMessage>::DEFINITION;
        fn dependencies() -> Vec<(String, &'static str)> {
            Vec::new()
        }
    }
    let errors = check::<Header>();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].contains("`frame_id`"), "{errors:?}");
}

#[test]
fn constants_match_the_rust_constants() {
    let consts = |def: &str| -> Vec<(String, String, String)> {
        parse_msg(def)
            .into_iter()
            .filter_map(|l| match l {
                Line::Constant { ty, name, value } => Some((ty, name, value)),
                Line::Field { .. } => None,
            })
            .collect()
    };
    use sextant::{AttitudeSolution as A, StarObservation as S};
    let rust_flags = [
        ("FLAG_HOT_PIXEL", S::FLAG_HOT_PIXEL),
        ("FLAG_SATURATED", S::FLAG_SATURATED),
        ("FLAG_MERGED", S::FLAG_MERGED),
        ("FLAG_EDGE", S::FLAG_EDGE),
        ("FLAG_CENTROID_FAILED", S::FLAG_CENTROID_FAILED),
        ("FLAG_FAINT", S::FLAG_FAINT),
        ("FLAG_PARTICLE", S::FLAG_PARTICLE),
    ];
    let msg = consts(S::DEFINITION);
    assert_eq!(msg.len(), rust_flags.len());
    for ((ty, name, value), (rname, rvalue)) in msg.iter().zip(rust_flags) {
        assert_eq!((ty.as_str(), name.as_str()), ("uint32", rname));
        assert_eq!(value.parse::<u32>().unwrap(), rvalue, "{name}");
    }
    let rust_modes = [
        ("MODE_NONE", A::MODE_NONE),
        ("MODE_LOST_IN_SPACE", A::MODE_LOST_IN_SPACE),
        ("MODE_TRACKING", A::MODE_TRACKING),
        ("ABERRATION_NONE", A::ABERRATION_NONE),
        ("ABERRATION_ORBIT", A::ABERRATION_ORBIT),
    ];
    let msg = consts(A::DEFINITION);
    assert_eq!(msg.len(), rust_modes.len());
    for ((ty, name, value), (rname, rvalue)) in msg.iter().zip(rust_modes) {
        assert_eq!((ty.as_str(), name.as_str()), ("uint8", rname));
        assert_eq!(value.parse::<u8>().unwrap(), rvalue, "{name}");
    }
    use diagnostic_msgs::DiagnosticStatus as D;
    let rust_levels = [("OK", D::OK), ("WARN", D::WARN), ("ERROR", D::ERROR), ("STALE", D::STALE)];
    let msg = consts(D::DEFINITION);
    assert_eq!(msg.len(), rust_levels.len());
    for ((ty, name, value), (rname, rvalue)) in msg.iter().zip(rust_levels) {
        assert_eq!((ty.as_str(), name.as_str()), ("byte", rname));
        assert_eq!(value.parse::<u8>().unwrap(), rvalue, "{name}");
    }
}

#[test]
fn schema_texts_carry_every_dependency() {
    // Every message type a definition names must appear in the schema as a `MSG:` section.
    fn referenced(def: &str, pkg: &str) -> Vec<String> {
        parse_msg(def)
            .into_iter()
            .filter_map(|l| match l {
                Line::Field { ty, .. } => {
                    let base = ty.split('[').next().unwrap_or(&ty).to_string();
                    let primitive = matches!(
                        base.as_str(),
                        "bool"
                            | "byte"
                            | "char"
                            | "int8"
                            | "uint8"
                            | "int16"
                            | "uint16"
                            | "int32"
                            | "uint32"
                            | "int64"
                            | "uint64"
                            | "float32"
                            | "float64"
                            | "string"
                    );
                    (!primitive).then(|| match base.split_once('/') {
                        Some((p, n)) => format!("{p}/msg/{n}"),
                        None => format!("{pkg}/msg/{base}"),
                    })
                }
                Line::Constant { .. } => None,
            })
            .collect()
    }
    fn closure<T: RosMessage>() {
        let schema = T::schema_text();
        let sections: Vec<(String, String)> = std::iter::once((T::ros_name(), T::DEFINITION.to_string()))
            .chain(T::dependencies().into_iter().map(|(n, d)| (n, d.to_string())))
            .collect();
        for (name, def) in &sections {
            let pkg = name.split('/').next().unwrap_or("");
            for dep in referenced(def, pkg) {
                assert!(schema.contains(&format!("MSG: {dep}\n")), "{}: {dep} missing from its schema", T::ros_name());
            }
        }
        assert!(!schema.contains(&format!("MSG: {}\n", T::ros_name())), "a type is not its own dependency");
    }
    closure::<sensor_msgs::Image>();
    closure::<sensor_msgs::CameraInfo>();
    closure::<geometry_msgs::QuaternionStamped>();
    closure::<geometry_msgs::PoseStamped>();
    closure::<rosgraph_msgs::Clock>();
    closure::<sensor_msgs::CompressedImage>();
    closure::<sensor_msgs::Imu>();
    closure::<geometry_msgs::PoseWithCovarianceStamped>();
    closure::<tf2_msgs::TFMessage>();
    closure::<diagnostic_msgs::DiagnosticArray>();
    closure::<sextant::SkyTruth>();
    closure::<sextant::StarObservations>();
    closure::<sextant::AttitudeSolution>();
    closure::<sextant::AttitudeError>();
    closure::<sextant::CentroidError>();
    let image = <sensor_msgs::Image as RosMessage>::schema_text();
    assert!(image.starts_with("# This message contains an uncompressed image\nstd_msgs/Header header\n"));
    assert!(image.contains(&format!("\n{}\nMSG: std_msgs/msg/Header\n", "=".repeat(80))));
    assert_eq!(<sensor_msgs::Image as RosMessage>::dds_type_name(), "sensor_msgs::msg::dds_::Image_");
}
