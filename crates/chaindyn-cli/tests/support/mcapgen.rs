//! MCAP files written byte by byte, for the tests of the log reader on files no writer makes:
//! chunks whose sizes, CRCs and contents are chosen (compression bombs, records that claim
//! the wrong length), and a walk over the records of a real log to damage it in place.
#![allow(dead_code)]

pub const MAGIC: &[u8] = b"\x89MCAP0\r\n";

pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const DATA_END: u8 = 0x0F;
}

/// A record: opcode, length, body.
pub fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut r = vec![opcode];
    r.extend_from_slice(&(body.len() as u64).to_le_bytes());
    r.extend_from_slice(body);
    r
}

/// An MCAP string (u32 length, bytes).
pub fn string(s: &str) -> Vec<u8> {
    let mut b = (s.len() as u32).to_le_bytes().to_vec();
    b.extend_from_slice(s.as_bytes());
    b
}

pub fn header() -> Vec<u8> {
    record(op::HEADER, &[string(""), string("test")].concat())
}

pub fn schema(id: u16, name: &str) -> Vec<u8> {
    let data = b"{}";
    let mut body = id.to_le_bytes().to_vec();
    body.extend(string(name));
    body.extend(string("jsonschema"));
    body.extend_from_slice(&(data.len() as u32).to_le_bytes());
    body.extend_from_slice(data);
    record(op::SCHEMA, &body)
}

pub fn channel(id: u16, schema: u16, topic: &str) -> Vec<u8> {
    let mut body = id.to_le_bytes().to_vec();
    body.extend_from_slice(&schema.to_le_bytes());
    body.extend(string(topic));
    body.extend(string("json"));
    body.extend_from_slice(&0u32.to_le_bytes());
    record(op::CHANNEL, &body)
}

pub fn message(channel: u16, sequence: u32, t_ns: u64, data: &[u8]) -> Vec<u8> {
    let mut body = channel.to_le_bytes().to_vec();
    body.extend_from_slice(&sequence.to_le_bytes());
    body.extend_from_slice(&t_ns.to_le_bytes());
    body.extend_from_slice(&t_ns.to_le_bytes());
    body.extend_from_slice(data);
    record(op::MESSAGE, &body)
}

/// A zstd chunk of the records `inner` (compressed here), with its true sizes and CRC.
pub fn chunk(inner: &[u8]) -> Vec<u8> {
    let compressed = zstd::bulk::compress(inner, 3).expect("zstd compresses");
    chunk_with(inner.len() as u64, crc32fast::hash(inner), "zstd", &compressed)
}

/// A chunk record of the given header fields and compressed bytes.
pub fn chunk_with(uncompressed: u64, crc: u32, compression: &str, data: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes());
    body.extend_from_slice(&0u64.to_le_bytes());
    body.extend_from_slice(&uncompressed.to_le_bytes());
    body.extend_from_slice(&crc.to_le_bytes());
    body.extend(string(compression));
    body.extend_from_slice(&(data.len() as u64).to_le_bytes());
    body.extend_from_slice(data);
    record(op::CHUNK, &body)
}

/// The start of a log: magic, header, a chunk with a schema and the channel `topic` (id 1).
pub fn start(topic: &str) -> Vec<u8> {
    let mut f = MAGIC.to_vec();
    f.extend(header());
    f.extend(chunk(&[schema(1, "t"), channel(1, 1, topic)].concat()));
    f
}

/// The records `inner` repeated until they hold `bytes` bytes (at least once).
pub fn repeated(inner: &[u8], bytes: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.max(inner.len()));
    while out.len() < bytes {
        out.extend_from_slice(inner);
    }
    out
}

/// One record of a file: opcode, first byte, length of its body.
#[derive(Clone, Copy, Debug)]
pub struct At {
    pub opcode: u8,
    pub start: usize,
    pub len: usize,
}

/// The records of a (well-formed) MCAP file, front to back, up to the footer.
pub fn records(bytes: &[u8]) -> Vec<At> {
    let mut out = Vec::new();
    let mut i = MAGIC.len();
    while i + 9 <= bytes.len() {
        let opcode = bytes[i];
        let len = u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) as usize;
        out.push(At { opcode, start: i, len });
        if opcode == op::FOOTER {
            break;
        }
        i += 9 + len;
    }
    out
}

/// A chunk's parts: the header fields and the compressed bytes.
pub struct Chunk {
    pub uncompressed: u64,
    pub crc: u32,
    pub compression: String,
    pub data: Vec<u8>,
}

pub fn parse_chunk(bytes: &[u8], at: At) -> Chunk {
    let b = &bytes[at.start + 9..at.start + 9 + at.len];
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap());
    let name_len = u32::from_le_bytes(b[28..32].try_into().unwrap()) as usize;
    let compression = String::from_utf8(b[32..32 + name_len].to_vec()).unwrap();
    let compressed = u64_at(32 + name_len) as usize;
    let data = b[40 + name_len..40 + name_len + compressed].to_vec();
    Chunk { uncompressed: u64_at(16), crc: u32::from_le_bytes(b[24..28].try_into().unwrap()), compression, data }
}

/// The decompressed records of a chunk.
pub fn unpack(c: &Chunk) -> Vec<u8> {
    if c.compression.is_empty() {
        return c.data.clone();
    }
    zstd::bulk::decompress(&c.data, c.uncompressed as usize).expect("a chunk of the log decompresses")
}

/// The records inside decompressed chunk content: opcode, first byte, body length.
pub fn inner_records(content: &[u8]) -> Vec<At> {
    let mut out = Vec::new();
    let mut i = 0;
    while i + 9 <= content.len() {
        let len = u64::from_le_bytes(content[i + 1..i + 9].try_into().unwrap()) as usize;
        out.push(At { opcode: content[i], start: i, len });
        i += 9 + len;
    }
    out
}

/// `bytes` with the record `at` replaced by `new`.
pub fn replace(bytes: &[u8], at: At, new: &[u8]) -> Vec<u8> {
    [&bytes[..at.start], new, &bytes[at.start + 9 + at.len..]].concat()
}
