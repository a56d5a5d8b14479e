//! Logs that survive every ending, and output paths that cannot destroy a file: the output
//! checks made before a run, write failures (full disk), special scenario files, SIGTERM and
//! SIGKILL mid-run, `chaindyn recover`, topics named after the arms, memory that does not grow
//! with the duration.

use chaindyn_cli::read::read_log;
use chaindyn_cli::scenario::DEFAULT_SCENARIO;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_chaindyn"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// One error line containing every needle, exit 1, nothing on stdout.
fn one_line_error(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one line expected: {err}");
    for n in needles {
        assert!(err.contains(n), "`{n}` not in: {err}");
    }
    assert!(o.stdout.is_empty(), "nothing ran: {}", String::from_utf8_lossy(&o.stdout));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn out_equal_to_the_scenario_is_refused_and_the_scenario_kept() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("same.toml");
    std::fs::write(&file, DEFAULT_SCENARIO).unwrap();
    one_line_error(&run(&["simulate", s(&file), "--out", s(&file)]), &["same.toml", "input"]);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), DEFAULT_SCENARIO);
    // The same file by another name: a relative path from inside the directory, a hard link
    // and a symbolic link.
    let o = bin().current_dir(dir.path()).args(["simulate", s(&file), "--out", "./same.toml"]).output().unwrap();
    one_line_error(&o, &["same.toml"]);
    let link = dir.path().join("link.mcap");
    std::fs::hard_link(&file, &link).unwrap();
    one_line_error(&run(&["simulate", s(&file), "--out", s(&link)]), &["link.mcap", "input"]);
    #[cfg(unix)]
    {
        let sym = dir.path().join("sym.mcap");
        std::os::unix::fs::symlink(&file, &sym).unwrap();
        one_line_error(&run(&["simulate", s(&file), "--out", s(&sym)]), &["sym.mcap", "input"]);
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), DEFAULT_SCENARIO);
    assert!(!dir.path().join("same.toml.partial").exists());
}

#[test]
fn out_equal_to_a_urdf_of_the_scenario_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let urdf = dir.path().join("robot.urdf");
    std::fs::write(&urdf, "<robot name=\"keep\"/>").unwrap();
    let file = dir.path().join("s.toml");
    std::fs::write(&file, DEFAULT_SCENARIO.replacen("model = \"panda\"", "urdf = \"robot.urdf\"", 1)).unwrap();
    one_line_error(&run(&["simulate", s(&file), "--out", s(&urdf)]), &["robot.urdf", "input"]);
    assert_eq!(std::fs::read_to_string(&urdf).unwrap(), "<robot name=\"keep\"/>");
}

#[test]
fn out_as_a_directory_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let d1 = dir.path().join("d1");
    std::fs::create_dir(&d1).unwrap();
    let start = Instant::now();
    one_line_error(&run(&["simulate", "--out", s(&d1)]), &["d1", "directory"]);
    assert!(start.elapsed() < Duration::from_secs(2), "refused before simulating");
    assert!(!dir.path().join("d1.partial").exists());
    let slash = format!("{}/run.mcap/", dir.path().display());
    one_line_error(&run(&["simulate", "--out", &slash]), &["run.mcap/", "directory"]);
    assert!(!dir.path().join("run.mcap").exists() && !dir.path().join("run.mcap.partial").exists());
    // A directory in the way of the temporary file, and a missing parent directory.
    std::fs::create_dir(dir.path().join("x.mcap.partial")).unwrap();
    one_line_error(&run(&["simulate", "--out", s(&dir.path().join("x.mcap"))]), &["x.mcap.partial", "directory"]);
    one_line_error(&run(&["simulate", "--out", s(&dir.path().join("no/such/run.mcap"))]), &["no/such"]);
}

#[cfg(unix)]
#[test]
fn out_dev_null_is_refused_and_stays_a_device() {
    use std::os::unix::fs::FileTypeExt;
    if !Path::new("/dev/null").exists() {
        return;
    }
    one_line_error(&run(&["simulate", "--out", "/dev/null"]), &["/dev/null", "character device"]);
    let meta = std::fs::metadata("/dev/null").unwrap();
    assert!(meta.file_type().is_char_device(), "/dev/null is still a character device");
    assert!(!Path::new("/dev/null.partial").exists());
}

#[cfg(unix)]
#[test]
fn special_scenario_files_are_refused_quickly_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    if Path::new("/dev/zero").exists() {
        let start = Instant::now();
        one_line_error(&run(&["simulate", "/dev/zero", "--out", s(&out)]), &["/dev/zero", "character device"]);
        assert!(start.elapsed() < Duration::from_secs(2));
    }
    let fifo = dir.path().join("fifo.toml");
    if Command::new("mkfifo").arg(&fifo).status().map(|st| st.success()).unwrap_or(false) {
        let start = Instant::now();
        one_line_error(&run(&["simulate", s(&fifo), "--out", s(&out)]), &["fifo.toml", "FIFO"]);
        assert!(start.elapsed() < Duration::from_secs(2), "a FIFO is not opened (which would block)");
    }
    one_line_error(&run(&["simulate", s(dir.path()), "--out", s(&out)]), &["directory"]);
    // Too large: a sparse file beyond the limit.
    let big = dir.path().join("big.toml");
    let f = std::fs::File::create(&big).unwrap();
    f.set_len(chaindyn_cli::MAX_SCENARIO_BYTES + 1).unwrap();
    one_line_error(&run(&["simulate", s(&big), "--out", s(&out)]), &["big.toml", "larger than"]);
    assert!(!out.exists() && !dir.path().join("run.mcap.partial").exists());
}

/// A seekable in-memory file that fails like a full disk once `limit` bytes would be exceeded.
struct FullAfter {
    inner: Cursor<Vec<u8>>,
    limit: u64,
}

impl Write for FullAfter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.inner.position() + buf.len() as u64 > self.limit {
            return Err(std::io::Error::from(std::io::ErrorKind::StorageFull));
        }
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for FullAfter {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

#[test]
fn a_full_disk_is_one_error_naming_the_path() {
    // Full at the start (the header), in the middle of the run and at the summary.
    for limit in [100u64, 200_000, 800_000] {
        let sink = FullAfter { inner: Cursor::new(Vec::new()), limit };
        let e = chaindyn_cli::simulate_to(DEFAULT_SCENARIO, Box::new(sink), Path::new("/virtual/run.mcap")).unwrap_err();
        assert!(e.contains("no space left on device") && e.contains("/virtual/run.mcap"), "{limit}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // Enough room: the run completes.
    let sink = FullAfter { inner: Cursor::new(Vec::new()), limit: 1 << 30 };
    assert_eq!(chaindyn_cli::simulate_to(DEFAULT_SCENARIO, Box::new(sink), Path::new("mem")), Ok(0));
}

#[test]
fn dev_full_as_the_sink_says_no_space_left() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else { return };
    let e = chaindyn_cli::simulate_to(DEFAULT_SCENARIO, Box::new(full), Path::new("/dev/full")).unwrap_err();
    assert!(e.contains("no space left on device") && e.contains("/dev/full"), "{e}");
}

/// Through the command: a write failure (here the file-size limit, `ulimit -f`, with SIGXFSZ
/// ignored so that the write fails instead of killing the process) is one line naming the
/// path, and no `.partial` is left behind.
#[cfg(unix)]
#[test]
fn a_failed_write_removes_the_partial_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let script = format!("trap '' XFSZ; ulimit -f 64; exec '{}' simulate --out '{}'", env!("CARGO_BIN_EXE_chaindyn"), out.display());
    let Ok(o) = Command::new("sh").args(["-c", &script]).output() else { return };
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("run.mcap.partial") && err.contains("cannot write the log"), "{err}");
    assert!(!out.exists() && !dir.path().join("run.mcap.partial").exists(), "no log left behind");
}

fn long_scenario(dir: &Path) -> std::path::PathBuf {
    let file = dir.join("long.toml");
    std::fs::write(&file, DEFAULT_SCENARIO.replace("duration = 4.0", "duration = 600.0")).unwrap();
    file
}

/// Start a long run printing progress lines.
fn start_long(file: &Path, out: &Path) -> Child {
    bin().args(["simulate", s(file), "--out", s(out)]).env("CHAINDYN_PROGRESS_LINES", "1").stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
}

/// Read progress lines until simulated time `t` has passed; the time of the last line read.
fn wait_for(child: &mut Child, t: f64) -> f64 {
    use std::io::BufRead;
    let err = child.stderr.as_mut().unwrap();
    let mut lines = std::io::BufReader::new(err).lines();
    let start = Instant::now();
    loop {
        let line = lines.next().expect("progress line").unwrap();
        let now: f64 = line.trim_start_matches("t = ").trim_end_matches(" s").parse().unwrap_or_else(|_| panic!("not a progress line: {line}"));
        if now >= t {
            return now;
        }
        assert!(start.elapsed() < Duration::from_secs(120), "the run is too slow");
    }
}

fn signal(child: &Child, sig: &str) {
    assert!(Command::new("kill").args([&format!("-{sig}"), &child.id().to_string()]).status().unwrap().success());
}

#[cfg(unix)]
#[test]
fn sigterm_finishes_and_renames_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let mut child = start_long(&long_scenario(dir.path()), &out);
    let t = wait_for(&mut child, 1.0);
    signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(stderr(&o).contains("interrupted at t ="), "{}", stderr(&o));
    assert!(!dir.path().join("run.mcap.partial").exists());
    let log = read_log(&out).unwrap();
    assert_eq!(log.recovered, None, "a finished log");
    let times = &log.topics["/tf"]["log_time"].data;
    assert!(*times.last().unwrap() >= t - 0.011, "logged up to the stop: {} < {t}", times.last().unwrap());
    for (topic, _) in chaindyn_cli::log::TOPICS.iter().filter(|(t, _)| *t != "/scene") {
        assert_eq!(log.topics[*topic]["log_time"].data.len(), times.len(), "{topic}");
    }
}

/// SIGKILL: the `.partial` has no summary or footer; its complete chunks hold every step up
/// to within 1 s of simulated time of the last progress line printed before the kill, and
/// `chaindyn recover` makes a finished log of them.
#[cfg(unix)]
#[test]
fn sigkill_loses_at_most_a_second_and_the_partial_is_recovered() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run.mcap");
    let partial = dir.path().join("run.mcap.partial");
    let mut child = start_long(&long_scenario(dir.path()), &out);
    let seen = wait_for(&mut child, 3.0);
    // Stop it, read the last progress line it printed, then kill it.
    signal(&child, "STOP");
    std::thread::sleep(Duration::from_millis(200));
    signal(&child, "KILL");
    let o = child.wait_with_output().unwrap();
    // The last progress line: the one waited for, or a later one.
    let later = String::from_utf8_lossy(&o.stderr).lines().filter_map(|l| l.trim_start_matches("t = ").trim_end_matches(" s").parse::<f64>().ok()).next_back();
    let last = later.map_or(seen, |t| t.max(seen));
    assert!(!out.exists() && partial.exists());
    let bytes = std::fs::read(&partial).unwrap();
    assert!(mcap::Summary::read(&bytes).is_err() || mcap::Summary::read(&bytes).unwrap().is_none(), "no summary");
    let log = read_log(&partial).unwrap();
    assert!(log.recovered.is_some(), "read as recovered");
    let times = &log.topics["/tf"]["log_time"].data;
    let end = *times.last().unwrap();
    assert!(end >= last - 1.0, "recovered up to t = {end}, last progress t = {last}");
    assert_eq!(log.metadata["chaindyn"]["scenario"], std::fs::read_to_string(dir.path().join("long.toml")).unwrap());
    // Complete rows only: every per-step channel ends at the same message.
    let counts: Vec<usize> = chaindyn_cli::log::TOPICS.iter().filter(|(t, _)| *t != "/scene").map(|(t, _)| log.topics[*t]["log_time"].data.len()).collect();
    assert!(counts.iter().all(|&c| c == counts[0]), "{counts:?}");

    let o = run(&["recover", s(&partial)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("recovered"));
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(!summary.chunk_indexes.is_empty() && !summary.metadata_indexes.is_empty());
    let fixed = read_log(&out).unwrap();
    assert_eq!(fixed.recovered, None);
    assert_eq!(fixed.topics, log.topics);
    assert_eq!(fixed.schemas, log.schemas);
    assert_eq!(fixed.metadata, log.metadata);
    // The finished file is indexed: the summary's message count is every message.
    let n: usize = log.topics.values().map(|c| c["log_time"].data.len()).sum();
    assert_eq!(summary.stats.unwrap().message_count as usize, n);
    // Recovering again refuses to overwrite the input, and a missing input is one line.
    one_line_error(&run(&["recover", s(&out), "--out", s(&out)]), &["run.mcap"]);
    one_line_error(&run(&["recover", s(&dir.path().join("missing.partial"))]), &["missing.partial"]);
}

#[test]
fn recover_refuses_a_file_that_is_not_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap.partial");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    one_line_error(&run(&["recover", s(&junk)]), &["junk.mcap.partial", "not an MCAP file"]);
    assert!(!dir.path().join("junk.mcap").exists() && !dir.path().join("junk.mcap.recovering").exists());
}

#[test]
fn topics_use_the_arm_names() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("named.toml");
    let text = DEFAULT_SCENARIO.replacen("name = \"arm1\"", "name = \"left\"", 1).replacen("name = \"arm2\"", "name = \"right\"", 1).replace("duration = 4.0", "duration = 0.1");
    assert_ne!(text, DEFAULT_SCENARIO.replace("duration = 4.0", "duration = 0.1"), "the names are in the default scenario");
    std::fs::write(&file, text).unwrap();
    let out = dir.path().join("run.mcap");
    let o = run(&["simulate", s(&file), "--out", s(&out), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let log = read_log(&out).unwrap();
    for topic in ["/left/joint_states", "/right/joint_states", "/contact_wrench/left", "/contact_wrench/right"] {
        // 0.1 s at 100 Hz: ten steps' rows and the final state's.
        assert_eq!(log.topics[topic]["log_time"].data.len(), 11, "{topic}");
    }
    for topic in ["/arm1/joint_states", "/arm2/joint_states", "/contact_wrench/arm1", "/contact_wrench/arm2"] {
        assert!(!log.topics.contains_key(topic), "{topic}");
    }
    assert!(log.topics["/tf"].contains_key("transforms.left/panda_link3.translation"));
    // The string fields: joint names, frames, the /limits names with the arm prefix.
    let names = &log.text["/left/joint_states"]["name"];
    assert_eq!((names.width, names.len()), (7, 77));
    assert_eq!(names.iter().take(7).collect::<Vec<_>>(), (1..=7).map(|i| format!("panda_joint{i}")).collect::<Vec<_>>());
    assert!(names.iter().skip(7).eq(names.iter().take(70)), "the same names in every row");
    let limits = &log.text["/limits"]["name"];
    assert_eq!((limits.width, limits.get(0), limits.get(13)), (14, Some("left/panda_joint1"), Some("right/panda_joint7")));
    let child = &log.text["/tf"]["transforms.left/tool.child_frame_id"];
    assert!(child.len() == 11 && child.iter().all(|f| f == "left/tool"));
    assert!(log.text["/tf"]["transforms.left/tool.parent_frame_id"].iter().all(|f| f == "world"));
    assert!(log.text["/contact_wrench/right"]["frame_id"].iter().all(|f| f == "world"));
    for (topic, fields) in &log.text {
        assert!(fields.keys().all(|k| !log.topics[topic].contains_key(k)), "{topic}: a field both numbers and strings");
    }
    assert_eq!(chaindyn_cli::log::topics(&["arm1".into(), "arm2".into()]).iter().map(|(t, s)| (t.as_str(), *s)).collect::<Vec<_>>(), chaindyn_cli::log::TOPICS);
}

/// Peak resident memory (kB) of a run of `duration` s at dt = 0.01 and 100 Hz, polled from
/// /proc while it runs.
#[cfg(target_os = "linux")]
fn peak_kb(dir: &Path, duration: f64) -> u64 {
    let file = dir.join(format!("d{duration}.toml"));
    std::fs::write(&file, DEFAULT_SCENARIO.replace("duration = 4.0", &format!("duration = {duration:.1}")).replace("dt = 0.001", "dt = 0.01")).unwrap();
    let out = dir.join(format!("d{duration}.mcap"));
    let mut child = bin().args(["simulate", s(&file), "--out", s(&out), "--quiet"]).spawn().unwrap();
    let mut peak = 0;
    loop {
        if let Ok(status) = std::fs::read_to_string(format!("/proc/{}/status", child.id())) {
            if let Some(kb) = status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok()) {
                peak = peak.max(kb);
            }
        }
        if let Some(st) = child.try_wait().unwrap() {
            assert!(st.success());
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    peak
}

/// The CLI keeps no full record: 400 s at 100 Hz (40,000 rows, about 30 MB as a record) peaks
/// a little above a 20 s run, by the log's chunk index only (about 1.2 KB per chunk, a chunk
/// per 0.25 s of simulated time: docs/logs.md, "Logs that survive").
#[cfg(target_os = "linux")]
#[test]
fn memory_grows_only_by_the_chunk_index() {
    let dir = tempfile::tempdir().unwrap();
    let short = peak_kb(dir.path(), 20.0);
    let long = peak_kb(dir.path(), 400.0);
    assert!(short > 0 && long > 0);
    let per_second = (long.saturating_sub(short)) as f64 / 380.0;
    println!("peak {short} kB for 20 s, {long} kB for 400 s: {per_second:.2} kB per simulated second");
    assert!(per_second <= 8.0, "peak {long} kB for 400 s against {short} kB for 20 s: {per_second:.2} kB/s");
}

/// SplitMix64: a fixed stream of pseudo-random numbers for the damaged-log cases.
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// A damaged log (bytes flipped, overwritten or cut anywhere, as a failing disk or a copy gone
/// wrong leaves it) is read up to the damage or refused in one line: `read_log` and `recover`
/// never panic, abort on a huge allocation or hang; what `recover` writes is a finished file
/// with the messages `read_log` saw. (A flipped chunk length once asked for 3.7e18 bytes.)
#[test]
fn damaged_logs_are_read_up_to_the_damage_and_recovered_never_crash() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("short.toml");
    let text = DEFAULT_SCENARIO.replacen("duration = 4.0", "duration = 1.0", 1);
    assert_ne!(text, DEFAULT_SCENARIO);
    std::fs::write(&scenario, text).unwrap();
    let good = dir.path().join("good.mcap");
    let o = run(&["simulate", s(&scenario), "--out", s(&good), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&good).unwrap();
    let whole = read_log(&good).unwrap();
    let total: usize = whole.topics.values().map(|c| c["log_time"].data.len()).sum();
    let mut rng = Mix(0x5EED);
    // 100 cases, 3000 with CHAINDYN_LONG=1, any number with CHAINDYN_DAMAGED_LOG_CASES=<n>.
    let cases = crate::fuzz::count("CHAINDYN_DAMAGED_LOG_CASES", 100, 3000) as usize;
    let (mut read, mut refused, mut shorter) = (0, 0, 0);
    for case in 0..cases {
        let mut b = bytes.clone();
        match case % 4 {
            // One to three flipped bytes.
            0 | 1 => {
                for _ in 0..1 + rng.below(3) {
                    let i = rng.below(b.len());
                    b[i] ^= 1 << rng.below(8);
                }
            }
            // A run of bytes overwritten with 0xFF (a length field made huge).
            2 => {
                let i = rng.below(b.len() - 8);
                b[i..i + 8].fill(0xFF);
            }
            // Cut anywhere, then one byte flipped.
            _ => {
                b.truncate(1 + rng.below(b.len() - 1));
                let i = rng.below(b.len());
                b[i] ^= 0x80;
            }
        }
        let damaged = dir.path().join("damaged.mcap.partial");
        std::fs::write(&damaged, &b).unwrap();
        match read_log(&damaged) {
            Ok(log) => {
                read += 1;
                let n: usize = log.topics.values().map(|c| c["log_time"].data.len()).sum();
                if n < total {
                    shorter += 1;
                }
                let fixed = dir.path().join("fixed.mcap");
                let _ = std::fs::remove_file(&fixed);
                match chaindyn_cli::read::recover(&damaged, &fixed) {
                    Ok(done) => {
                        let again = read_log(&fixed).unwrap_or_else(|e| panic!("case {case}: the recovered file does not read: {e}"));
                        assert_eq!(again.recovered, None, "case {case}: the recovered file is not finished");
                        assert_eq!(done.messages, n, "case {case}");
                    }
                    Err(e) => assert!(!e.contains('\n'), "case {case}: {e}"),
                }
            }
            Err(e) => {
                refused += 1;
                assert!(!e.contains('\n'), "case {case}: {e}");
            }
        }
    }
    println!("damaged logs: {cases} cases, {read} read ({shorter} short of the whole log), {refused} refused");
    assert!(read > cases / 4 && shorter > 0, "{read} read, {shorter} shorter, {refused} refused");
}

#[test]
fn read_log_refuses_special_files_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (path, kind) in [(Path::new("/dev/zero"), "character device"), (dir.path(), "directory")] {
        let e = read_log(path).unwrap_err();
        assert!(e.contains(kind) && e.contains("not a log file") && !e.contains('\n'), "{e}");
    }
}

#[test]
fn a_symbolic_link_in_place_of_the_temporary_log_is_refused_and_its_target_kept() {
    let dir = tempfile::tempdir().unwrap();
    let precious = dir.path().join("precious.txt");
    std::fs::write(&precious, "keep me").unwrap();
    let out = dir.path().join("victim.mcap");
    std::os::unix::fs::symlink(&precious, dir.path().join("victim.mcap.partial")).unwrap();
    let o = run(&["simulate", "--out", s(&out), "--quiet"]);
    one_line_error(&o, &["victim.mcap.partial", "symbolic link"]);
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "keep me");
    assert!(!out.exists());
}

use crate::mcapgen;

/// Every column of `log`, of numbers or strings, is the start of the same column of `truth`.
fn assert_prefix(log: &chaindyn_cli::read::Log, truth: &chaindyn_cli::read::Log, what: &str) {
    for (topic, fields) in &log.topics {
        for (name, col) in fields {
            let t = &truth.topics[topic][name];
            assert!(col.data.len() <= t.data.len() && col.data[..] == t.data[..col.data.len()], "{what}: {topic} {name} is not a prefix of the log's rows");
        }
    }
    for (topic, fields) in &log.text {
        for (name, col) in fields {
            let t = &truth.text[topic][name];
            assert!(col.len() <= t.len() && col.iter().eq(t.iter().take(col.len())), "{what}: {topic} {name} is not a prefix of the log's strings");
        }
    }
}

/// One bit flipped in the opcode of chunk 9 of the default run's 17 (Chunk → Footer among
/// the eight flips) once cut the log short silently: each flip is now damage, read up to that
/// chunk with `recovered` set, and `recover` says it recovered (not copied) the input.
#[test]
fn a_flipped_chunk_opcode_is_damage_not_a_complete_log() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.mcap");
    let o = run(&["simulate", "--out", s(&good), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&good).unwrap();
    let truth = read_log(&good).unwrap();
    assert_eq!(truth.recovered, None);
    let chunks: Vec<_> = mcapgen::records(&bytes).into_iter().filter(|r| r.opcode == mcapgen::op::CHUNK).collect();
    assert_eq!(chunks.len(), 17, "the default run's chunks");
    let total = truth.topics["/tf"]["log_time"].data.len();
    let partial = dir.path().join("flipped.mcap.partial");
    for bit in 0..8 {
        let mut b = bytes.clone();
        b[chunks[8].start] ^= 1 << bit;
        std::fs::write(&partial, &b).unwrap();
        let log = read_log(&partial).unwrap();
        let what = format!("opcode {:#04x}", b[chunks[8].start]);
        assert!(log.recovered.is_some(), "{what}: read as complete");
        assert_prefix(&log, &truth, &what);
        let n = log.topics["/tf"]["log_time"].data.len();
        assert!(n < total, "{what}: {n} of {total} rows");
        if b[chunks[8].start] == mcapgen::op::FOOTER {
            let out = dir.path().join("fixed.mcap");
            let o = run(&["recover", s(&partial), "--out", s(&out)]);
            assert!(o.status.success(), "{}", stderr(&o));
            let said = String::from_utf8_lossy(&o.stdout);
            assert!(said.starts_with("recovered "), "{said}");
            assert_eq!(read_log(&out).unwrap().topics["/tf"]["log_time"].data.len(), n);
        }
    }
}

/// Run `chaindyn ARGS` with its address space capped (`prlimit --as`) and a time limit;
/// `None` where prlimit or timeout is missing.
#[cfg(target_os = "linux")]
fn run_capped(bytes: u64, seconds: u32, args: &[&str]) -> Option<Output> {
    let ok = |c: &str| Command::new(c).arg("--version").output().is_ok_and(|o| o.status.success());
    if !ok("prlimit") || !ok("timeout") {
        return None;
    }
    let mut cmd = Command::new("timeout");
    cmd.args([format!("{seconds}"), "prlimit".into(), format!("--as={bytes}"), "--".into(), env!("CARGO_BIN_EXE_chaindyn").into()]).args(args);
    Some(cmd.output().unwrap())
}

/// `chaindyn recover` streams the file: a sparse 4 GiB file with only the MCAP magic ends at
/// once at byte 8 in 256 MiB of address space, and a compression bomb (20 chunks of 60 MiB
/// decompressed in a few hundred KB) stops at its first chunk instead of aborting.
#[cfg(target_os = "linux")]
#[test]
fn recover_streams_a_sparse_file_and_stops_a_bomb_in_little_memory() {
    let dir = tempfile::tempdir().unwrap();
    let sparse = dir.path().join("sparse.mcap.partial");
    let f = std::fs::File::create(&sparse).unwrap();
    (&f).write_all(mcapgen::MAGIC).unwrap();
    f.set_len(4 << 30).unwrap();
    drop(f);
    let out = dir.path().join("sparse.mcap");
    let start = Instant::now();
    let Some(o) = run_capped(256 << 20, 20, &["recover", s(&sparse), "--out", s(&out)]) else { return };
    assert!(o.status.success(), "{:?}: {}", o.status, stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.starts_with("recovered 0 messages"), "{said}");
    assert!(start.elapsed() < Duration::from_secs(10), "{:?}", start.elapsed());

    let msg = mcapgen::message(1, 0, 1_000_000, br#"{"x":1.0}"#);
    let chunk = mcapgen::chunk(&mcapgen::repeated(&msg, 60 << 20));
    let mut bomb = mcapgen::start("/bomb");
    for _ in 0..20 {
        bomb.extend_from_slice(&chunk);
    }
    let path = dir.path().join("bomb.mcap.partial");
    std::fs::write(&path, &bomb).unwrap();
    let out = dir.path().join("bomb.mcap");
    let Some(o) = run_capped(256 << 20, 20, &["recover", s(&path), "--out", s(&out)]) else { return };
    assert!(o.status.success(), "{:?}: {}", o.status, stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("recovered 0 messages"), "{}", String::from_utf8_lossy(&o.stdout));
}
