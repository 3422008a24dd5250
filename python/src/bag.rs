//! `sextant.read_bag(path)`: a ROS 2 MCAP bag as an iterator of decoded messages, in file
//! order, read by a background thread a few messages ahead (constant memory whatever the bag's
//! length). Images come as numpy arrays; every other known type as nested dicts (field names as
//! in the `.msg`); unknown types as their raw CDR bytes.

use numpy::ndarray::Array2;
use numpy::IntoPyArray;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use serde_json::Value;
use sextant_bag::{cdr, read_bag as core_read_bag, BagMessage, Flow, ReadReport};
use sextant_msgs::sensor_msgs::{CompressedImage, Image};
use sextant_msgs::RosMessage;
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Mutex;

/// Messages read ahead of the Python side.
const READ_AHEAD: usize = 8;

enum Payload {
    Image(Image),
    Compressed(CompressedImage),
    Json(Value),
    Raw(Vec<u8>),
    Undecodable(String),
}

struct Item {
    topic: String,
    schema: String,
    log_time_ns: u64,
    payload: Payload,
}

/// `Some(json)` for the types Sextant knows (its own and the standard ones it uses).
fn decode_json(schema: &str, data: &[u8]) -> Option<Result<Value, String>> {
    use sextant_msgs::{diagnostic_msgs as d, geometry_msgs as g, nav_msgs as n, rosgraph_msgs as r, sensor_msgs as s};
    use sextant_msgs::{sextant as x, tf2_msgs as t};
    fn j<T: RosMessage>(data: &[u8]) -> Result<Value, String> {
        cdr::decode::<T>(data)
            .map_err(|e| e.to_string())
            .and_then(|m| serde_json::to_value(m).map_err(|e| e.to_string()))
    }
    let is = |m: String| schema == m || schema == m.replace("/msg/", "/");
    macro_rules! known {
        ($($ty:ty),*) => {
            $(if is(<$ty as RosMessage>::ros_name()) { return Some(j::<$ty>(data)); })*
        };
    }
    known!(
        s::CameraInfo,
        s::Imu,
        g::QuaternionStamped,
        g::PoseStamped,
        g::PoseWithCovarianceStamped,
        r::Clock,
        t::TFMessage,
        d::DiagnosticArray,
        n::Odometry,
        x::SkyTruth,
        x::StarObservations,
        x::AttitudeSolution,
        x::AttitudeError,
        x::CentroidError
    );
    None
}

fn decode(m: BagMessage) -> Item {
    let is = |name: String| m.schema_name == name || m.schema_name == name.replace("/msg/", "/");
    let payload = if is(<Image as RosMessage>::ros_name()) {
        cdr::decode::<Image>(&m.data).map_or_else(|e| Payload::Undecodable(e.to_string()), Payload::Image)
    } else if is(<CompressedImage as RosMessage>::ros_name()) {
        cdr::decode::<CompressedImage>(&m.data)
            .map_or_else(|e| Payload::Undecodable(e.to_string()), Payload::Compressed)
    } else {
        match decode_json(&m.schema_name, &m.data) {
            Some(Ok(v)) => Payload::Json(v),
            Some(Err(e)) => Payload::Undecodable(e),
            None => Payload::Raw(m.data),
        }
    };
    Item { topic: m.topic, schema: m.schema_name, log_time_ns: m.log_time_ns, payload }
}

fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for e in a {
                l.append(json_to_py(py, e)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, e) in o {
                d.set_item(k, json_to_py(py, e)?)?;
            }
            d.into_any()
        }
    })
}

fn header_dict<'py>(py: Python<'py>, h: &sextant_msgs::std_msgs::Header) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let stamp = PyDict::new(py);
    stamp.set_item("sec", h.stamp.sec)?;
    stamp.set_item("nanosec", h.stamp.nanosec)?;
    d.set_item("stamp", stamp)?;
    d.set_item("frame_id", &h.frame_id)?;
    Ok(d)
}

/// The image's pixels as an array: `mono16` / `16UC1` as uint16 (height × width), `mono8` /
/// `8UC1` as uint8; anything else stays bytes (`data`).
fn image_dict<'py>(py: Python<'py>, img: Image) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("header", header_dict(py, &img.header)?)?;
    d.set_item("height", img.height)?;
    d.set_item("width", img.width)?;
    d.set_item("encoding", &img.encoding)?;
    d.set_item("is_bigendian", img.is_bigendian)?;
    d.set_item("step", img.step)?;
    let (h, w) = (img.height as usize, img.width as usize);
    let sixteen = matches!(img.encoding.as_str(), "mono16" | "16UC1");
    let eight = matches!(img.encoding.as_str(), "mono8" | "8UC1");
    if sixteen && img.step as usize == 2 * w && img.data.len() == 2 * w * h {
        let px: Vec<u16> = img
            .data
            .chunks_exact(2)
            .map(|c| {
                if img.is_bigendian != 0 {
                    u16::from_be_bytes([c[0], c[1]])
                } else {
                    u16::from_le_bytes([c[0], c[1]])
                }
            })
            .collect();
        let a = Array2::from_shape_vec((h, w), px).map_err(|e| PyValueError::new_err(e.to_string()))?;
        d.set_item("image", a.into_pyarray(py))?;
    } else if eight && img.step as usize == w && img.data.len() == w * h {
        let a = Array2::from_shape_vec((h, w), img.data).map_err(|e| PyValueError::new_err(e.to_string()))?;
        d.set_item("image", a.into_pyarray(py))?;
    } else {
        d.set_item("data", PyBytes::new(py, &img.data))?;
    }
    Ok(d)
}

/// An iterator over a bag's messages (`read_bag`).
#[pyclass(module = "sextant", unsendable)]
pub struct BagMessages {
    rx: Option<Mutex<Receiver<Item>>>,
    done: Option<std::thread::JoinHandle<Result<ReadReport, String>>>,
    report: Option<ReadReport>,
    error: Option<String>,
}

#[pymethods]
impl BagMessages {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    /// The next message: a dict with `topic`, `type` (`package/msg/Name`), `log_time_ns` and
    /// `message` (decoded), or `raw` (CDR bytes of a type Sextant does not know), or `error` (a
    /// message of a known type that did not decode).
    fn __next__<'py>(&mut self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(rx) = &self.rx else { return Ok(None) };
        let item = py.allow_threads(|| rx.lock().ok().and_then(|r| r.recv().ok()));
        let Some(item) = item else {
            self.rx = None;
            if let Some(h) = self.done.take() {
                match h.join() {
                    Ok(Ok(report)) => self.report = Some(report),
                    Ok(Err(e)) => self.error = Some(e),
                    Err(_) => self.error = Some("the bag reader thread panicked".into()),
                }
            }
            if let Some(e) = &self.error {
                return Err(PyValueError::new_err(e.clone()));
            }
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("topic", &item.topic)?;
        d.set_item("type", &item.schema)?;
        d.set_item("log_time_ns", item.log_time_ns)?;
        match item.payload {
            Payload::Image(img) => d.set_item("message", image_dict(py, img)?)?,
            Payload::Compressed(c) => {
                let m = PyDict::new(py);
                m.set_item("header", header_dict(py, &c.header)?)?;
                m.set_item("format", &c.format)?;
                m.set_item("data", PyBytes::new(py, &c.data))?;
                d.set_item("message", m)?;
            }
            Payload::Json(v) => d.set_item("message", json_to_py(py, &v)?)?,
            Payload::Raw(bytes) => d.set_item("raw", PyBytes::new(py, &bytes))?,
            Payload::Undecodable(e) => d.set_item("error", e)?,
        }
        Ok(Some(d))
    }

    /// What the reader recovered, once the iterator is exhausted (`None` before): messages,
    /// bytes recovered of the file's, whether it was cut short, damaged chunks skipped, and the
    /// problems with their offsets.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(r) = &self.report else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("messages", r.messages)?;
        d.set_item("bytes_recovered", r.bytes_recovered)?;
        d.set_item("file_bytes", r.file_bytes)?;
        d.set_item("truncated", r.truncated)?;
        d.set_item("chunks_skipped", r.chunks_skipped)?;
        d.set_item("problems", r.problems.clone())?;
        Ok(Some(d))
    }
}

/// Read a ROS 2 MCAP bag (Sextant's recorder's, or rosbag2's): an iterator of its messages in
/// file order (see `BagMessages.__next__`). A truncated or damaged file yields what it holds;
/// `report` says what was lost. Raises `ValueError` for a file that is not MCAP at all.
#[pyfunction]
pub fn read_bag(path: std::path::PathBuf) -> PyResult<BagMessages> {
    // Fail now (not at the first next()) for a missing file or one that is not MCAP.
    let mut magic = [0u8; 8];
    let ok = std::fs::File::open(&path).and_then(|mut f| std::io::Read::read_exact(&mut f, &mut magic));
    if let Err(e) = ok {
        return Err(PyValueError::new_err(format!("{}: {e}", path.display())));
    }
    if &magic != b"\x89MCAP0\r\n" {
        return Err(PyValueError::new_err(format!(
            "{}: not an MCAP file (it does not start with the MCAP magic)",
            path.display()
        )));
    }
    let (tx, rx) = sync_channel::<Item>(READ_AHEAD);
    let done = std::thread::spawn(move || {
        core_read_bag(&path, |m| if tx.send(decode(m)).is_ok() { Flow::Continue } else { Flow::Stop })
            .map_err(|e| format!("{}: {e}", path.display()))
    });
    Ok(BagMessages { rx: Some(Mutex::new(rx)), done: Some(done), report: None, error: None })
}
