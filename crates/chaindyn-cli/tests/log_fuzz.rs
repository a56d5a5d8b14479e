//! The log reader against hostile and damaged MCAP files, each case on its own thread under a
//! timeout and a cap on its live memory (the fuzzers' harness, `tests/rust/support/fuzz.rs`):
//! compression bombs (chunks that decompress to far more than the file), a sparse file of
//! zeros after the magic, and a mutation fuzzer of a real log's compressed chunks — size
//! fields (compressed and decompressed sizes, record lengths, inside a chunk too, its CRC
//! made right again), bombs in place of a chunk, opcode flips, edits of the footer and the
//! summary, cuts and zeros at the end. Invariant: no panic, no abort, memory and time
//! bounded, every read a prefix of the true rows, and a file that differs from the log is
//! flagged as damaged (`recovered` set), never read as complete.
//!
//! The normal suite runs a hundred cases from a fixed seed (seconds); `CHAINDYN_LONG=1` runs
//! 200 times more, `CHAINDYN_FUZZ_CASES=<n>` any number (the count rule of
//! [`crate::fuzz::cases`]; and `CHAINDYN_FUZZ_SEED=<u64>`
//! another sequence). The case being run is kept in `$TMPDIR/chaindyn-fuzz-log-case.mcap`.

use crate::alloc;
use crate::fuzz;
use crate::mcapgen;

use chaindyn_cli::read::{decompressed_budget, read_log, recover, Log, MAX_CHUNK_BYTES};
use chaindyn_cli::scenario::DEFAULT_SCENARIO;
use mcapgen::{op, At};
use proptest::prelude::Rng as RngCore;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Live bytes a case may hold: a log's rows and one chunk, far below a bomb's claims.
const MEMORY_CAP: isize = 160 << 20;
const LIMITS: fuzz::Limits = fuzz::Limits { timeout: Duration::from_secs(20), memory: MEMORY_CAP, stack: 2 << 20 };
/// Cases of the normal suite.
const DEFAULT_CASES: u32 = 100;

fn cases() -> u32 {
    fuzz::cases(DEFAULT_CASES, DEFAULT_CASES * 200)
}

/// What a read of a file gave: the log (or the one-line error) and, for a log, what `recover`
/// made of it read back.
#[derive(Debug)]
struct Outcome {
    log: Result<Log, String>,
    recovered: Option<Result<Log, String>>,
}

/// `read_log`, then `recover` and `read_log` of what it wrote, on the file `path` under the
/// case limits; the peak of live bytes.
fn read_under_limits(path: &Path, fixed: &Path) -> Result<(Outcome, isize), String> {
    let (path, fixed) = (path.to_path_buf(), fixed.to_path_buf());
    let out = fuzz::run_case("log-case-note", "the case is the .mcap file beside this one", LIMITS, move || {
        let log = read_log(&path);
        let recovered = log.as_ref().ok().map(|_| {
            let _ = std::fs::remove_file(&fixed);
            recover(&path, &fixed).and_then(|_| read_log(&fixed))
        });
        Outcome { log, recovered }
    })?;
    Ok((out, alloc::peak()))
}

fn run_log(dir: &Path, duration: f64) -> PathBuf {
    let scenario = dir.join("s.toml");
    let text = DEFAULT_SCENARIO.replacen("duration = 4.0", &format!("duration = {duration:.1}"), 1);
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("good.mcap");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_chaindyn")).args(["simulate", scenario.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Every column of `log`, of numbers or strings, is the start of the same column of `truth`.
fn is_prefix(log: &Log, truth: &Log) -> Result<(), String> {
    for (topic, fields) in &log.topics {
        let Some(all) = truth.topics.get(topic) else { return Err(format!("topic {topic} is not in the log")) };
        for (name, col) in fields {
            let Some(t) = all.get(name) else { return Err(format!("{topic} {name} is not in the log")) };
            if col.width != t.width || col.data.len() > t.data.len() || col.data[..] != t.data[..col.data.len()] {
                return Err(format!("{topic} {name}: not a prefix of the log's rows ({} values of {})", col.data.len(), t.data.len()));
            }
        }
    }
    for (topic, fields) in &log.text {
        let Some(all) = truth.text.get(topic) else { return Err(format!("topic {topic} has no strings in the log")) };
        for (name, col) in fields {
            let Some(t) = all.get(name) else { return Err(format!("{topic} {name} is not a string field of the log")) };
            let n = col.len();
            if col.width != t.width || n > t.len() || !col.iter().eq(t.iter().take(n)) {
                return Err(format!("{topic} {name}: not a prefix of the log's strings ({n} of {})", t.len()));
            }
        }
    }
    Ok(())
}

fn rows(log: &Log) -> usize {
    log.topics.values().map(|c| c["log_time"].data.len()).sum()
}

/// A value for a size field: extremes, near the true one, random.
fn size_value(rng: &mut impl RngCore, orig: u64) -> u64 {
    match rng.next_u64() % 12 {
        0 => 0,
        1 => orig.wrapping_add(1),
        2 => orig.wrapping_sub(1),
        3 => orig.wrapping_mul(2),
        4 => orig / 2,
        5 => 1 << 31,
        6 => 1 << 32,
        7 => u64::MAX,
        8 => MAX_CHUNK_BYTES + 1,
        9 => orig ^ (1 << (rng.next_u64() % 64)),
        10 => orig.wrapping_add(rng.next_u64() % 4096),
        _ => rng.next_u64(),
    }
}

fn set_u64(b: &mut [u8], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

fn get_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// Which mutation a case applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    BitFlips,
    ChunkSizes,
    RecordLength,
    InnerLength,
    OpcodeFlip,
    InnerOpcode,
    Bomb,
    Summary,
    Cut,
}

const KINDS: [Kind; 9] = [Kind::BitFlips, Kind::ChunkSizes, Kind::RecordLength, Kind::InnerLength, Kind::OpcodeFlip, Kind::InnerOpcode, Kind::Bomb, Kind::Summary, Kind::Cut];

/// The chunks of `recs` that hold messages (more than the first, of schemas and channels).
fn message_chunks(bytes: &[u8], recs: &[At]) -> Vec<At> {
    recs.iter().copied().filter(|r| r.opcode == op::CHUNK && mcapgen::inner_records(&mcapgen::unpack(&mcapgen::parse_chunk(bytes, *r))).iter().any(|i| i.opcode == op::MESSAGE)).collect()
}

/// Mutate `good`; whether the chunk records were re-made with right CRCs (so that a chunk's
/// garbage records reach the parser and a message may fail as JSON: an error is allowed).
fn mutate(rng: &mut impl RngCore, kind: Kind, good: &[u8], recs: &[At], chunks: &[At]) -> (Vec<u8>, bool) {
    let pick = |rng: &mut dyn RngCore, n: usize| (rng.next_u64() % n as u64) as usize;
    let mut b = good.to_vec();
    match kind {
        Kind::BitFlips => {
            for _ in 0..1 + pick(rng, 3) {
                let i = pick(rng, b.len());
                b[i] ^= 1 << pick(rng, 8);
            }
        }
        Kind::ChunkSizes => {
            let c = chunks[pick(rng, chunks.len())];
            let name_len = u32::from_le_bytes(b[c.start + 9 + 28..c.start + 9 + 32].try_into().unwrap()) as usize;
            let field = [c.start + 9 + 16, c.start + 9 + 32 + name_len][pick(rng, 2)];
            let v = size_value(rng, get_u64(&b, field));
            set_u64(&mut b, field, v);
        }
        Kind::RecordLength => {
            let r = recs[pick(rng, recs.len())];
            let v = size_value(rng, r.len as u64);
            set_u64(&mut b, r.start + 1, v);
        }
        Kind::InnerLength | Kind::InnerOpcode => {
            let c = chunks[pick(rng, chunks.len())];
            let mut content = mcapgen::unpack(&mcapgen::parse_chunk(good, c));
            let inner = mcapgen::inner_records(&content);
            let r = inner[pick(rng, inner.len())];
            if kind == Kind::InnerLength {
                let v = size_value(rng, r.len as u64);
                set_u64(&mut content, r.start + 1, v);
            } else {
                content[r.start] ^= 1 << pick(rng, 8);
            }
            return (mcapgen::replace(good, c, &mcapgen::chunk(&content)), true);
        }
        Kind::OpcodeFlip => {
            let r = recs[pick(rng, recs.len())];
            b[r.start] ^= 1 << pick(rng, 8);
        }
        Kind::Bomb => {
            let c = chunks[pick(rng, chunks.len())];
            let content = mcapgen::unpack(&mcapgen::parse_chunk(good, c));
            let over_budget = (decompressed_budget(good.len() as u64) as usize + (1 << 20)).min(MAX_CHUNK_BYTES as usize - 1);
            let new = match pick(rng, 4) {
                // A chunk claiming a huge decompressed size over its few bytes.
                0 => {
                    let real = mcapgen::parse_chunk(good, c);
                    mcapgen::chunk_with(size_value(rng, real.uncompressed), real.crc, "zstd", &real.data)
                }
                // Zeros (no record has opcode 0), up to a little below the per-chunk cap.
                1 => mcapgen::chunk(&vec![0u8; [1 << 20, 8 << 20, 31 << 20][pick(rng, 3)]]),
                // The chunk's own messages repeated past the file's reading budget.
                2 => mcapgen::chunk(&mcapgen::repeated(&content, over_budget)),
                // Past the per-chunk cap.
                _ => mcapgen::chunk(&mcapgen::repeated(&content, MAX_CHUNK_BYTES as usize + 1)),
            };
            return (mcapgen::replace(good, c, &new), false);
        }
        Kind::Summary => {
            let data_end = recs.iter().find(|r| r.opcode == op::DATA_END).unwrap().start;
            let footer = recs.last().unwrap();
            assert_eq!(footer.opcode, op::FOOTER);
            match pick(rng, 5) {
                // A byte of the summary, the footer or the closing magic.
                0 => {
                    let i = data_end + pick(rng, b.len() - data_end);
                    b[i] ^= 1 << pick(rng, 8);
                }
                // The footer's summary start or summary offset start.
                1 => {
                    let at = footer.start + 9 + 8 * pick(rng, 2);
                    let v = size_value(rng, get_u64(&b, at));
                    set_u64(&mut b, at, v);
                }
                // Bytes after the closing magic.
                2 => b.extend(std::iter::repeat_n(rng.next_u64() as u8, 1 + pick(rng, 64))),
                // The closing magic cut.
                3 => b.truncate(b.len() - 1 - pick(rng, 8)),
                // No summary: the data end record, then the footer and magic of the file.
                _ => b = [&good[..data_end + 9 + 4], &good[footer.start..]].concat(),
            }
        }
        Kind::Cut => {
            b.truncate(1 + pick(rng, b.len() - 1));
            if pick(rng, 2) == 0 {
                b.resize(b.len() + pick(rng, 1 << 16), 0);
            }
        }
    }
    (b, false)
}

#[test]
fn damaged_compressed_logs_are_read_up_to_the_damage_within_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let good_path = run_log(dir.path(), 1.0);
    let good = std::fs::read(&good_path).unwrap();
    let truth = read_log(&good_path).unwrap();
    assert_eq!(truth.recovered, None);
    let recs = mcapgen::records(&good);
    let chunks = message_chunks(&good, &recs);
    assert!(chunks.len() >= 4, "{} chunks of messages", chunks.len());
    let mut rng = fuzz::rng();
    let n = cases();
    let damaged = fuzz::case_file("log-case.mcap");
    let fixed = dir.path().join("fixed.mcap");
    let mut tally: BTreeMap<Kind, (usize, usize, usize, usize)> = BTreeMap::new();
    let mut peak = 0isize;
    for case in 0..n {
        let kind = KINDS[case as usize % KINDS.len()];
        let (bytes, remade) = mutate(&mut rng, kind, &good, &recs, &chunks);
        std::fs::write(&damaged, &bytes).unwrap();
        let (out, used) = read_under_limits(&damaged, &fixed).unwrap_or_else(|e| panic!("case {case} ({kind:?}, kept in {}): {e}", damaged.display()));
        peak = peak.max(used);
        let t = tally.entry(kind).or_default();
        t.0 += 1;
        match &out.log {
            Ok(log) => {
                is_prefix(log, &truth).unwrap_or_else(|e| panic!("case {case} ({kind:?}): {e}"));
                if bytes != good {
                    assert!(log.recovered.is_some(), "case {case} ({kind:?}): a damaged file read as complete ({} rows)", rows(log));
                    t.1 += 1;
                    if rows(log) < rows(&truth) {
                        t.2 += 1;
                    }
                }
                match out.recovered.as_ref().unwrap() {
                    Ok(again) => {
                        assert_eq!(again.recovered, None, "case {case} ({kind:?}): the recovered file is not complete");
                        assert_eq!(again.topics, log.topics, "case {case} ({kind:?}): the recovered file has other rows");
                    }
                    Err(e) => panic!("case {case} ({kind:?}): recovering a readable file failed: {e}"),
                }
            }
            Err(e) => {
                assert!(!e.contains('\n'), "case {case} ({kind:?}): {e}");
                assert!(remade || bytes.get(..8) != good.get(..8), "case {case} ({kind:?}): an error instead of a read up to the damage: {e}");
                t.3 += 1;
            }
        }
    }
    let _ = std::fs::remove_file(&damaged);
    println!("damaged compressed logs: {n} cases, peak live memory {:.1} MiB (cap {} MiB)", peak as f64 / (1 << 20) as f64, MEMORY_CAP >> 20);
    for (kind, (all, flagged, short, refused)) in &tally {
        println!("  {kind:?}: {all} cases, {flagged} read as damaged ({short} short of the whole log), {refused} refused");
    }
    let flagged: usize = tally.values().map(|t| t.1).sum();
    assert!(flagged > n as usize / 2, "{tally:?}");
}

/// A log of `chunks` chunks, each of one message repeated to `bytes` bytes decompressed (a few
/// KB compressed), each followed by its message index if `pad` > 0, without a summary: a compression bomb
/// that passes every check but the budget. The message holds a string of `pad` bytes (kept by
/// the reader, within the budget); the messages and bytes per chunk.
fn bomb(chunks: usize, bytes: usize, pad: usize) -> (Vec<u8>, usize, usize) {
    let data = format!(r#"{{"x":1.0,"s":"{}"}}"#, "a".repeat(pad));
    let msg = mcapgen::message(1, 0, 1_000_000, data.as_bytes());
    let content = mcapgen::repeated(&msg, bytes);
    let per_chunk = content.len() / msg.len();
    let chunk = mcapgen::chunk(&content);
    let mut index = 1u16.to_le_bytes().to_vec();
    index.extend_from_slice(&((per_chunk * 16) as u32).to_le_bytes());
    for k in 0..per_chunk {
        index.extend_from_slice(&1_000_000u64.to_le_bytes());
        index.extend_from_slice(&((k * msg.len()) as u64).to_le_bytes());
    }
    let index = mcapgen::record(op::MESSAGE_INDEX, &index);
    let mut f = mcapgen::start("/bomb");
    for _ in 0..chunks {
        f.extend_from_slice(&chunk);
        // Without its message index a chunk is read, and the file ends at the next one; an
        // index of tiny messages is as large as them, so only the padded ones have one.
        if pad > 0 {
            f.extend_from_slice(&index);
        }
    }
    (f, per_chunk, content.len())
}

/// Chunks of 60 MiB decompressed (past the 32 MiB a chunk may hold) are refused from their
/// headers, before anything is decompressed or allocated; chunks of 24 and 8 MiB are read
/// while the file's budget lasts, and the read stops at the first one past it, with
/// `recovered` saying why. Memory stays that of what was read.
#[test]
fn compression_bombs_stop_at_the_chunk_cap_and_the_budget() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bomb.mcap");
    let fixed = dir.path().join("fixed.mcap");
    for (chunks, mib, pad) in [(20, 60, 0), (10, 60, 0), (10, 24, 0), (10, 4, 4000)] {
        let bytes_per_chunk = mib << 20;
        let (bytes, per_chunk, content) = bomb(chunks, bytes_per_chunk, pad);
        std::fs::write(&path, &bytes).unwrap();
        // The chunk of schemas and channels takes a little of the budget too.
        let content = content as u64;
        let (needle, readable) = if bytes_per_chunk as u64 > MAX_CHUNK_BYTES { ("more than the 33554432", 0) } else { ("budget", ((decompressed_budget(bytes.len() as u64) - 200) / content) as usize) };
        assert!(readable < chunks, "{chunks} × {mib} MiB in {} bytes all fit the budget", bytes.len());
        let (out, peak) = read_under_limits(&path, &fixed).unwrap_or_else(|e| panic!("{chunks} × {mib} MiB: {e}"));
        let log = out.log.unwrap();
        let why = log.recovered.clone().unwrap_or_default();
        assert!(why.contains(needle), "{chunks} × {mib} MiB ({} bytes): {why}", bytes.len());
        let n = log.topics.get("/bomb").map_or(0, |c| c["log_time"].data.len());
        assert_eq!(n, readable * per_chunk, "{chunks} × {mib} MiB: {why}");
        println!("{chunks} chunks × {mib} MiB in {} bytes: {n} messages, peak live memory {:.1} MiB: {why}", bytes.len(), peak as f64 / (1 << 20) as f64);
        if readable == 0 {
            assert!(peak < 4 << 20, "{chunks} × {mib} MiB: {peak} bytes");
        }
        if pad > 0 {
            // The strings are kept, and count against the budget: every one read, and memory
            // within a few times the decompressed bytes the budget allows.
            let text = &log.text["/bomb"]["s"];
            assert!(text.len() == n && text.iter().all(|s| s.len() == pad), "{} strings", text.len());
            assert!((peak as u64) < 3 * decompressed_budget(bytes.len() as u64), "{peak} bytes for a budget of {}", decompressed_budget(bytes.len() as u64));
        }
    }
}

/// A sparse file of 4 GiB holding only the MCAP magic ends at byte 8, at once and in a few KB;
/// so does a real log followed by gigabytes of zeros (after all its rows).
#[test]
fn a_sparse_file_ends_at_the_damage_quickly() {
    let dir = tempfile::tempdir().unwrap();
    let good_path = run_log(dir.path(), 0.3);
    let truth = read_log(&good_path).unwrap();
    let sparse = dir.path().join("sparse.mcap");
    let fixed = dir.path().join("fixed.mcap");
    for head in [mcapgen::MAGIC.to_vec(), std::fs::read(&good_path).unwrap()] {
        let f = std::fs::File::create(&sparse).unwrap();
        std::io::Write::write_all(&mut &f, &head).unwrap();
        f.set_len(4 << 30).unwrap();
        drop(f);
        let start = std::time::Instant::now();
        let (out, peak) = read_under_limits(&sparse, &fixed).unwrap();
        let log = out.log.unwrap();
        let why = log.recovered.clone().expect("read as damaged");
        assert!(start.elapsed() < Duration::from_secs(10), "{:?}", start.elapsed());
        if head.len() == 8 {
            assert!(log.topics.is_empty() && why.contains("byte 8"), "{why}");
            assert!(peak < 1 << 20, "{peak} bytes");
        } else {
            assert_eq!(log.topics, truth.topics, "{why}");
        }
        println!("sparse file after {} bytes: {:?}, peak live memory {} KiB: {why}", head.len(), start.elapsed(), peak >> 10);
    }
}
