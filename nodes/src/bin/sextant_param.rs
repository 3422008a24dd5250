//! `sextant_param`: get, set and list a node's parameters through the standard ROS 2 parameter
//! services (what `ros2 param` does), for users without a ROS 2 install.
//!
//! ```text
//! sextant_param /centroider set algorithm iwcog
//! sextant_param /centroider get algorithm
//! sextant_param /centroider list
//! sextant_param /centroider describe detection.detect_k_sigma
//! ```
//! Exit status 0 when the service answered and accepted, 1 when it refused (the reason is
//! printed), 2 for usage errors, 3 when no answer came within `--timeout` seconds (default 10).

use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest, GetParametersResponse,
    ListParametersRequest, ListParametersResponse, SetParametersRequest, SetParametersResponse,
};
use ros2_client::service::Client;
use ros2_client::{
    Context, ContextOptions, Message, Name, Node, NodeName, NodeOptions, Parameter, ParameterValue, ServiceMapping,
    ServiceTypeName,
};
use sextant_nodes::runtime::{domain_id, init_logging};
use std::process::ExitCode;
use std::time::Duration;

fn usage() -> ExitCode {
    eprintln!("usage: sextant_param NODE (get NAME | set NAME VALUE | list | describe NAME) [--timeout S]");
    ExitCode::from(2)
}

/// A value as `ros2 param set` reads it: YAML scalar types.
fn parse_value(text: &str) -> ParameterValue {
    match text {
        "true" | "True" => ParameterValue::Boolean(true),
        "false" | "False" => ParameterValue::Boolean(false),
        t => t
            .parse::<i64>()
            .map(ParameterValue::Integer)
            .or_else(|_| t.parse::<f64>().map(ParameterValue::Double))
            .unwrap_or_else(|_| ParameterValue::String(t.to_string())),
    }
}

fn client<Req: Message + Clone + 'static, Resp: Message + 'static>(
    node: &mut Node,
    target: &str,
    service: &str,
    ty: &str,
) -> anyhow::Result<Client<Req, Resp>> {
    let qos = ros2_client::QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 1 });
    let name = Name::new(target, service).map_err(|e| anyhow::anyhow!("node name '{target}': {e:?}"))?;
    Ok(node.create_client::<Req, Resp>(
        ServiceMapping::Enhanced,
        &name,
        &ServiceTypeName::new("rcl_interfaces", ty),
        qos.clone(),
        qos,
    )?)
}

/// How long to wait for an answer before sending the request again.
const RESEND_AFTER: Duration = Duration::from_secs(1);

async fn call<Req: Message + Clone + 'static, Resp: Message + 'static>(
    node: &Node,
    c: &Client<Req, Resp>,
    req: Req,
    timeout: Duration,
) -> anyhow::Result<Option<Resp>> {
    let go = async {
        c.wait_for_service(node).await;
        // The server's reader can be discovered a moment before it is ready, and its reply writer
        // can match this client's reader after the reply went out (volatile: the reply is lost).
        // So the request is sent again each second until an answer comes; get, set and list are
        // idempotent.
        smol::Timer::after(Duration::from_millis(100)).await;
        loop {
            let id =
                c.async_send_request(req.clone()).await.map_err(|e| anyhow::anyhow!("sending the request: {e}"))?;
            let answer = smol::future::or(async { Some(c.async_receive_response(id).await) }, async {
                smol::Timer::after(RESEND_AFTER).await;
                None
            })
            .await;
            if let Some(resp) = answer {
                let resp = resp.map_err(|e| anyhow::anyhow!("receiving the response: {e:?}"))?;
                return Ok::<_, anyhow::Error>(Some(resp));
            }
            log::debug!("no answer within {RESEND_AFTER:?}: sending the request again");
        }
    };
    smol::future::or(go, async {
        smol::Timer::after(timeout).await;
        Ok(None)
    })
    .await
}

fn main() -> ExitCode {
    init_logging(Some("warn"));
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut timeout = Duration::from_secs(10);
    if let Some(i) = args.iter().position(|a| a == "--timeout") {
        match args.get(i + 1).and_then(|s| s.parse::<f64>().ok()).filter(|t| t.is_finite() && *t > 0.0) {
            Some(t) => timeout = Duration::from_secs_f64(t),
            None => return usage(),
        }
        args.drain(i..i + 2);
    }
    if args.len() < 2 {
        return usage();
    }
    let target = if args[0].starts_with('/') { args[0].clone() } else { format!("/{}", args[0]) };
    // The service lives at /ns/node/<service>: split the node's name into namespace and base.
    let (ns, base) =
        target.rsplit_once('/').map(|(n, b)| (if n.is_empty() { "/" } else { n }, b)).unwrap_or(("/", &target));
    let service_ns = if ns == "/" { format!("/{base}") } else { format!("{ns}/{base}") };
    let run = || -> anyhow::Result<ExitCode> {
        if std::env::var_os("ROS_DISTRO").is_none() {
            std::env::set_var("ROS_DISTRO", "jazzy");
        }
        let ctx = Context::with_options(ContextOptions::new().domain_id(domain_id()?))?;
        let mut node = ctx.new_node(
            NodeName::new("/", &format!("sextant_param_{}", std::process::id()))
                .map_err(|e| anyhow::anyhow!("{e:?}"))?,
            NodeOptions::new(),
        )?;
        let spinner = node.spinner()?;
        std::thread::spawn(move || smol::block_on(spinner.spin()));
        let timed_out = || {
            eprintln!(
                "no answer from {target} within {} s (is it running, on this ROS_DOMAIN_ID?)",
                timeout.as_secs_f64()
            );
            Ok(ExitCode::from(3))
        };
        match (args[1].as_str(), &args[2..]) {
            ("set", [name, value]) => {
                let c = client::<SetParametersRequest, SetParametersResponse>(
                    &mut node,
                    &service_ns,
                    "set_parameters",
                    "SetParameters",
                )?;
                let req = SetParametersRequest {
                    parameter: vec![Parameter { name: name.clone(), value: parse_value(value) }.into()],
                };
                let Some(resp) = smol::block_on(call(&node, &c, req, timeout))? else { return timed_out() };
                let ok = resp.results.iter().all(|r| r.successful);
                for r in &resp.results {
                    if r.successful {
                        println!("Set parameter successful");
                    } else {
                        println!("Setting parameter failed: {}", r.reason);
                    }
                }
                Ok(if ok { ExitCode::SUCCESS } else { ExitCode::FAILURE })
            }
            ("get", [name]) => {
                let c = client::<GetParametersRequest, GetParametersResponse>(
                    &mut node,
                    &service_ns,
                    "get_parameters",
                    "GetParameters",
                )?;
                let Some(resp) =
                    smol::block_on(call(&node, &c, GetParametersRequest { names: vec![name.clone()] }, timeout))?
                else {
                    return timed_out();
                };
                match resp.values.into_iter().next().map(ParameterValue::from) {
                    Some(ParameterValue::NotSet) | None => {
                        println!("Parameter not set.");
                        Ok(ExitCode::FAILURE)
                    }
                    Some(ParameterValue::String(s)) => {
                        println!("String value is: {s}");
                        Ok(ExitCode::SUCCESS)
                    }
                    Some(v) => {
                        println!("{v:?}");
                        Ok(ExitCode::SUCCESS)
                    }
                }
            }
            ("describe", [name]) => {
                let c = client::<DescribeParametersRequest, DescribeParametersResponse>(
                    &mut node,
                    &service_ns,
                    "describe_parameters",
                    "DescribeParameters",
                )?;
                let req = DescribeParametersRequest { names: vec![name.clone()] };
                let Some(resp) = smol::block_on(call(&node, &c, req, timeout))? else { return timed_out() };
                let Some(d) = resp.values.into_iter().next() else {
                    println!("No descriptor.");
                    return Ok(ExitCode::FAILURE);
                };
                // The layout of `ros2 param describe`.
                const TYPES: [&str; 10] = [
                    "not set",
                    "boolean",
                    "integer",
                    "double",
                    "string",
                    "byte array",
                    "boolean array",
                    "integer array",
                    "double array",
                    "string array",
                ];
                println!("Parameter name: {}", d.name);
                println!("  Type: {}", TYPES.get(usize::from(d.r#type)).copied().unwrap_or("unknown"));
                println!("  Description: {}", d.description);
                println!("  Constraints:");
                if d.read_only {
                    println!("    Read only: true");
                }
                for r in &d.integer_range {
                    println!("    Min value: {}\n    Max value: {}", r.from_value, r.to_value);
                }
                for r in &d.floating_point_range {
                    println!("    Min value: {}\n    Max value: {}", r.from_value, r.to_value);
                }
                if !d.additional_constraints.is_empty() {
                    println!("    {}", d.additional_constraints);
                }
                Ok(if d.r#type == 0 && d.description == "unknown parameter" {
                    ExitCode::FAILURE
                } else {
                    ExitCode::SUCCESS
                })
            }
            ("list", []) => {
                let c = client::<ListParametersRequest, ListParametersResponse>(
                    &mut node,
                    &service_ns,
                    "list_parameters",
                    "ListParameters",
                )?;
                let req = ListParametersRequest { prefixes: vec![], depth: 0 };
                let Some(resp) = smol::block_on(call(&node, &c, req, timeout))? else { return timed_out() };
                for n in resp.result.names {
                    println!("  {n}");
                }
                Ok(ExitCode::SUCCESS)
            }
            _ => Ok(usage()),
        }
    };
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("sextant_param: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
