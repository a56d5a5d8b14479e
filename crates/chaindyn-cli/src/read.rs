//! Reading a chaindyn MCAP log back as numeric columns (for `chaindyn.read_log` in Python).

use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::records::{MessageHeader, Metadata, Record};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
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
    /// `Some(why)` when the file was unfinished (no summary or footer: a killed run's
    /// `.partial`) and read up to its last complete chunk.
    pub recovered: Option<String>,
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
                out.push((path.to_string(), vector.iter().map(|k| num(k).unwrap_or(f64::NAN)).collect()));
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

/// What a linear pass over a log found besides its messages.
#[derive(Clone, Debug, Default)]
pub struct Scan {
    /// Schemas by id: name, encoding, data.
    pub schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    /// Channels by id: schema id, topic, message encoding, metadata.
    pub channels: BTreeMap<u16, (u16, String, String, BTreeMap<String, String>)>,
    pub metadata: Vec<Metadata>,
    /// Messages read.
    pub messages: usize,
    /// The largest log time read (ns).
    pub last_time: Option<u64>,
    /// Why the pass stopped before the end of the data section (an unfinished file: a run
    /// that was killed, or a full disk); `None` for a complete file.
    pub truncated: Option<String>,
}

/// The records of an MCAP file front to back, chunks unpacked (as mcap's `ChunkFlattener`), with
/// two guards for a damaged file: no record may claim more than [`record_limit`] bytes (a
/// flipped length would otherwise ask for exabytes), and a chunk's CRC is checked before any of
/// its records is read (a damaged chunk is where the readable file ends, not a source of
/// garbage messages).
struct Records<'a> {
    buf: &'a [u8],
    reader: LinearReader,
}

/// The most bytes one record of a file of `len` bytes may take once decompressed: 64 times the
/// file (zstd rarely does better than 10 on a log), at least 64 MiB and at most 4 GiB.
fn record_limit(len: usize) -> usize {
    len.saturating_mul(64).clamp(64 << 20, 4 << 30)
}

impl<'a> Records<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(record_limit(bytes.len()))
            .with_prevalidate_chunk_crcs(true);
        Records { buf: bytes, reader: LinearReader::new_with_options(options) }
    }
}

impl Iterator for Records<'_> {
    type Item = mcap::McapResult<Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let len = need.min(self.buf.len());
                    self.reader.insert(len).copy_from_slice(&self.buf[..len]);
                    self.reader.notify_read(len);
                    self.buf = &self.buf[len..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => return Some(mcap::parse_record(opcode, data).map(Record::into_owned)),
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}

/// Read the records of the MCAP file `bytes` front to back, without its summary or footer,
/// calling `message` for each message (with its channel's topic and the channel's schema
/// name). Stops at the end of the data section, or at the first record that is cut off or
/// damaged (an unfinished file), keeping everything before it: every closed chunk.
pub fn scan(bytes: &[u8], path: &Path, mut message: impl FnMut(&Scan, &MessageHeader, &[u8]) -> Result<(), String>) -> Result<Scan, String> {
    let mut out = Scan::default();
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(format!("'{}' is not an MCAP file (no MCAP magic at its start)", path.display()));
    }
    let mut complete = false;
    for record in Records::new(bytes) {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                out.truncated = Some(e.to_string());
                break;
            }
        };
        match record {
            Record::Schema { header, data } => {
                out.schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                out.channels.insert(c.id, (c.schema_id, c.topic, c.message_encoding, c.metadata));
            }
            Record::Metadata(m) => out.metadata.push(m),
            Record::Message { header, data } => {
                if !out.channels.contains_key(&header.channel_id) {
                    out.truncated = Some(format!("message {} on unknown channel {}", header.sequence, header.channel_id));
                    break;
                }
                message(&out, &header, &data)?;
                out.messages += 1;
                out.last_time = Some(out.last_time.map_or(header.log_time, |t| t.max(header.log_time)));
            }
            Record::DataEnd(_) | Record::Footer(_) => {
                complete = true;
                break;
            }
            _ => {}
        }
    }
    if !complete && out.truncated.is_none() {
        out.truncated = Some("the file ends before its data end record".to_string());
    }
    Ok(out)
}

/// The bytes of the log file `path`: a regular file (a device, a FIFO or a folder is refused
/// by name before anything is read from it).
fn log_bytes(path: &Path) -> Result<Vec<u8>, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!("'{}' is {}, not a log file", path.display(), crate::kind_of(&meta.file_type())));
    }
    std::fs::read(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))
}

/// Read every message of a log into columns. Fields whose width changes between messages
/// keep their first width and skip the rest. An unfinished log (a `.partial` left by a killed
/// run) is read up to its last complete chunk, with `recovered` saying so.
pub fn read_log(path: &Path) -> Result<Log, String> {
    let bytes = log_bytes(path)?;
    let mut log = Log::default();
    let scan = scan(&bytes, path, |scan, header, data| {
        // invariant: `scan` calls back only for messages whose channel it has read.
        let (schema_id, topic, _, _) = &scan.channels[&header.channel_id];
        if let Some((name, _, _)) = scan.schemas.get(schema_id) {
            log.schemas.entry(topic.clone()).or_insert_with(|| name.clone());
        }
        let value: Value = serde_json::from_slice(data).map_err(|e| format!("'{}': message on {topic} is not JSON: {e}", path.display()))?;
        let mut fields = vec![("log_time".to_string(), vec![header.log_time as f64 * 1e-9])];
        flatten(&value, "", &mut fields);
        let cols = log.topics.entry(topic.clone()).or_default();
        for (k, v) in fields {
            let col = cols.entry(k).or_insert_with(|| Column { width: v.len(), data: Vec::new() });
            if col.width == v.len() {
                col.data.extend(v);
            }
        }
        Ok(())
    })?;
    for m in scan.metadata {
        log.metadata.insert(m.name, m.metadata);
    }
    log.recovered = scan.truncated;
    Ok(log)
}

/// What [`recover`] wrote.
#[derive(Clone, Debug)]
pub struct Recovered {
    pub messages: usize,
    /// Log time of the last message recovered (s).
    pub last_time: Option<f64>,
    /// Why the input stopped (`None`: it was a complete file, copied).
    pub truncated: Option<String>,
}

/// Write the messages of the MCAP log `input` — complete or unfinished, read as [`read_log`]
/// does — as a finished, indexed MCAP file at `out`: its schemas, channels, metadata and
/// every message that could be read.
pub fn recover(input: &Path, out: &Path) -> Result<Recovered, String> {
    let bytes = log_bytes(input)?;
    // Schemas, channels and metadata first (the data section of a chaindyn log starts with
    // them), then the messages in file order.
    let head = scan(&bytes, input, |_, _, _| Ok(()))?;
    let file = std::fs::File::create(out).map_err(|e| format!("cannot create '{}': {e}", out.display()))?;
    let err = |e: mcap::McapError| crate::log::mcap_error(out, &e);
    let mut writer = mcap::WriteOptions::new().compression_level(1).compression_threads(0).create(BufWriter::new(file)).map_err(err)?;
    let mut schema_ids = BTreeMap::new();
    for (id, (name, encoding, data)) in &head.schemas {
        schema_ids.insert(*id, writer.add_schema(name, encoding, data).map_err(err)?);
    }
    let mut channel_ids = BTreeMap::new();
    for (id, (schema_id, topic, encoding, metadata)) in &head.channels {
        // A channel without a schema (id 0) or with one missing from the file keeps none.
        let schema = schema_ids.get(schema_id).copied().unwrap_or(0);
        channel_ids.insert(*id, writer.add_channel(schema, topic, encoding, metadata).map_err(err)?);
    }
    for m in &head.metadata {
        writer.write_metadata(m).map_err(err)?;
    }
    let scanned = scan(&bytes, input, |_, header, data| {
        let channel_id = *channel_ids.get(&header.channel_id).ok_or_else(|| format!("'{}': message on unknown channel {}", input.display(), header.channel_id))?;
        let header = MessageHeader { channel_id, ..*header };
        writer.write_to_known_channel(&header, data).map_err(err)
    })?;
    writer.finish().map_err(err)?;
    writer.into_inner().flush().map_err(|e| crate::log::write_error(out, &e))?;
    Ok(Recovered { messages: scanned.messages, last_time: scanned.last_time.map(|t| t as f64 * 1e-9), truncated: scanned.truncated })
}
