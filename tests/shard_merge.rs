//! `--shard` and `qcar merge`, run as the binary: the shards of `frf` and `sweep` (CSV and
//! JSON, K/N and as Slurm and Kubernetes array jobs set them) merge to exactly the bytes
//! of the unsharded command, in whatever order the files are given; a missing, repeated
//! or foreign shard is refused with exit 2 and says which.

mod cli;

use cli::{root, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const PAPER: &str = "models/paper/antiresonant_5dof.qcar";
const CHAIN: &str = "models/tire/quarter_car_chain_tire.qcar";

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_qcar"));
    c.args(args).current_dir(root()).env("NO_COLOR", "1");
    for var in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_STEP",
        "SLURM_ARRAY_TASK_COUNT",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(var);
    }
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("the qcar binary runs")
}

fn ok(args: &[&str], env: &[(&str, &str)]) {
    let out = run(args, env);
    assert!(out.status.success(), "{args:?}: {}", stderr(&out));
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qcar-shard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes the whole job and its `n` shards; returns (whole, shards in order 1..n).
fn job(d: &Path, base: &[&str], ext: &str, n: usize) -> (PathBuf, Vec<PathBuf>) {
    let whole = d.join(format!("whole.{ext}"));
    let mut args = base.to_vec();
    args.extend(["-o", s(&whole)]);
    ok(&args, &[]);
    let shards: Vec<PathBuf> = (1..=n)
        .map(|k| {
            let file = d.join(format!("shard{k}.{ext}"));
            let spec = format!("{k}/{n}");
            let mut args = base.to_vec();
            args.extend(["--shard", &spec, "-o", s(&file)]);
            ok(&args, &[]);
            file
        })
        .collect();
    (whole, shards)
}

/// Merges `files` (in the order given) into `out`.
fn merge(files: &[&PathBuf], out: &Path) -> Output {
    let mut args = vec!["merge"];
    args.extend(files.iter().map(|f| s(f)));
    args.extend(["-o", s(out)]);
    run(&args, &[])
}

fn assert_same(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(
        x == y,
        "{} and {} differ ({} and {} bytes)",
        a.display(),
        b.display(),
        x.len(),
        y.len()
    );
}

fn refused(out: &Output, says: &str) {
    assert_eq!(out.status.code(), Some(2), "{}", stderr(out));
    assert!(stderr(out).contains(says), "{}", stderr(out));
}

#[test]
fn frf_shards_merge_to_the_whole_sweep() {
    for (ext, format) in [("csv", "csv"), ("json", "json")] {
        for (model, points, n) in [(PAPER, "203", 4), (CHAIN, "50", 3)] {
            let d = dir(&format!("frf-{ext}-{n}"));
            let base = [
                "frf", model, "--points", points, "--format", format, "--set", "N=40",
            ];
            let base: Vec<&str> = if model == PAPER {
                base[..6].to_vec()
            } else {
                base.to_vec()
            };
            let (whole, shards) = job(&d, &base, ext, n);
            let merged = d.join(format!("merged.{ext}"));
            // Out of order on purpose.
            let mut order: Vec<&PathBuf> = shards.iter().rev().collect();
            order.rotate_left(1);
            let out = merge(&order, &merged);
            assert!(out.status.success(), "{}", stderr(&out));
            assert_same(&whole, &merged);
            // A lost middle shard is seen, in CSV (the grid's step) as in JSON.
            let lost: Vec<&PathBuf> = shards
                .iter()
                .filter(|f| !f.ends_with(format!("shard2.{ext}")))
                .collect();
            let out = merge(&lost, &d.join(format!("bad.{ext}")));
            refused(&out, "missing");
            assert!(!d.join(format!("bad.{ext}")).exists());
            // A shard twice.
            let twice = vec![&shards[0], &shards[0], &shards[1]];
            let out = merge(&twice, &d.join(format!("bad.{ext}")));
            assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
            let _ = std::fs::remove_dir_all(&d);
        }
    }
}

#[test]
fn study_shards_merge_to_the_whole_study() {
    let base = ["sweep", PAPER, "--param", "beta=0.1..0.5:11"];
    for (ext, n) in [("csv", 4), ("json", 4), ("json", 13)] {
        let d = dir(&format!("study-{ext}-{n}"));
        let mut args = base.to_vec();
        args.extend(["--format", ext]);
        // 13 shards of 11 values: two of them are empty.
        let (whole, shards) = job(&d, &args, ext, n);
        let merged = d.join(format!("merged.{ext}"));
        let order: Vec<&PathBuf> = shards.iter().rev().collect();
        let out = merge(&order, &merged);
        assert!(out.status.success(), "{}", stderr(&out));
        assert_same(&whole, &merged);
        let lost: Vec<&PathBuf> = shards.iter().skip(1).collect();
        refused(&merge(&lost, &d.join("bad")), "missing");
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn array_jobs_pick_their_shard_from_the_scheduler() {
    let d = dir("sched");
    let base = [
        "sweep",
        PAPER,
        "--param",
        "beta=0.1..0.5:9",
        "--format",
        "csv",
    ];
    let (_, shards) = job(&d, &base, "csv", 3);
    let file = d.join("auto.csv");
    let with = |extra: &[&str], env: &[(&str, &str)]| {
        let _ = std::fs::remove_file(&file);
        let mut args = base.to_vec();
        args.extend(extra);
        args.extend(["-o", s(&file)]);
        run(&args, env)
    };
    // Slurm `--array=1-3`, task 2.
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_MIN", "1"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
    ];
    let out = with(&["--shard", "auto"], &slurm);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_same(&file, &shards[1]);
    // Slurm `--array=0-4:2` (tasks 0, 2, 4), task 4 is the third.
    let out = with(
        &["--shard", "auto"],
        &[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_STEP", "2"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out));
    assert_same(&file, &shards[2]);
    // A Kubernetes indexed Job: JOB_COMPLETION_INDEX is 0-based, the count is given.
    let out = with(&["--shard", "auto/3"], &[("JOB_COMPLETION_INDEX", "0")]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_same(&file, &shards[0]);
    refused(
        &with(&["--shard", "auto"], &[("JOB_COMPLETION_INDEX", "0")]),
        "auto/N",
    );
    // Outside an array job, `auto` says what it looked for.
    refused(&with(&["--shard", "auto"], &[]), "SLURM_ARRAY_TASK_ID");
    refused(
        &with(&["--shard", "auto/4"], &slurm),
        "SLURM_ARRAY_TASK_COUNT=3",
    );
    refused(&with(&["--shard", "0/3"], &[]), "numbered 1 to 3");
    assert!(!file.exists(), "a refused shard writes nothing");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn merge_refuses_what_does_not_belong_together() {
    let d = dir("foreign");
    let (_, a) = job(
        &d,
        &[
            "sweep",
            PAPER,
            "--param",
            "beta=0.1..0.5:6",
            "--format",
            "json",
        ],
        "json",
        2,
    );
    let other = d.join("other.json");
    ok(
        &[
            "sweep",
            PAPER,
            "--param",
            "beta=0.2..0.5:6",
            "--format",
            "json",
            "--shard",
            "2/2",
            "-o",
            s(&other),
        ],
        &[],
    );
    refused(
        &merge(&[&a[0], &other], &d.join("m.json")),
        "not shards of one job",
    );
    let csv = d.join("x.csv");
    ok(
        &[
            "frf",
            PAPER,
            "--points",
            "10",
            "--format",
            "csv",
            "--shard",
            "1/2",
            "-o",
            s(&csv),
        ],
        &[],
    );
    refused(&merge(&[&a[0], &csv], &d.join("m")), "mix JSON and CSV");
    // The output may not be one of the inputs: the shard is kept as it was.
    let before = std::fs::read(&a[0]).unwrap();
    refused(&merge(&[&a[0], &a[1]], &a[0]), "input of the command");
    assert_eq!(std::fs::read(&a[0]).unwrap(), before);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn csv_shards_of_two_studies_are_refused() {
    let d = dir("two-studies");
    let (_, a) = job(
        &d,
        &[
            "sweep",
            PAPER,
            "--param",
            "beta=0.1..0.5:6",
            "--format",
            "csv",
        ],
        "csv",
        2,
    );
    let other = d.join("other.csv");
    ok(
        &[
            "sweep",
            PAPER,
            "--param",
            "beta=0.2..0.5:6",
            "--format",
            "csv",
            "--shard",
            "2/2",
            "-o",
            s(&other),
        ],
        &[],
    );
    refused(
        &merge(&[&a[0], &other], &d.join("m.csv")),
        "not shards of one study",
    );
    let ok_merge = merge(&[&a[1], &a[0]], &d.join("m.csv"));
    assert!(ok_merge.status.success(), "{}", stderr(&ok_merge));
    let _ = std::fs::remove_dir_all(&d);
}
