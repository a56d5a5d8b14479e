//! Reading a chaindyn MCAP log back as numeric columns (for `chaindyn.read_log` in Python).

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// One numeric field of a topic: `rows` messages of `width` numbers each, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Column {
    pub width: usize,
    pub data: Vec<f64>,
}

/// A log: per topic, per field path (e.g. `force`, `transforms.arm1/panda_link3.translation`),
/// a column; `log_time` (s) is always present. Plus the metadata records.
#[derive(Clone, Debug, Default)]
pub struct Log {
    pub topics: BTreeMap<String, BTreeMap<String, Column>>,
    pub schemas: BTreeMap<String, String>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
}

/// Flatten a JSON message into (path, numbers): `{x, y, z[, w]}` objects become vectors,
/// `{sec, nsec}` a time in seconds, arrays of numbers vectors, arrays of objects are keyed by
/// their `child_frame_id` or `id` (else their index); strings are skipped.
fn flatten(v: &Value, path: &str, out: &mut Vec<(String, Vec<f64>)>) {
    let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
    match v {
        Value::Number(n) => out.push((path.to_string(), vec![n.as_f64().unwrap_or(f64::NAN)])),
        Value::Bool(b) => out.push((path.to_string(), vec![if *b { 1.0 } else { 0.0 }])),
        Value::Object(m) => {
            let num = |k: &str| m.get(k).and_then(Value::as_f64);
            if m.len() == 2 {
                if let (Some(s), Some(ns)) = (num("sec"), num("nsec")) {
                    out.push((path.to_string(), vec![s + ns * 1e-9]));
                    return;
                }
            }
            let keys: Vec<&str> = m.keys().map(String::as_str).collect();
            let vector: &[&str] = if keys.len() == 4 { &["x", "y", "z", "w"] } else { &["x", "y", "z"] };
            if (keys.len() == 3 || keys.len() == 4) && vector.iter().all(|k| num(k).is_some()) {
                out.push((path.to_string(), vector.iter().map(|k| num(k).unwrap()).collect()));
                return;
            }
            for (k, x) in m {
                flatten(x, &join(k), out);
            }
        }
        Value::Array(a) if a.iter().all(Value::is_number) => out.push((path.to_string(), a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())),
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let key = x.get("child_frame_id").or_else(|| x.get("id")).and_then(Value::as_str).map(str::to_string).unwrap_or_else(|| i.to_string());
                flatten(x, &join(&key), out);
            }
        }
        _ => {}
    }
}

/// Read every message of a log into columns. Fields whose width changes between messages
/// keep their first width and skip the rest.
pub fn read_log(path: &Path) -> Result<Log, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    let mut log = Log::default();
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| format!("'{}' is not a valid MCAP file: {e}", path.display()))?;
    for msg in stream {
        let msg = msg.map_err(|e| format!("'{}': {e}", path.display()))?;
        let topic = msg.channel.topic.clone();
        if let Some(s) = &msg.channel.schema {
            log.schemas.entry(topic.clone()).or_insert_with(|| s.name.clone());
        }
        let value: Value = serde_json::from_slice(&msg.data).map_err(|e| format!("'{}': message on {topic} is not JSON: {e}", path.display()))?;
        let mut fields = vec![("log_time".to_string(), vec![msg.log_time as f64 * 1e-9])];
        flatten(&value, "", &mut fields);
        let cols = log.topics.entry(topic).or_default();
        for (k, v) in fields {
            let col = cols.entry(k).or_insert_with(|| Column { width: v.len(), data: Vec::new() });
            if col.width == v.len() {
                col.data.extend(v);
            }
        }
    }
    if let Ok(Some(summary)) = mcap::Summary::read(&bytes) {
        for index in &summary.metadata_indexes {
            if let Ok(m) = mcap::read::metadata(&bytes, index) {
                log.metadata.insert(m.name, m.metadata);
            }
        }
    }
    Ok(log)
}
