//! A mutation fuzzer on stable Rust: the cargo-fuzz target's body (`common/fuzz_body.rs`)
//! on inputs made by mutating the shipped models, with panics caught, a time limit per
//! input, and a sample of the inputs also given to the `qcar` binary (`qcar check
//! --diagnostic-format short`), which must exit 0, 1 or 2 with every location in its file.
//!
//! `cargo test` runs a short campaign with a fixed seed. The long run, the environment
//! variables that steer it, where failures go and how to replay them: `fuzz/README.md`.

mod common;

use common::fuzz_body::{Outcome, exercise};
use common::networks::Rng;
use std::collections::{HashMap, HashSet};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The seed of the run on every submission (as `PROPTEST_RNG_SEED` in `.ci/run`).
const CI_SEED: u64 = 20261214;
/// Inputs of the run on every submission: about 30 s in a debug build on 2 cores.
const CI_INPUTS: u64 = 5000;

/// Words and fragments of the language that mutations insert.
const DICTIONARY: &[&str] = &[
    "model",
    "param",
    "let",
    "input",
    "force",
    "at",
    "node",
    "mass",
    "point",
    "spring",
    "damper",
    "inerter",
    "lever",
    "output",
    "sweep",
    "case",
    "component",
    "use",
    "for",
    "in",
    "import",
    "vel(",
    "acc(",
    "force(",
    "sqrt(",
    "abs(",
    "exp(",
    "ln(",
    "sin(",
    "cos(",
    "min(",
    "max(",
    "ground",
    "pi",
    "k =",
    "c =",
    "b =",
    "loss =",
    "ratio =",
    "mass =",
    "=",
    ",",
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    "[i]",
    "[i-1]",
    "[0]",
    "[1e12]",
    ".",
    "..",
    "+",
    "-",
    "*",
    "/",
    "^",
    "\n",
    ";",
    "#",
    "\"",
    "\\\n",
    "0",
    "1",
    "-1",
    "0.5",
    ".5",
    "1e308",
    "1e-308",
    "1e400",
    "5.",
    "3.3",
    "kg",
    "g",
    "t",
    "kN/m",
    "N/m",
    "N*s/m",
    "kN*s/m",
    "Hz",
    "kHz",
    "rpm",
    "rad/s",
    "kg*m^2",
    "m",
    "mm",
    "s",
    "rad",
    "deg",
    "points",
    "log",
    "lin",
    "x",
    "y",
    "body",
    "road",
    "a.b",
    "tire.m[1]",
    "tire.s[3]",
    "é",
    "\u{0}",
    "\u{feff}",
    "\r\n",
    "\t",
    "  ",
    "for i in 1 .. 3 {",
    "for j in 1 .. 0 {",
    "component c (a, b = 1) (p, q) {",
    "use c u (a = 2) (x, ground)",
    "use chain ch (n = 3, m_total = 1 kg, k_total = 1 kN/m) (road, ground)",
    "import \"../lib/tires.qcar\"",
    "case alt { ms = 1 kg }",
    "sweep 1 Hz .. 10 Hz, 5 points",
    "output o = ",
    "mass z = 1 kg at ",
    "point p = ",
];

/// Replacements for a number.
const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "1e308",
    "-1e308",
    "1e-308",
    "1e400",
    "1e-400",
    "9e18",
    "18446744073709551616",
    "99999999999",
    "0.0000001",
    "-5",
    "1e12",
    "1e13",
    "4294967296",
    "2147483648",
    "0.5",
];

struct Config {
    seed: u64,
    /// Stop after this many inputs...
    inputs: u64,
    /// ... or after this long, whichever comes first.
    seconds: f64,
    /// Every `cli_every`-th input also goes through the binary (0: none).
    cli_every: u64,
    timeout: Duration,
    artifacts: PathBuf,
    /// Where inputs with a new outcome are written, if anywhere (the long run's corpus).
    corpus: Option<PathBuf>,
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v}: not a valid value")),
        Err(_) => default,
    }
}

impl Config {
    fn from_env() -> Config {
        let root = common::repo_root();
        Config {
            seed: env_or("QCAR_FUZZ_SEED", CI_SEED),
            inputs: env_or("QCAR_FUZZ_INPUTS", CI_INPUTS),
            seconds: env_or("QCAR_FUZZ_SECONDS", f64::INFINITY),
            cli_every: env_or("QCAR_FUZZ_CLI_EVERY", 30),
            timeout: Duration::from_secs_f64(env_or("QCAR_FUZZ_TIMEOUT", 20.0)),
            artifacts: std::env::var_os("QCAR_FUZZ_ARTIFACTS")
                .map_or_else(|| root.join("fuzz/artifacts"), PathBuf::from),
            corpus: std::env::var_os("QCAR_FUZZ_CORPUS").map(PathBuf::from),
        }
    }
}

/// The path an input is compiled as: next to the paper's models, so that
/// `import "../lib/tires.qcar"` resolves.
fn as_path() -> PathBuf {
    common::repo_root().join("models/paper/fuzz_input.qcar")
}

/// Every `.qcar` under the seed directories (and the corpus of a long run), sorted.
fn seeds(extra: Option<&Path>) -> Vec<Vec<u8>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "qcar") {
                out.push(p);
            }
        }
    }
    let root = common::repo_root();
    let mut paths = Vec::new();
    for dir in [
        "fuzz/corpus_seed",
        "fuzz/regressions",
        "models",
        "examples",
        "tests/data",
    ] {
        walk(&root.join(dir), &mut paths);
    }
    if let Some(dir) = extra {
        walk(dir, &mut paths);
    }
    paths.sort();
    let mut texts: Vec<Vec<u8>> = paths
        .iter()
        .filter_map(|p| std::fs::read(p).ok())
        .filter(|t| t.len() <= 64 << 10)
        .collect();
    texts.dedup();
    texts
}

fn below_len(rng: &mut Rng, n: usize) -> usize {
    rng.below(n + 1)
}

/// A byte range of one line of `s` (the line holding a random byte).
fn random_line(s: &[u8], rng: &mut Rng) -> std::ops::Range<usize> {
    let at = below_len(rng, s.len()).min(s.len().saturating_sub(1));
    let start = s[..at]
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let end = s[at..]
        .iter()
        .position(|&b| b == b'\n')
        .map_or(s.len(), |i| at + i + 1);
    start..end.max(start)
}

/// The ranges of the identifiers and of the numbers in `s`.
fn tokens(s: &[u8]) -> (Vec<std::ops::Range<usize>>, Vec<std::ops::Range<usize>>) {
    let (mut names, mut numbers) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < s.len() {
        let c = s[i];
        let start = i;
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < s.len() && (s[i].is_ascii_alphanumeric() || s[i] == b'_') {
                i += 1;
            }
            names.push(start..i);
        } else if c.is_ascii_digit() {
            while i < s.len() && (s[i].is_ascii_alphanumeric() || s[i] == b'.') {
                i += 1;
            }
            numbers.push(start..i);
        } else {
            i += 1;
        }
    }
    (names, numbers)
}

/// One random edit of `s`; `pool` gives material to splice from.
fn mutate(s: &mut Vec<u8>, pool: &[Vec<u8>], rng: &mut Rng) {
    let n = s.len();
    match rng.below(14) {
        // A byte: flipped, replaced by a printable one or by any byte.
        0 if n > 0 => {
            let i = rng.below(n);
            s[i] = match rng.below(3) {
                0 => s[i] ^ (1 << rng.below(8)),
                1 => {
                    let printable = b" \n(){}[],.=+-*/^#\"\\;:0123456789aekmxz_";
                    printable[rng.below(printable.len())]
                }
                _ => rng.next() as u8,
            };
        }
        // A span deleted.
        1 if n > 0 => {
            let i = rng.below(n);
            let j = (i + 1 + rng.below(16)).min(n);
            s.drain(i..j);
        }
        // A word of the language inserted.
        2 | 3 => {
            let i = below_len(rng, n);
            let w = DICTIONARY[rng.below(DICTIONARY.len())].as_bytes();
            s.splice(i..i, w.iter().copied());
        }
        // A line duplicated, deleted, or moved.
        4 if n > 0 => {
            let r = random_line(s, rng);
            let line: Vec<u8> = s[r.clone()].to_vec();
            match rng.below(3) {
                0 => {
                    s.splice(r.start..r.start, line);
                }
                1 => {
                    s.drain(r);
                }
                _ => {
                    s.drain(r);
                    let i = below_len(rng, s.len());
                    s.splice(i..i, line);
                }
            }
        }
        // A line of another input spliced in.
        5 if !pool.is_empty() => {
            let other = &pool[rng.below(pool.len())];
            if !other.is_empty() {
                let r = random_line(other, rng);
                let i = below_len(rng, n);
                s.splice(i..i, other[r].iter().copied());
            }
        }
        // Truncated.
        6 if n > 0 => s.truncate(rng.below(n)),
        // A number replaced by an extreme one.
        7 => {
            let (_, numbers) = tokens(s);
            if !numbers.is_empty() {
                let r = numbers[rng.below(numbers.len())].clone();
                s.splice(r, NUMBERS[rng.below(NUMBERS.len())].bytes());
            }
        }
        // A name replaced by another of the file, or made long.
        8 => {
            let (names, _) = tokens(s);
            if !names.is_empty() {
                let r = names[rng.below(names.len())].clone();
                let new: Vec<u8> = if rng.chance(0.7) {
                    s[names[rng.below(names.len())].clone()].to_vec()
                } else {
                    let len = [300, 5000, 70_000][rng.below(3)];
                    vec![b'n'; len]
                };
                s.splice(r, new);
            }
        }
        // An expression nested deeply: parentheses, signs or powers around a number.
        9 => {
            let (_, numbers) = tokens(s);
            if !numbers.is_empty() {
                let r = numbers[rng.below(numbers.len())].clone();
                let depth = [10, 255, 256, 257, 300, 5000][rng.below(6)];
                let inner = String::from_utf8_lossy(&s[r.clone()]).into_owned();
                let wrapped = match rng.below(3) {
                    0 => format!("{}{inner}{}", "(".repeat(depth), ")".repeat(depth)),
                    1 => format!("{}{inner}", "-".repeat(depth)),
                    _ => format!("{inner}{}", "^1".repeat(depth)),
                };
                s.splice(r, wrapped.into_bytes());
            }
        }
        // A line wrapped in nested loops, components or cases.
        10 if n > 0 => {
            let r = random_line(s, rng);
            let line = String::from_utf8_lossy(&s[r.clone()]).into_owned();
            let depth = [1, 2, 63, 64, 65][rng.below(5)];
            // Loops that run more than once only a few deep: 3^64 statements is a model
            // too big to expand, which the elaborator refuses only once it has produced
            // 20 million of them (a hang by this driver's time limit; see fuzz/README.md).
            let runs = if depth <= 3 { 1 + rng.below(3) } else { 1 };
            let (open, close) = match rng.below(3) {
                0 => (format!("for i{{}} in 1 .. {runs} {{\n"), "}\n"),
                1 => ("component w{} (x) (p) {\n".to_string(), "}\n"),
                _ => ("case c{} {\n".to_string(), "}\n"),
            };
            let mut text = String::new();
            for d in 0..depth {
                text.push_str(&open.replace("{}", &d.to_string()));
            }
            text.push_str(&line);
            text.push('\n');
            text.push_str(&close.repeat(depth));
            s.splice(r, text.into_bytes());
        }
        // A span repeated many times.
        11 if n > 0 => {
            let i = rng.below(n);
            let j = (i + 1 + rng.below(24)).min(n);
            let piece = s[i..j].to_vec();
            let times = [2, 10, 1000][rng.below(3)];
            s.splice(i..i, piece.repeat(times));
        }
        // Loop bounds made big (counted before expansion, or refused).
        12 => {
            // On the bytes: a lossy text of a file that is not UTF-8 has other offsets.
            if let Some(at) = s.windows(4).position(|w| w == b" .. ") {
                // Past the statement cap (refused at once), past the index range, odd
                // ones; not 1e6 .. 2e7, which are valid models too big for a debug build
                // to expand within the time limit (the long run in release finds those).
                let bound = ["1e3", "1e4", "3e7", "1e13", "-1e12", "0.5", "1e-308"][rng.below(7)];
                let end = s[at + 4..]
                    .iter()
                    .position(|&b| b == b' ' || b == b'{')
                    .map_or(s.len(), |k| at + 4 + k);
                s.splice(at + 4..end, bound.bytes());
            }
        }
        // Two inputs crossed over: the head of this one, the tail of another.
        _ if !pool.is_empty() => {
            let other = &pool[rng.below(pool.len())];
            let i = below_len(rng, n);
            let j = below_len(rng, other.len());
            s.truncate(i);
            s.extend_from_slice(&other[j..]);
        }
        _ => {}
    }
    // Keep inputs small enough to run many of them.
    s.truncate(256 << 10);
}

/// What went wrong with one input.
#[derive(Debug, Clone)]
enum Failure {
    Panic(String),
    Wrong(String),
    Hang,
    Cli(String),
}

impl Failure {
    fn kind(&self) -> &'static str {
        match self {
            Failure::Panic(_) => "panic",
            Failure::Wrong(_) => "wrong",
            Failure::Hang => "hang",
            Failure::Cli(_) => "cli",
        }
    }
}

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// Panics in the fuzz body are recorded, not printed: a campaign may see thousands.
fn quiet_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if std::thread::current().name() == Some("fuzz-worker") {
                let text = format!("{info}");
                LAST_PANIC.with(|p| *p.borrow_mut() = text);
            } else {
                default(info);
            }
        }));
    });
}

/// The body on one input, in this thread, panics caught.
fn run_body(input: &[u8]) -> Result<Outcome, Failure> {
    let source = String::from_utf8_lossy(input);
    match catch_unwind(AssertUnwindSafe(|| exercise(&source, &as_path()))) {
        Ok(Ok(outcome)) => Ok(outcome),
        Ok(Err(why)) => Err(Failure::Wrong(why)),
        Err(_) => Err(Failure::Panic(LAST_PANIC.with(|p| p.borrow().clone()))),
    }
}

/// A thread that runs the body on the inputs it is sent, so that the campaign can give up
/// on one that takes too long.
struct Worker {
    send: mpsc::Sender<Vec<u8>>,
    recv: mpsc::Receiver<Result<Outcome, Failure>>,
}

impl Worker {
    fn start() -> Worker {
        let (send, inputs) = mpsc::channel::<Vec<u8>>();
        let (results, recv) = mpsc::channel();
        std::thread::Builder::new()
            .name("fuzz-worker".into())
            .stack_size(64 << 20)
            .spawn(move || {
                for input in inputs {
                    if results.send(run_body(&input)).is_err() {
                        break;
                    }
                }
            })
            .unwrap();
        Worker { send, recv }
    }

    fn run(&self, input: &[u8], timeout: Duration) -> Result<Outcome, Failure> {
        self.send.send(input.to_vec()).unwrap();
        self.recv
            .recv_timeout(timeout)
            .unwrap_or(Err(Failure::Hang))
    }
}

/// Runs `qcar check --diagnostic-format short` on the input, written as a file in a copy
/// of the models' layout (so its imports resolve); `Err` says what went wrong.
fn run_cli(input: &[u8], dir: &Path, timeout: Duration) -> Result<(), String> {
    let path = dir.join("paper/fuzz_input.qcar");
    std::fs::write(&path, input).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_qcar"))
        .args(["check", "--diagnostic-format", "short"])
        .arg(&path)
        .env("NO_COLOR", "1")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut buf = Vec::new();
        std::io::Read::read_to_end(&mut { stderr }, &mut buf).ok();
        buf
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > timeout {
            child.kill().ok();
            child.wait().ok();
            return Err(format!("qcar check ran for more than {timeout:?}"));
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let stderr = String::from_utf8_lossy(&reader.join().unwrap()).into_owned();
    match status.code() {
        Some(0..=2) => {}
        Some(code) => return Err(format!("qcar check exited {code}:\n{stderr}")),
        None => return Err(format!("qcar check died of a signal ({status}):\n{stderr}")),
    }
    check_short_locations(&stderr, &path.to_string_lossy(), input)
}

/// Every line of `stderr` that names the file is `FILE:LINE:COL: severity: message`, with
/// the line and column in the file.
fn check_short_locations(stderr: &str, name: &str, input: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(input);
    let lines: Vec<&str> = text.split('\n').collect();
    for line in stderr.lines() {
        let Some(at) = line.find(name) else { continue };
        if at != 0 {
            return Err(format!(
                "a short diagnostic not in the form FILE:LINE:COL: {line}"
            ));
        }
        let rest = &line[name.len()..];
        let mut parts = rest.splitn(4, ':');
        let (_, l, c, tail) = (parts.next(), parts.next(), parts.next(), parts.next());
        let (Some(Ok(l)), Some(Ok(c)), Some(tail)) =
            (l.map(str::parse::<usize>), c.map(str::parse::<usize>), tail)
        else {
            return Err(format!(
                "a short diagnostic not in the form FILE:LINE:COL: {line}"
            ));
        };
        if !(tail.starts_with(" error: ") || tail.starts_with(" warning: ")) {
            return Err(format!("a short diagnostic with no severity: {line}"));
        }
        let in_file = l >= 1 && l <= lines.len() && c >= 1 && c <= lines[l - 1].chars().count() + 1;
        if !in_file {
            return Err(format!("out-of-file location {l}:{c}: {line}"));
        }
    }
    Ok(())
}

/// The smallest input found that still fails the same way (a few hundred tries at most):
/// lines removed in chunks, then bytes.
fn minimise(input: &[u8], fails: &mut dyn FnMut(&[u8]) -> bool) -> Vec<u8> {
    let mut best = input.to_vec();
    let mut tries = 0;
    for unit_is_line in [true, false] {
        let mut chunk = (best.len() / 2).max(1);
        loop {
            let pieces: Vec<std::ops::Range<usize>> = if unit_is_line {
                let mut v = Vec::new();
                let mut start = 0;
                for (i, &b) in best.iter().enumerate() {
                    if b == b'\n' {
                        v.push(start..i + 1);
                        start = i + 1;
                    }
                }
                if start < best.len() {
                    v.push(start..best.len());
                }
                v.chunks(chunk.min(v.len().max(1)))
                    .map(|c| c[0].start..c[c.len() - 1].end)
                    .collect()
            } else {
                (0..best.len())
                    .step_by(chunk)
                    .map(|i| i..(i + chunk).min(best.len()))
                    .collect()
            };
            let mut removed = false;
            for r in pieces.iter().rev() {
                if tries >= 400 {
                    return best;
                }
                tries += 1;
                let mut candidate = best.clone();
                if r.end > candidate.len() {
                    continue;
                }
                candidate.drain(r.clone());
                if fails(&candidate) {
                    best = candidate;
                    removed = true;
                }
            }
            if !removed {
                if chunk == 1 {
                    break;
                }
                chunk /= 2;
            }
        }
    }
    best
}

fn hash(bytes: &[u8]) -> u64 {
    // FNV-1a: a stable name for an artifact.
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// A directory laid out like `models/` (the input goes in `paper/`, the tire library in
/// `lib/`), for the binary.
fn cli_dir() -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir =
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz-{}-{n}", std::process::id()));
    std::fs::create_dir_all(dir.join("paper")).unwrap();
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    std::fs::copy(
        common::repo_root().join("models/lib/tires.qcar"),
        dir.join("lib/tires.qcar"),
    )
    .unwrap();
    dir
}

/// The campaign: returns the failures found, each saved (minimised) under `artifacts`.
fn campaign(config: &Config) -> Vec<(Failure, PathBuf)> {
    quiet_panics();
    let mut pool = seeds(config.corpus.as_deref());
    assert!(pool.len() > 50, "the seed corpus is missing");
    let n_seeds = pool.len();
    let mut rng = Rng(config.seed);
    let mut worker = Worker::start();
    let dir = cli_dir();
    let mut seen: HashSet<Outcome> = HashSet::new();
    let mut failures: Vec<(Failure, PathBuf)> = Vec::new();
    let mut kinds: HashMap<String, usize> = HashMap::new();
    let start = Instant::now();
    let mut count = 0u64;
    // The seeds themselves first, then mutants of the growing pool.
    while count < config.inputs && start.elapsed().as_secs_f64() < config.seconds {
        let input = if (count as usize) < n_seeds {
            pool[count as usize].clone()
        } else {
            let mut s = pool[rng.below(pool.len())].clone();
            for _ in 0..1 + rng.below(4) {
                mutate(&mut s, &pool, &mut rng);
            }
            s
        };
        count += 1;
        let mut result = worker.run(&input, config.timeout).map(Some);
        if result.is_ok()
            && config.cli_every > 0
            && count.is_multiple_of(config.cli_every)
            && let Err(why) = run_cli(&input, &dir, config.timeout)
        {
            result = Err(Failure::Cli(why));
        }
        match result {
            Ok(Some(outcome)) => {
                if seen.insert(outcome) && pool.len() < 5000 {
                    if let Some(corpus) = &config.corpus {
                        std::fs::create_dir_all(corpus).unwrap();
                        let name = format!("{:016x}.qcar", hash(&input));
                        std::fs::write(corpus.join(name), &input).unwrap();
                    }
                    pool.push(input);
                }
            }
            Ok(None) => {}
            Err(failure) => {
                let hang = matches!(failure, Failure::Hang);
                let key = format!(
                    "{}:{}",
                    failure.kind(),
                    match &failure {
                        // One artifact per message, whatever its numbers and places.
                        Failure::Panic(m) | Failure::Wrong(m) | Failure::Cli(m) => m
                            .lines()
                            .next()
                            .unwrap_or("")
                            .replace(|c: char| c.is_ascii_digit(), ""),
                        Failure::Hang => String::new(),
                    }
                );
                let first = kinds.entry(key).or_insert(0);
                *first += 1;
                if *first == 1 {
                    let small = if hang {
                        input.clone()
                    } else {
                        let kind = failure.kind();
                        minimise(&input, &mut |candidate| {
                            let r = if kind == "cli" {
                                run_cli(candidate, &dir, config.timeout).map_err(Failure::Cli)
                            } else {
                                worker.run(candidate, config.timeout).map(|_| ())
                            };
                            matches!(r, Err(f) if f.kind() == kind)
                        })
                    };
                    std::fs::create_dir_all(&config.artifacts).unwrap();
                    let path = config.artifacts.join(format!(
                        "{}-{:016x}.qcar",
                        failure.kind(),
                        hash(&small)
                    ));
                    std::fs::write(&path, &small).unwrap();
                    eprintln!("fuzz: {failure:?}\n  saved as {}", path.display());
                    failures.push((failure, path));
                }
                if hang {
                    // The worker is still busy with the input: leave it, start another.
                    worker = Worker::start();
                }
                if failures.len() >= 20 || hang {
                    break;
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    eprintln!(
        "fuzz: {count} inputs in {:.1} s (seed {}), {} kept, {} distinct outcomes, {} failures",
        start.elapsed().as_secs_f64(),
        config.seed,
        pool.len() - n_seeds,
        seen.len(),
        failures.len()
    );
    failures
}

/// The run on every submission: a fixed seed and a fixed number of inputs, so a failure
/// names an input that the same command finds again.
#[test]
fn fuzz_campaign_finds_no_panic_hang_or_bad_location() {
    let config = Config::from_env();
    let failures = campaign(&config);
    assert!(
        failures.is_empty(),
        "the fuzzer failed on {} input(s), saved (minimised) under {}:\n{}",
        failures.len(),
        config.artifacts.display(),
        failures
            .iter()
            .map(|(f, p)| format!("- {}: {f:?}", p.display()))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// Every input a campaign found and that was fixed stays fixed (`fuzz/regressions/`), and
/// `QCAR_FUZZ_REPLAY=FILE_OR_DIR` replays saved artifacts through the body and the binary.
#[test]
fn fuzz_regressions_pass() {
    let root = common::repo_root();
    let mut paths: Vec<PathBuf> = Vec::new();
    let mut add = |p: PathBuf| {
        if p.is_dir() {
            for e in std::fs::read_dir(&p).unwrap().flatten() {
                paths.push(e.path());
            }
        } else {
            paths.push(p);
        }
    };
    add(root.join("fuzz/regressions"));
    if let Some(p) = std::env::var_os("QCAR_FUZZ_REPLAY") {
        add(PathBuf::from(p));
    }
    paths.sort();
    assert!(!paths.is_empty(), "fuzz/regressions is empty");
    quiet_panics();
    let worker = Worker::start();
    let dir = cli_dir();
    let mut bad = Vec::new();
    for path in &paths {
        let input = std::fs::read(path).unwrap();
        if let Err(f) = worker.run(&input, Duration::from_secs(60)) {
            bad.push(format!("{}: {f:?}", path.display()));
            if matches!(f, Failure::Hang) {
                break;
            }
            continue;
        }
        if let Err(why) = run_cli(&input, &dir, Duration::from_secs(60)) {
            bad.push(format!("{}: {why}", path.display()));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
