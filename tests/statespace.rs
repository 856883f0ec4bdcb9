//! `qcar matrices --format state-space` and `--format npz` (issue 17).
//!
//! The descriptor system's response `C (i w E - A)^-1 B + D`, evaluated here by a dense
//! complex LU of the test's own, equals the independent dense reference of
//! `common::networks` (the test's own `M`, `C`, `K`, partitioned and solved) and qcar's
//! `frf`, on random lossless networks with and without `mass` coordinates (inertia only
//! from inerters, levers and masses at forms), dampers and inerters to inputs, force
//! inputs and outputs of every kind; through the library and through the binary's JSON.
//! A hysteretic model is refused with exit 2 at its springs. The `.npz`, read back by the
//! test's own `.npy` reader, holds the JSON's `M`, `C`, `K` and input columns, and its
//! input and output matrices give `frf`'s responses.

mod cli;
mod common;

use cli::{qcar, root, stderr, stdout};
use common::networks::{Net, Rng, generate_massless, generate_with, reference_responses};
use qcar::analysis::{StateSpace, frequency_response, state_space};
use qcar::c64;
use qcar::faer::Mat;
use qcar::faer::linalg::solvers::Solve;
use qcar::model::{CompileOptions, Model};
use std::f64::consts::TAU;
use std::io::Read;
use std::path::PathBuf;

/// `C (s E - A)^-1 B + D` at `s = i omega`, output-major (`[o][j]`), by faer's dense LU
/// with full pivoting on the descriptor pencil (dense matrices given row-major); with each
/// value the size of the terms summed into it (`sum |C_ok| max |x_j| + |D_oj|`), the scale
/// of its round-off.
fn descriptor_response(
    e: &[Vec<f64>],
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    c: &[Vec<f64>],
    d: &[Vec<f64>],
    omega: f64,
) -> Vec<Vec<(c64, f64)>> {
    let ns = e.len();
    let ni = d.first().map_or(b.first().map_or(0, Vec::len), Vec::len);
    let s = c64::new(0.0, omega);
    let pencil = Mat::<c64>::from_fn(ns, ns, |i, j| s * e[i][j] - c64::new(a[i][j], 0.0));
    let mut x = Mat::<c64>::from_fn(ns, ni, |i, j| c64::new(b[i][j], 0.0));
    pencil.full_piv_lu().solve_in_place(x.as_mut());
    c.iter()
        .zip(d)
        .map(|(crow, drow)| {
            (0..ni)
                .map(|j| {
                    let mut v = c64::new(drow[j], 0.0);
                    let x_max = (0..ns).map(|k| x[(k, j)].norm()).fold(0.0, f64::max);
                    let mut size = drow[j].abs();
                    for (k, &ck) in crow.iter().enumerate() {
                        v += x[(k, j)] * ck;
                        size += ck.abs() * x_max;
                    }
                    (v, size)
                })
                .collect()
        })
        .collect()
}

fn dense(ss: &StateSpace) -> [Vec<Vec<f64>>; 5] {
    [
        ss.e.to_dense(),
        ss.a.to_dense(),
        ss.b.to_dense(),
        ss.c.to_dense(),
        ss.d.to_dense(),
    ]
}

fn compile(seed: u64, net: &Net) -> Model {
    qcar::compile_str(&net.text, &CompileOptions::default())
        .unwrap_or_else(|d| panic!("seed {seed}: does not compile: {d:#?}\n{}", net.text))
}

/// The network's frequencies, away from its lossless resonances only by chance (a
/// response near one is large, compared relatively all the same).
fn frequencies(seed: u64) -> Vec<f64> {
    let mut rng = Rng(seed ^ 0x55AA);
    (0..4).map(|_| rng.log_uniform(0.02, 30.0)).collect()
}

/// Checks every channel at four frequencies; returns the largest relative difference
/// from `frf` among the values that do not cancel, for the summary line.
fn check(seed: u64, net: &Net, model: &Model, mats: &[Vec<Vec<f64>>; 5]) -> f64 {
    let [e, a, b, c, d] = mats;
    let freqs = frequencies(seed);
    let frf = frequency_response(model, &freqs).unwrap();
    let outputs: Vec<&str> = model.outputs.iter().map(|o| o.name.as_str()).collect();
    let inputs: Vec<&str> = model.inputs.iter().map(|i| i.name.as_str()).collect();
    let mut worst = 0.0f64;
    for (k, &f) in freqs.iter().enumerate() {
        let h = descriptor_response(e, a, b, c, d, TAU * f);
        for (output, input, reference, size) in reference_responses(net, f) {
            let o = outputs.iter().position(|n| *n == output).unwrap();
            let j = inputs.iter().position(|n| *n == input).unwrap();
            let (got, ss_size) = h[o][j];
            let qcar_frf = frf.response(&output, &input).unwrap().values[k];
            // Against the reference: the reference's own floor (its terms' size).
            let what = format!("seed {seed}, {output}/{input} at {f} Hz\n{}", net.text);
            common::assert_close(got, reference, 1e-7, 1e-7 * size, &what);
            // Against frf: the two solves differ by round-off only: 1e-9 of the value or,
            // where it cancels (an exact 0), 1e-13 of the terms summed into it (seen over
            // 600 networks: 4e-12 and 6e-15, the test's own dense LU of the pencil).
            let scale = qcar_frf.norm().max(1e-4 * size.max(ss_size));
            let rel = (got - qcar_frf).norm() / scale;
            assert!(
                rel <= 1e-9,
                "{what}: state space {got} vs frf {qcar_frf} (relative {rel:.2e})"
            );
            // The summary: the relative difference of values that do not cancel.
            if qcar_frf.norm() >= 1e-4 * size.max(ss_size) {
                worst = worst.max(rel);
            }
        }
    }
    worst
}

fn check_library(seed: u64, net: &Net) -> f64 {
    let model = compile(seed, net);
    let ss = state_space(&model).unwrap_or_else(|e| panic!("seed {seed}: {e}\n{}", net.text));
    let ns = ss.states.len();
    assert_eq!(ss.e.nrows, ns);
    assert_eq!(ss.a.ncols, ns);
    assert_eq!((ss.b.nrows, ss.b.ncols), (ns, model.inputs.len()));
    assert_eq!((ss.c.nrows, ss.c.ncols), (model.outputs.len(), ns));
    // Every free coordinate has its displacement and velocity state, named for it.
    for coord in &model.coords[..model.n_free] {
        assert!(ss.states.contains(&format!("x:{}", coord.name)));
        assert!(ss.states.contains(&format!("v:{}", coord.name)));
    }
    check(seed, net, &model, &dense(&ss))
}

#[test]
fn random_lossless_networks_state_space_equals_frf() {
    let mut worst = 0.0f64;
    for seed in 0..300 {
        worst = worst.max(check_library(seed, &generate_with(seed, true)));
    }
    eprintln!("lossless networks: worst relative difference from frf {worst:.2e}");
}

#[test]
fn random_massless_networks_state_space_equals_frf() {
    let mut worst = 0.0f64;
    let mut singular_e = 0;
    let mut input_derivatives = 0;
    for seed in 0..300 {
        let net = generate_massless(seed);
        worst = worst.max(check_library(seed, &net));
        let model = compile(seed, &net);
        let ss = state_space(&model).unwrap();
        // Singular E: a row with no entry.
        let rows_with_e: std::collections::BTreeSet<usize> =
            ss.e.entries.iter().map(|t| t.0).collect();
        singular_e += (rows_with_e.len() < ss.states.len()) as usize;
        input_derivatives += ss.states.iter().any(|s| s.starts_with("u''")) as usize;
    }
    eprintln!(
        "massless networks: worst relative difference from frf {worst:.2e}; \
         {singular_e} of 300 with a singular E, {input_derivatives} with u''"
    );
    // The generator does make what this test is for.
    assert!(singular_e > 200, "{singular_e}");
    assert!(input_derivatives > 30, "{input_derivatives}");
}

/// A fresh directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-ss-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn matrix(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

#[test]
fn the_binarys_state_space_json_equals_frf() {
    let dir = scratch("json");
    for seed in 0..24 {
        let net = if seed % 2 == 0 {
            generate_massless(seed)
        } else {
            generate_with(seed, true)
        };
        let model = compile(seed, &net);
        let path = dir.join(format!("n{seed}.qcar"));
        std::fs::write(&path, &net.text).unwrap();
        let out = qcar(&[
            "matrices",
            path.to_str().unwrap(),
            "--format",
            "state-space",
        ]);
        assert!(out.status.success(), "seed {seed}: {}", stderr(&out));
        let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        assert_eq!(doc["model"], "random");
        assert_eq!(doc["case"], serde_json::Value::Null);
        assert_eq!(doc["set"], serde_json::json!({}));
        let names = |k: &str| -> Vec<String> {
            doc[k]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().to_string())
                .collect()
        };
        let inputs: Vec<String> = model.inputs.iter().map(|i| i.name.clone()).collect();
        let outputs: Vec<String> = model.outputs.iter().map(|o| o.name.clone()).collect();
        assert_eq!(names("inputs"), inputs);
        assert_eq!(names("outputs"), outputs);
        let mats = ["E", "A", "B", "C", "D"].map(|k| matrix(&doc[k]));
        assert_eq!(mats[0].len(), names("states").len());
        check(seed, &net, &model, &mats);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_hysteretic_model_is_refused_at_its_springs() {
    let out = qcar(&[
        "matrices",
        "models/paper/quarter_car_4dof.qcar",
        "--format",
        "state-space",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    let err = stderr(&out);
    for needle in [
        "no real state space",
        "`tire.s[1]`, `tire.s[2]`, `tire.s[3]` have hysteretic loss",
        "tires.qcar:13:5",
        "viscous damper",
    ] {
        assert!(err.contains(needle), "missing {needle:?} in\n{err}");
    }
    // A delayed input has no rational one either.
    let out = qcar(&[
        "matrices",
        "models/ride/half_car_delay.qcar",
        "--format",
        "state-space",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("`road_r` is a delayed input") && err.contains("half_car_delay.qcar:"),
        "{err}"
    );
    // The same model without loss has one.
    let out = qcar(&[
        "matrices",
        "models/paper/quarter_car_4dof.qcar",
        "--format",
        "state-space",
        "--set",
        "gamma=0",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(doc["set"], serde_json::json!({"gamma": "0"}));
}

/// One `.npy` array read back: shape and values (real values as `c64` with zero
/// imaginary part), or strings. Written from numpy's format spec (version 1.0), not
/// from qcar's writer.
#[derive(Debug)]
enum Npy {
    Num(Vec<usize>, Vec<c64>),
    Str(Vec<usize>, Vec<String>),
}

fn parse_npy(bytes: &[u8]) -> Npy {
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + len) % 64, 0, "header padded to 64 bytes");
    let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
    assert!(header.ends_with('\n'));
    assert!(header.contains("'fortran_order': False"));
    let descr = header.split("'descr': '").nth(1).unwrap();
    let descr = &descr[..descr.find('\'').unwrap()];
    let shape = header.split("'shape': (").nth(1).unwrap();
    let shape: Vec<usize> = shape[..shape.find(')').unwrap()]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    let count: usize = shape.iter().product();
    let body = &bytes[10 + len..];
    let f = |i: usize| f64::from_le_bytes(body[8 * i..8 * i + 8].try_into().unwrap());
    match descr {
        "<f8" => {
            assert_eq!(body.len(), 8 * count);
            Npy::Num(shape, (0..count).map(|i| c64::new(f(i), 0.0)).collect())
        }
        "<i8" => {
            assert_eq!(body.len(), 8 * count);
            let v = (0..count)
                .map(|i| {
                    let x = i64::from_le_bytes(body[8 * i..8 * i + 8].try_into().unwrap());
                    c64::new(x as f64, 0.0)
                })
                .collect();
            Npy::Num(shape, v)
        }
        "<c16" => {
            assert_eq!(body.len(), 16 * count);
            Npy::Num(
                shape,
                (0..count)
                    .map(|i| c64::new(f(2 * i), f(2 * i + 1)))
                    .collect(),
            )
        }
        u if u.starts_with("<U") => {
            let width: usize = u[2..].parse().unwrap();
            assert_eq!(body.len(), 4 * width * count);
            let v = (0..count)
                .map(|i| {
                    (0..width)
                        .map(|k| {
                            let at = 4 * (i * width + k);
                            u32::from_le_bytes(body[at..at + 4].try_into().unwrap())
                        })
                        .take_while(|&c| c != 0)
                        .map(|c| char::from_u32(c).unwrap())
                        .collect()
                })
                .collect();
            Npy::Str(shape, v)
        }
        other => panic!("unexpected dtype {other}"),
    }
}

struct Npz(zip::ZipArchive<std::fs::File>);

impl Npz {
    fn open(path: &std::path::Path) -> Self {
        Npz(zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap())
    }
    fn get(&mut self, key: &str) -> Npy {
        let mut file = self.0.by_name(&format!("{key}.npy")).unwrap();
        assert_eq!(file.compression(), zip::CompressionMethod::Stored);
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).unwrap();
        parse_npy(&bytes)
    }
    fn num(&mut self, key: &str) -> (Vec<usize>, Vec<c64>) {
        match self.get(key) {
            Npy::Num(s, v) => (s, v),
            other => panic!("{key}: {other:?}"),
        }
    }
    /// A 1-d string array.
    fn strings(&mut self, key: &str) -> Vec<String> {
        match self.get(key) {
            Npy::Str(shape, v) if shape.len() == 1 => v,
            other => panic!("{key}: {other:?}"),
        }
    }
    /// A 0-d string.
    fn string(&mut self, key: &str) -> String {
        match self.get(key) {
            Npy::Str(shape, v) if shape.is_empty() => v.into_iter().next().unwrap(),
            other => panic!("{key}: {other:?}"),
        }
    }
    /// Row-major dense, of a 2-d array.
    fn dense(&mut self, key: &str) -> Vec<Vec<c64>> {
        let (shape, v) = self.num(key);
        assert_eq!(shape.len(), 2, "{key}");
        (0..shape[0])
            .map(|i| v[i * shape[1]..(i + 1) * shape[1]].to_vec())
            .collect()
    }
    /// A CSC matrix (`KEY_data`, `_indices`, `_indptr`, `_shape`) made dense.
    fn csc(&mut self, key: &str) -> Vec<Vec<c64>> {
        let (_, shape) = self.num(&format!("{key}_shape"));
        let (nr, nc) = (shape[0].re as usize, shape[1].re as usize);
        let (_, data) = self.num(&format!("{key}_data"));
        let (_, indices) = self.num(&format!("{key}_indices"));
        let (_, indptr) = self.num(&format!("{key}_indptr"));
        assert_eq!(indptr.len(), nc + 1);
        let mut m = vec![vec![c64::new(0.0, 0.0); nc]; nr];
        for j in 0..nc {
            let (lo, hi) = (indptr[j].re as usize, indptr[j + 1].re as usize);
            for k in lo..hi {
                let i = indices[k].re as usize;
                assert!(k == lo || indices[k - 1].re < indices[k].re, "sorted rows");
                m[i][j] = data[k];
            }
        }
        m
    }
}

fn same(a: &[Vec<c64>], b: &[Vec<c64>], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (ra, rb) in a.iter().zip(b) {
        assert_eq!(ra, rb, "{what}");
    }
}

fn real(m: Vec<Vec<f64>>) -> Vec<Vec<c64>> {
    m.into_iter()
        .map(|r| r.into_iter().map(|x| c64::new(x, 0.0)).collect())
        .collect()
}

#[test]
fn npz_holds_the_json_matrices_and_gives_frf() {
    let dir = scratch("npz");
    for seed in 0..16u64 {
        // Lossy and lossless, with and without masses.
        let net = match seed % 3 {
            0 => common::networks::generate(seed),
            1 => generate_with(seed, true),
            _ => generate_massless(seed),
        };
        let model = compile(seed, &net);
        let path = dir.join("m.qcar");
        std::fs::write(&path, &net.text).unwrap();
        let npz_path = dir.join("m.npz");
        // The format from the extension.
        let out = qcar(&[
            "matrices",
            path.to_str().unwrap(),
            "-o",
            npz_path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "seed {seed}: {}", stderr(&out));
        let out = qcar(&["matrices", path.to_str().unwrap(), "--format", "json"]);
        assert!(out.status.success());
        let doc: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
        let mut npz = Npz::open(&npz_path);

        let n = model.n_coords();
        let nf = model.n_free;
        same(&npz.csc("M"), &real(matrix(&doc["M"])), "M");
        same(&npz.csc("C"), &real(matrix(&doc["C"])), "C");
        let (k_re, k_im) = (matrix(&doc["K_re"]), matrix(&doc["K_im"]));
        let k_json: Vec<Vec<c64>> = (0..n)
            .map(|i| (0..n).map(|j| c64::new(k_re[i][j], k_im[i][j])).collect())
            .collect();
        let k = npz.csc("K");
        same(&k, &k_json, "K");
        // B: the JSON's input columns.
        let b = npz.dense("B");
        for (j, input) in doc["inputs"].as_array().unwrap().iter().enumerate() {
            for (i, v) in input["column"].as_array().unwrap().iter().enumerate() {
                assert_eq!(b[i][j], c64::new(v.as_f64().unwrap(), 0.0), "B[{i}][{j}]");
            }
        }
        let coords = npz.strings("coords");
        let json_coords: Vec<String> = doc["coordinates"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["name"].as_str().unwrap().to_string())
            .collect();
        assert_eq!(coords, json_coords);
        assert_eq!(npz.num("n_free").1, vec![c64::new(nf as f64, 0.0)]);
        assert_eq!(npz.string("model"), "random");
        assert_eq!(npz.string("case"), "");
        assert!(npz.strings("set").is_empty());
        let inputs: Vec<String> = model.inputs.iter().map(|i| i.name.clone()).collect();
        assert_eq!(npz.strings("inputs"), inputs);

        // The response from the npz's own pieces, as docs/analyses.md says to compute
        // it, against the independent reference.
        let m = npz.csc("M");
        let c = npz.csc("C");
        let [bk, bc, bm, yx, yv, ya] =
            ["B_K", "B_C", "B_M", "Y_x", "Y_v", "Y_a"].map(|key| npz.dense(key));
        let outputs: Vec<String> = npz.strings("outputs");
        for f in frequencies(seed) {
            let w = TAU * f;
            let s = c64::new(0.0, w);
            let z = Mat::<c64>::from_fn(nf, nf, |i, j| k[i][j] + s * c[i][j] + s * s * m[i][j]);
            let ni = inputs.len();
            let mut x =
                Mat::<c64>::from_fn(nf, ni, |i, j| bk[i][j] + s * bc[i][j] + s * s * bm[i][j]);
            z.full_piv_lu().solve_in_place(x.as_mut());
            for (output, input, reference, size) in reference_responses(&net, f) {
                let o = outputs.iter().position(|x| *x == output).unwrap();
                let j = inputs.iter().position(|x| *x == input).unwrap();
                let mut v = c64::new(0.0, 0.0);
                for i in 0..n {
                    let xi = if i < nf { x[(i, j)] } else { b[i][j] };
                    v += (yx[o][i] + s * yv[o][i] + s * s * ya[o][i]) * xi;
                }
                common::assert_close(
                    v,
                    reference,
                    1e-7,
                    1e-7 * size,
                    &format!("npz, seed {seed}, {output}/{input} at {f} Hz\n{}", net.text),
                );
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn npz_needs_a_file_and_json_is_picked_from_the_extension() {
    let out = qcar(&[
        "matrices",
        "models/paper/quarter_car_2dof.qcar",
        "--format",
        "npz",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("-o FILE.npz"), "{}", stderr(&out));
    let dir = scratch("ext");
    let json = dir.join("m.json");
    let model = root().join("models/paper/quarter_car_2dof.qcar");
    let out = qcar(&[
        "matrices",
        model.to_str().unwrap(),
        "--format",
        "state-space",
        "-o",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        doc["states"],
        serde_json::json!(["x:wheel", "x:body", "v:wheel", "v:body"])
    );
    let _ = std::fs::remove_dir_all(&dir);
}
