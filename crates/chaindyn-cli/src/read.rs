//! Reading a chaindyn MCAP log back as columns of numbers and of strings (for `chaindyn.read_log` in Python).

use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::records::{MessageHeader, Metadata, Record};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

/// One numeric field of a topic: `rows` messages of `width` numbers each, row-major.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Column {
    pub width: usize,
    pub data: Vec<f64>,
}

/// One text field of a topic (a string, or a list of strings, per message): `rows` messages of
/// `width` strings each, row-major, kept as one buffer and the end of each string in it (8
/// bytes per string besides its text, as a number takes 8).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TextColumn {
    pub width: usize,
    /// The strings, one after the other.
    pub text: String,
    /// The end of each string in `text` (in bytes; it starts at the end of the one before).
    pub ends: Vec<usize>,
}

impl TextColumn {
    /// How many strings it holds (rows × width).
    pub fn len(&self) -> usize {
        self.ends.len()
    }

    /// Whether it holds no string.
    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }

    /// String `i` (row-major), `None` past the end.
    pub fn get(&self, i: usize) -> Option<&str> {
        let end = *self.ends.get(i)?;
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        self.text.get(start..end)
    }

    /// The strings in order (row-major).
    pub fn iter(&self) -> impl Iterator<Item = &str> + '_ {
        (0..self.len()).filter_map(|i| self.get(i))
    }

    fn push(&mut self, s: &str) {
        self.text.push_str(s);
        self.ends.push(self.text.len());
    }
}

/// A log: per topic, per field path (e.g. `force`, `transforms.arm1/panda_link3.translation`),
/// a numeric column, and per topic, per field path (e.g. `name`, `frame_id`,
/// `transforms.arm1/tool.child_frame_id`), a text column; `log_time` (s) is always present
/// among the numeric ones. A field path is in one of the two maps only. Plus the metadata
/// records.
#[derive(Clone, Debug, Default)]
pub struct Log {
    pub topics: BTreeMap<String, BTreeMap<String, Column>>,
    pub text: BTreeMap<String, BTreeMap<String, TextColumn>>,
    pub schemas: BTreeMap<String, String>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// `Some(why)` when the file was unfinished (no summary or footer: a killed run's
    /// `.partial`) or damaged, and read up to its last complete, undamaged chunk.
    pub recovered: Option<String>,
}

/// The values of one field in one message.
enum Values<'a> {
    Numbers(Vec<f64>),
    Strings(Vec<&'a str>),
}

/// Flatten a JSON message into (path, values): `{x, y, z[, w]}` objects become vectors,
/// `{sec, nsec}` a time in seconds, arrays of numbers vectors, arrays of strings lists of
/// strings, other arrays of objects are keyed by their `child_frame_id` or `id` (else their
/// index); strings are strings, booleans 0 or 1, nulls skipped.
fn flatten<'a>(v: &'a Value, path: &str, out: &mut Vec<(String, Values<'a>)>) {
    let join = |k: &str| if path.is_empty() { k.to_string() } else { format!("{path}.{k}") };
    match v {
        Value::Number(n) => out.push((path.to_string(), Values::Numbers(vec![n.as_f64().unwrap_or(f64::NAN)]))),
        Value::Bool(b) => out.push((path.to_string(), Values::Numbers(vec![if *b { 1.0 } else { 0.0 }]))),
        Value::String(s) => out.push((path.to_string(), Values::Strings(vec![s.as_str()]))),
        Value::Object(m) => {
            let num = |k: &str| m.get(k).and_then(Value::as_f64);
            if m.len() == 2 {
                if let (Some(s), Some(ns)) = (num("sec"), num("nsec")) {
                    out.push((path.to_string(), Values::Numbers(vec![s + ns * 1e-9])));
                    return;
                }
            }
            let keys: Vec<&str> = m.keys().map(String::as_str).collect();
            let vector: &[&str] = if keys.len() == 4 { &["x", "y", "z", "w"] } else { &["x", "y", "z"] };
            if (keys.len() == 3 || keys.len() == 4) && vector.iter().all(|k| num(k).is_some()) {
                out.push((path.to_string(), Values::Numbers(vector.iter().map(|k| num(k).unwrap_or(f64::NAN)).collect())));
                return;
            }
            for (k, x) in m {
                flatten(x, &join(k), out);
            }
        }
        Value::Array(a) if a.iter().all(Value::is_number) => out.push((path.to_string(), Values::Numbers(a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect()))),
        Value::Array(a) if a.iter().all(Value::is_string) => out.push((path.to_string(), Values::Strings(a.iter().filter_map(Value::as_str).collect()))),
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                let key = x.get("child_frame_id").or_else(|| x.get("id")).and_then(Value::as_str).map(str::to_string).unwrap_or_else(|| i.to_string());
                flatten(x, &join(&key), out);
            }
        }
        Value::Null => {}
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
    /// Why the pass stopped before the end of a complete file: an unfinished file (a run that
    /// was killed, or a full disk) or a damaged one; `None` for a complete file, whose summary
    /// and footer agree with the data read.
    pub truncated: Option<String>,
}

/// The most bytes one chunk may hold once decompressed (and the most one record may claim).
/// chaindyn's writers close a chunk every 0.25 s of simulated time and, within that, once it
/// holds more than 1 MiB (the MCAP writer's default chunk size), so a real chunk is at most
/// 1 MiB plus one message: the largest measured is 1,056,528 bytes (the default lift logged at
/// 1 kHz, chunks closed by size). The largest other record is the metadata, with the scenario text
/// (at most [`crate::limits::MAX_SCENARIO_BYTES`], 16 MiB).
pub const MAX_CHUNK_BYTES: u64 = 32 << 20;

/// Decompressed bytes a log may hold per byte of file, past [`MIN_BUDGET_BYTES`]: the reading
/// budget of a file. chaindyn's logs decompress by 5.6 to 6.3 in all (the default lift logged
/// at 100 Hz to 10 kHz; 7 at most for their chunks alone); a compression bomb (chunks of
/// repeated bytes) by thousands.
pub const BUDGET_PER_FILE_BYTE: u64 = 64;

/// The decompressed bytes any log may hold whatever its size (a short log's first chunks).
pub const MIN_BUDGET_BYTES: u64 = 16 << 20;

/// The decompressed bytes the chunks of a file of `len` bytes may hold together:
/// [`MIN_BUDGET_BYTES`] + [`BUDGET_PER_FILE_BYTE`] × `len`. A chunk past it is where the
/// readable file ends (checked from its header, before anything is decompressed or allocated).
pub fn decompressed_budget(len: u64) -> u64 {
    len.saturating_mul(BUDGET_PER_FILE_BYTE).saturating_add(MIN_BUDGET_BYTES)
}

/// Bytes handed to the MCAP reader at a time.
const FEED_BYTES: usize = 64 << 10;

/// Why a pass stopped early: the file is damaged or unfinished from here on (its readable
/// part is kept), or reading it failed (an error).
enum Stop {
    Damaged(String),
    Failed(String),
}

/// The file, read front to back, with a few bytes of look-ahead for checking a record's header
/// before the MCAP reader sees it.
struct Source {
    file: BufReader<File>,
    /// Read from the file, not yet handed over.
    ahead: Vec<u8>,
    /// Bytes handed over.
    pos: u64,
    /// The file's length when opened (a file still growing is read up to it).
    len: u64,
    path: PathBuf,
}

impl Source {
    fn fail(&self, e: std::io::Error) -> Stop {
        Stop::Failed(format!("cannot read '{}': {e}", self.path.display()))
    }

    /// Read into `dst` from the file, up to its length when opened; 0 only at its end.
    fn read_file(&mut self, dst: &mut [u8]) -> Result<usize, Stop> {
        let room = self.len.saturating_sub(self.pos + self.ahead.len() as u64);
        let want = dst.len().min(usize::try_from(room).unwrap_or(usize::MAX));
        let mut got = 0;
        while got < want {
            match self.file.read(&mut dst[got..want]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.fail(e)),
            }
        }
        Ok(got)
    }

    /// The next `n` bytes (fewer at the end of the file), without handing them over.
    fn peek(&mut self, n: usize) -> Result<&[u8], Stop> {
        while self.ahead.len() < n {
            let mut buf = [0u8; 256];
            let want = (n - self.ahead.len()).min(buf.len());
            let got = self.read_file(&mut buf[..want])?;
            if got == 0 {
                break;
            }
            self.ahead.extend_from_slice(&buf[..got]);
        }
        Ok(&self.ahead[..n.min(self.ahead.len())])
    }

    /// Hand over as many bytes as `dst` holds (fewer at the end of the file).
    fn take(&mut self, dst: &mut [u8]) -> Result<usize, Stop> {
        let from_ahead = self.ahead.len().min(dst.len());
        dst[..from_ahead].copy_from_slice(&self.ahead[..from_ahead]);
        self.ahead.drain(..from_ahead);
        self.pos += from_ahead as u64;
        let got = self.read_file(&mut dst[from_ahead..])?;
        self.pos += got as u64;
        Ok(from_ahead + got)
    }
}

/// Where a record was read: a record of the file itself (its first byte and its end), or a
/// record inside the chunk that starts at `chunk`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Place {
    File { start: u64, end: u64 },
    Chunk { chunk: u64 },
}

fn op_name(opcode: u8) -> &'static str {
    use mcap::records::op;
    match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}

/// The little-endian integer at `at` in `b` (0 past its end).
fn le_u64(b: &[u8], at: usize) -> u64 {
    b.get(at..at + 8).and_then(|s| s.try_into().ok()).map_or(0, u64::from_le_bytes)
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4).and_then(|s| s.try_into().ok()).map_or(0, u32::from_le_bytes)
}

/// A field of a record, for [`check_shape`].
#[derive(Clone, Copy)]
enum Field {
    Fixed(usize),
    /// A u32 length and that many bytes (a string, a schema's data).
    Str,
    /// A u64 length and that many bytes (an attachment's data).
    Bytes64,
    /// A u32 length in bytes and pairs of strings within it.
    StrMap,
    /// A u32 length in bytes and entries of this size within it.
    Entries(usize),
    /// The rest of the record.
    Rest,
}

/// Whether every length inside the body of a record with `opcode` fits in the body: mcap's
/// parser reserves a string's claimed length before reading it, so a damaged length inside a
/// record would otherwise allocate up to 4 GiB.
fn check_shape(opcode: u8, body: &[u8]) -> Result<(), String> {
    use mcap::records::op;
    use Field::*;
    let shape: &[Field] = match opcode {
        op::HEADER => &[Str, Str],
        op::FOOTER => &[Fixed(20)],
        op::SCHEMA => &[Fixed(2), Str, Str, Str],
        op::CHANNEL => &[Fixed(4), Str, Str, StrMap],
        op::MESSAGE => &[Fixed(22), Rest],
        op::MESSAGE_INDEX => &[Fixed(2), Entries(16)],
        op::CHUNK_INDEX => &[Fixed(32), Entries(10), Fixed(8), Str, Fixed(16)],
        op::ATTACHMENT => &[Fixed(16), Str, Str, Bytes64, Fixed(4)],
        op::ATTACHMENT_INDEX => &[Fixed(40), Str, Str],
        op::STATISTICS => &[Fixed(42), Entries(10)],
        op::METADATA => &[Str, StrMap],
        op::METADATA_INDEX => &[Fixed(16), Str],
        op::SUMMARY_OFFSET => &[Fixed(17)],
        op::DATA_END => &[Fixed(4)],
        _ => &[Rest],
    };
    // The end of a length-prefixed field at `at` (prefix of `n` bytes) within `end`.
    let sized = |at: usize, n: usize, end: usize| -> Result<usize, String> {
        let len = if n == 4 { le_u32(body, at) as u64 } else { le_u64(body, at) };
        let start = at.checked_add(n).filter(|s| *s <= end).ok_or_else(|| format!("a length field at byte {at} of the record is cut off"))?;
        match usize::try_from(len).ok().and_then(|l| start.checked_add(l)).filter(|e| *e <= end) {
            Some(e) => Ok(e),
            None => Err(format!("a field at byte {at} of the record claims {len} bytes, and the record has {} after it", end - start)),
        }
    };
    let mut at: usize = 0;
    for field in shape {
        at = match *field {
            Fixed(n) => at.checked_add(n).filter(|e| *e <= body.len()).ok_or_else(|| format!("the record's {} bytes are too few for its fields", body.len()))?,
            Str => sized(at, 4, body.len())?,
            Bytes64 => sized(at, 8, body.len())?,
            StrMap => {
                let end = sized(at, 4, body.len())?;
                let mut i = at + 4;
                while i < end {
                    i = sized(i, 4, end)?;
                }
                end
            }
            Entries(size) => {
                let end = sized(at, 4, body.len())?;
                if (end - at - 4) % size != 0 {
                    return Err(format!("a list at byte {at} of the record is not whole entries of {size} bytes"));
                }
                end
            }
            Rest => body.len(),
        };
    }
    Ok(())
}

/// The records of an MCAP file front to back, chunks unpacked (mcap's sans-io `LinearReader`
/// fed from the file in pieces), with guards for a damaged file checked on each record's
/// header before the reader sees it: a known opcode, a length within the file and within
/// [`MAX_CHUNK_BYTES`]; for a chunk, sizes that add up, a CRC, and a decompressed size within
/// [`MAX_CHUNK_BYTES`] and the file's [`decompressed_budget`]. A chunk's CRC is checked before
/// any of its records is read (a damaged chunk is where the readable file ends, not a source
/// of garbage messages); the data section's and the summary's CRCs are checked at their ends.
struct Records {
    src: Source,
    reader: LinearReader,
    /// The record being read: its opcode, first byte and end.
    opcode: u8,
    start: u64,
    end: u64,
    /// Decompressed bytes the chunks still to come may hold.
    budget: u64,
    /// Every chunk met: its first byte and length.
    chunks: Vec<(u64, u64)>,
}

impl Records {
    fn open(path: &Path) -> Result<Self, String> {
        let meta = std::fs::metadata(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
        if !meta.is_file() {
            return Err(format!("'{}' is {}, not a log file", path.display(), crate::files::kind_of(&meta.file_type())));
        }
        let file = File::open(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
        let mut src = Source { file: BufReader::with_capacity(FEED_BYTES, file), ahead: Vec::new(), pos: 0, len: meta.len(), path: path.to_path_buf() };
        let magic = src.peek(mcap::MAGIC.len()).map_err(|s| match s {
            Stop::Damaged(e) | Stop::Failed(e) => e,
        })?;
        if magic != mcap::MAGIC {
            return Err(format!("'{}' is not an MCAP file (no MCAP magic at its start)", path.display()));
        }
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(MAX_CHUNK_BYTES as usize)
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true);
        let budget = decompressed_budget(src.len);
        Ok(Records { src, reader: LinearReader::new_with_options(options), opcode: 0, start: 0, end: mcap::MAGIC.len() as u64, budget, chunks: Vec::new() })
    }

    /// Check the header of the record at the current position and make it the one being read.
    fn begin_record(&mut self) -> Result<(), Stop> {
        use mcap::records::op;
        let at = self.src.pos;
        let head = self.src.peek(9)?;
        if head.len() < 9 {
            return Err(Stop::Damaged(if head.is_empty() {
                format!("the file ends at byte {at}, before its data end record, summary and footer")
            } else {
                format!("the file ends inside the record header at byte {at}")
            }));
        }
        let (opcode, len) = (head[0], le_u64(head, 1));
        if !(op::HEADER..=op::DATA_END).contains(&opcode) {
            return Err(Stop::Damaged(format!("byte {at}: {opcode:#04x} is not the opcode of an MCAP record")));
        }
        let name = op_name(opcode);
        let left = self.src.len - at - 9;
        if len > left {
            return Err(Stop::Damaged(format!("the {name} record at byte {at} claims {len} bytes, and the file has {left} more (cut off)")));
        }
        if len > MAX_CHUNK_BYTES {
            return Err(Stop::Damaged(format!("the {name} record at byte {at} claims {len} bytes, more than the {MAX_CHUNK_BYTES} a record of a log may hold")));
        }
        if opcode == op::CHUNK {
            // start time, end time, uncompressed size, CRC, compression (u32 length + text),
            // compressed size.
            const FIXED: usize = 8 + 8 + 8 + 4 + 4 + 8;
            let bad = |why: String| Stop::Damaged(format!("the chunk at byte {at}: {why}"));
            if len < FIXED as u64 {
                return Err(bad(format!("{len} bytes, shorter than a chunk header")));
            }
            let h = self.src.peek(9 + FIXED)?;
            let (uncompressed, crc, name_len) = (le_u64(h, 9 + 16), le_u32(h, 9 + 24), le_u32(h, 9 + 28) as usize);
            if name_len > 16 {
                return Err(bad(format!("a compression name of {name_len} bytes")));
            }
            let h = self.src.peek(9 + FIXED + name_len)?;
            let compressed = le_u64(h, 9 + 32 + name_len);
            let header_len = (FIXED + name_len) as u64;
            if header_len > len || compressed != len - header_len {
                return Err(bad(format!("{compressed} compressed bytes after a header of {header_len} in a chunk of {len}")));
            }
            if uncompressed > 0 && crc == 0 {
                return Err(bad("no CRC".into()));
            }
            if uncompressed > MAX_CHUNK_BYTES {
                return Err(bad(format!("{uncompressed} bytes decompressed, more than the {MAX_CHUNK_BYTES} a chunk of a log may hold")));
            }
            if uncompressed > self.budget {
                return Err(bad(format!(
                    "{uncompressed} bytes decompressed, past the reading budget of a {} byte file ({} bytes decompressed in all: a compression bomb or damage)",
                    self.src.len,
                    decompressed_budget(self.src.len)
                )));
            }
            self.budget -= uncompressed;
            self.chunks.push((at, 9 + len));
        }
        self.opcode = opcode;
        self.start = at;
        self.end = at + 9 + len;
        Ok(())
    }

    /// The next record and where it was read; `None` at the end of the file.
    fn next(&mut self) -> Option<Result<(Record<'static>, Place), Stop>> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    if self.src.pos == self.end {
                        if let Err(stop) = self.begin_record() {
                            return Some(Err(stop));
                        }
                    }
                    // Never past the record being read: the next one is checked first.
                    let n = need.clamp(1, FEED_BYTES).min(usize::try_from(self.end - self.src.pos).unwrap_or(usize::MAX));
                    let got = match self.src.take(self.reader.insert(n)) {
                        Ok(got) => got,
                        Err(stop) => return Some(Err(stop)),
                    };
                    self.reader.notify_read(got);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    let place = if self.opcode == mcap::records::op::CHUNK { Place::Chunk { chunk: self.start } } else { Place::File { start: self.start, end: self.end } };
                    let what = match place {
                        Place::File { start, .. } => format!("the {} record at byte {start}", op_name(opcode)),
                        Place::Chunk { chunk } => format!("the {} record in the chunk at byte {chunk}", op_name(opcode)),
                    };
                    if let Err(e) = check_shape(opcode, data) {
                        return Some(Err(Stop::Damaged(format!("{what}: {e}"))));
                    }
                    return Some(mcap::parse_record(opcode, data).map(|r| (r.into_owned(), place)).map_err(|e| Stop::Damaged(format!("{what}: {e}"))));
                }
                Err(e) => return Some(Err(Stop::Damaged(format!("the {} record at byte {}: {e}", op_name(self.opcode), self.start)))),
            }
        }
        None
    }
}

/// What a pass has seen of the messages of the chunk being read and its message indexes.
#[derive(Default)]
struct OpenChunk {
    start: u64,
    /// Messages per channel.
    counts: BTreeMap<u16, usize>,
    /// Channels whose message index has been read.
    indexed: BTreeSet<u16>,
}

/// Read the records of the MCAP file `path` front to back, calling `message` for each message
/// (with its channel's topic and the channel's schema name), then its summary and footer,
/// which must agree with what was read (chunk and metadata indexes, statistics, offsets, CRCs,
/// the footer at the end of the file before the closing magic). Stops at the first record that
/// is cut off, damaged or out of place (an unfinished or damaged file), keeping everything
/// before it: every closed chunk. Memory: the largest chunk (decompressed) and what `message`
/// keeps, not the file.
pub fn scan(path: &Path, mut message: impl FnMut(&Scan, &MessageHeader, &[u8]) -> Result<(), String>) -> Result<Scan, String> {
    let mut records = Records::open(path)?;
    let mut out = Scan::default();
    match walk(&mut records, &mut out, &mut message) {
        Ok(()) => Ok(out),
        Err(Stop::Damaged(why)) => {
            out.truncated = Some(why);
            Ok(out)
        }
        Err(Stop::Failed(e)) => Err(e),
    }
}

fn walk(records: &mut Records, out: &mut Scan, message: &mut impl FnMut(&Scan, &MessageHeader, &[u8]) -> Result<(), String>) -> Result<(), Stop> {
    let damaged = |why: String| Err(Stop::Damaged(why));
    let mut header = false;
    let mut open: Option<OpenChunk> = None;
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    // The metadata records (first byte, length).
    let mut metadata_at: Vec<(u64, u64)> = Vec::new();
    // Summary: where it starts, where its offsets start, the indexes read.
    let mut data_end: Option<u64> = None;
    let (mut summary_start, mut offsets_start) = (None::<u64>, None::<u64>);
    let (mut chunk_indexes, mut metadata_indexes, mut statistics) = (0usize, 0usize, false);
    loop {
        let Some(next) = records.next() else {
            return damaged(format!("the file ends at byte {}, before its footer", records.src.pos));
        };
        let (record, place) = next?;
        let what = match place {
            Place::File { start, .. } => format!("the {} record at byte {start}", op_name(record.opcode())),
            Place::Chunk { chunk } => format!("the {} record in the chunk at byte {chunk}", op_name(record.opcode())),
        };
        if !header {
            if !matches!((&record, place), (Record::Header(_), Place::File { .. })) {
                return damaged(format!("{what}: the file does not start with a header record"));
            }
            header = true;
            continue;
        }
        // The message indexes that follow a chunk: one per channel of its messages, each with
        // as many entries as the chunk has messages on that channel.
        let ends_chunk = match (&record, place) {
            (Record::MessageIndex(_), Place::File { .. }) => false,
            (_, Place::Chunk { chunk }) => open.as_ref().is_some_and(|c| c.start != chunk),
            _ => open.is_some(),
        };
        if ends_chunk {
            if let Some(c) = open.take() {
                if let Some(ch) = c.counts.keys().find(|ch| !c.indexed.contains(ch)) {
                    return damaged(format!("{what}: the chunk at byte {} has no message index for channel {ch}", c.start));
                }
            }
        }
        if data_end.is_some() {
            // The summary: repeated schemas and channels, indexes, statistics, offsets, the footer.
            let Place::File { start, end } = place else {
                return damaged(format!("{what}: a chunk in the summary section"));
            };
            if !matches!(record, Record::Footer(_)) && summary_start.is_none() {
                summary_start = Some(start);
            }
            match record {
                Record::Schema { header, data } => {
                    if out.schemas.get(&header.id) != Some(&(header.name, header.encoding, data.into_owned())) {
                        return damaged(format!("{what}: schema {} differs from the data section's", header.id));
                    }
                }
                Record::Channel(c) => {
                    if out.channels.get(&c.id) != Some(&(c.schema_id, c.topic, c.message_encoding, c.metadata)) {
                        return damaged(format!("{what}: channel {} differs from the data section's", c.id));
                    }
                }
                Record::ChunkIndex(i) => {
                    if records.chunks.get(chunk_indexes) != Some(&(i.chunk_start_offset, i.chunk_length)) {
                        return damaged(format!("{what}: chunk index {chunk_indexes} (byte {}, {} bytes) is not a chunk of the data section", i.chunk_start_offset, i.chunk_length));
                    }
                    chunk_indexes += 1;
                }
                Record::MetadataIndex(i) => {
                    if metadata_at.get(metadata_indexes) != Some(&(i.offset, i.length)) || out.metadata.get(metadata_indexes).map(|m| &m.name) != Some(&i.name) {
                        return damaged(format!("{what}: metadata index {metadata_indexes} is not a metadata record of the data section"));
                    }
                    metadata_indexes += 1;
                }
                Record::Statistics(s) => {
                    let per_channel: BTreeMap<u16, u64> = counts.iter().map(|(k, v)| (*k, *v)).collect();
                    if statistics
                        || s.message_count != out.messages as u64
                        || s.chunk_count as usize != records.chunks.len()
                        || s.metadata_count as usize != out.metadata.len()
                        || s.channel_count as usize != out.channels.len()
                        || s.schema_count as usize != out.schemas.len()
                        || s.channel_message_counts.iter().filter(|(_, n)| **n > 0).map(|(k, v)| (*k, *v)).collect::<BTreeMap<_, _>>() != per_channel
                    {
                        return damaged(format!("{what}: the statistics do not match the data section ({} messages in {} chunks read, {} and {} claimed)", out.messages, records.chunks.len(), s.message_count, s.chunk_count));
                    }
                    statistics = true;
                }
                Record::SummaryOffset(o) => {
                    offsets_start.get_or_insert(start);
                    let (lo, hi) = (summary_start.unwrap_or(start), offsets_start.unwrap_or(start));
                    if o.group_start < lo || o.group_start.saturating_add(o.group_length) > hi {
                        return damaged(format!("{what}: a group at byte {} outside the summary section", o.group_start));
                    }
                }
                Record::Footer(f) => {
                    let file_end = records.src.len;
                    let magic_len = mcap::MAGIC.len() as u64;
                    if end + magic_len != file_end {
                        return damaged(format!("{what}: the footer ends {} bytes before the end of the file (expected {magic_len}: the closing magic)", file_end - end));
                    }
                    if records.src.peek(mcap::MAGIC.len())? != mcap::MAGIC {
                        return damaged(format!("{what}: no MCAP magic after the footer"));
                    }
                    if f.summary_start != summary_start.unwrap_or(0) || f.summary_offset_start != offsets_start.unwrap_or(0) {
                        return damaged(format!("{what}: the footer's summary offsets ({}, {}) do not match the summary section", f.summary_start, f.summary_offset_start));
                    }
                    if summary_start.is_some() && f.summary_crc == 0 {
                        return damaged(format!("{what}: the footer has no summary CRC"));
                    }
                    if (chunk_indexes > 0 || statistics) && chunk_indexes != records.chunks.len() {
                        return damaged(format!("{what}: {chunk_indexes} chunk indexes for {} chunks", records.chunks.len()));
                    }
                    if metadata_indexes > 0 && metadata_indexes != out.metadata.len() {
                        return damaged(format!("{what}: {metadata_indexes} metadata indexes for {} metadata records", out.metadata.len()));
                    }
                    return Ok(());
                }
                _ => return damaged(format!("{what}: out of place in the summary section")),
            }
            continue;
        }
        match (record, place) {
            (Record::Schema { header, data }, _) => {
                let new = (header.name, header.encoding, data.into_owned());
                if out.schemas.get(&header.id).is_some_and(|old| *old != new) {
                    return damaged(format!("{what}: schema {} defined twice", header.id));
                }
                out.schemas.insert(header.id, new);
            }
            (Record::Channel(c), _) => {
                let new = (c.schema_id, c.topic, c.message_encoding, c.metadata);
                if out.channels.get(&c.id).is_some_and(|old| *old != new) {
                    return damaged(format!("{what}: channel {} defined twice", c.id));
                }
                out.channels.insert(c.id, new);
            }
            (Record::Message { header, data }, Place::Chunk { chunk }) => {
                if !out.channels.contains_key(&header.channel_id) {
                    return damaged(format!("{what}: message {} on unknown channel {}", header.sequence, header.channel_id));
                }
                message(out, &header, &data).map_err(Stop::Failed)?;
                out.messages += 1;
                out.last_time = Some(out.last_time.map_or(header.log_time, |t| t.max(header.log_time)));
                *counts.entry(header.channel_id).or_default() += 1;
                let c = open.get_or_insert_with(|| OpenChunk { start: chunk, ..Default::default() });
                *c.counts.entry(header.channel_id).or_default() += 1;
            }
            (Record::MessageIndex(i), Place::File { .. }) => {
                let Some(c) = open.as_mut() else {
                    return damaged(format!("{what}: a message index after no chunk of messages"));
                };
                if c.counts.get(&i.channel_id) != Some(&i.records.len()) || !c.indexed.insert(i.channel_id) {
                    return damaged(format!("{what}: it does not index the messages on channel {} of the chunk at byte {}", i.channel_id, c.start));
                }
            }
            (Record::Metadata(m), Place::File { start, end }) => {
                if out.messages > 0 || out.metadata.iter().any(|x| x.name == m.name) {
                    return damaged(format!("{what}: metadata out of place"));
                }
                metadata_at.push((start, end - start));
                out.metadata.push(m);
            }
            (Record::DataEnd(d), Place::File { end, .. }) => {
                if d.data_section_crc == 0 {
                    return damaged(format!("{what}: no CRC of the data section"));
                }
                data_end = Some(end);
            }
            _ => return damaged(format!("{what}: out of place in the data section")),
        }
    }
}

/// Read every message of a log into columns: numbers into [`Log::topics`], strings into
/// [`Log::text`]. A field keeps the kind (numbers or strings) and the width of its first
/// message, and skips the messages where either differs. An unfinished or damaged log (a
/// `.partial` left by a killed run, a file cut or changed by a bad copy) is read up to its last
/// complete, undamaged chunk, with `recovered` saying why it stopped.
///
/// Memory: the columns hold at most the decompressed bytes of the chunks read (bounded by the
/// file's reading budget, [`decompressed_budget`]) as numbers of 8 bytes and strings of their
/// own length plus 8 bytes each, and one chunk at a time.
pub fn read_log(path: &Path) -> Result<Log, String> {
    let mut log = Log::default();
    let scan = scan(path, |scan, header, data| {
        // invariant: `scan` calls back only for messages whose channel it has read.
        let (schema_id, topic, _, _) = &scan.channels[&header.channel_id];
        if let Some((name, _, _)) = scan.schemas.get(schema_id) {
            log.schemas.entry(topic.clone()).or_insert_with(|| name.clone());
        }
        let value: Value = serde_json::from_slice(data).map_err(|e| format!("'{}': message on {topic} is not JSON: {e}", path.display()))?;
        let mut fields = vec![("log_time".to_string(), Values::Numbers(vec![header.log_time as f64 * 1e-9]))];
        flatten(&value, "", &mut fields);
        let (cols, text) = (log.topics.entry(topic.clone()).or_default(), log.text.entry(topic.clone()).or_default());
        for (k, v) in fields {
            match v {
                Values::Numbers(v) if !text.contains_key(&k) => {
                    let col = cols.entry(k).or_insert_with(|| Column { width: v.len(), data: Vec::new() });
                    if col.width == v.len() {
                        col.data.extend(v);
                    }
                }
                Values::Strings(v) if !cols.contains_key(&k) => {
                    let col = text.entry(k).or_insert_with(|| TextColumn { width: v.len(), ..Default::default() });
                    if col.width == v.len() {
                        for s in v {
                            col.push(s);
                        }
                    }
                }
                _ => {}
            }
        }
        Ok(())
    })?;
    for m in scan.metadata {
        log.metadata.insert(m.name, m.metadata);
    }
    for col in log.topics.values_mut().flat_map(|c| c.values_mut()) {
        col.data.shrink_to_fit();
    }
    log.text.retain(|_, fields| !fields.is_empty());
    for col in log.text.values_mut().flat_map(|c| c.values_mut()) {
        col.text.shrink_to_fit();
        col.ends.shrink_to_fit();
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

/// Write the messages of the MCAP log `input` — complete, unfinished or damaged, read as
/// [`read_log`] does — as a finished, indexed MCAP file at `out`: its schemas, channels,
/// metadata and every message that could be read.
pub fn recover(input: &Path, out: &Path) -> Result<Recovered, String> {
    // Schemas, channels and metadata first (the data section of a chaindyn log starts with
    // them), then the messages in file order: two passes over the file.
    let head = scan(input, |_, _, _| Ok(()))?;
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
    let scanned = scan(input, |_, header, data| {
        let channel_id = *channel_ids.get(&header.channel_id).ok_or_else(|| format!("'{}': message on unknown channel {}", input.display(), header.channel_id))?;
        let header = MessageHeader { channel_id, ..*header };
        writer.write_to_known_channel(&header, data).map_err(err)
    })?;
    writer.finish().map_err(err)?;
    writer.into_inner().flush().map_err(|e| crate::log::write_error(out, &e))?;
    Ok(Recovered { messages: scanned.messages, last_time: scanned.last_time.map(|t| t as f64 * 1e-9), truncated: scanned.truncated })
}
