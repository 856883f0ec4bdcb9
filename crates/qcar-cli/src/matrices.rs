//! `qcar matrices`: the assembled `M`, `C`, `K` and the input columns, as dense JSON (small
//! models), Matrix Market files or numpy's `.npz` (any size), and the real descriptor state
//! space `E x' = A x + B u`, `y = C x + D u` as JSON (lossless models).

use crate::diagnostics::print_diagnostics;
use crate::load::{Loaded, load};
use crate::npz::{self, Array};
use crate::{Failure, MatricesArgs, MatrixFormat};
use qcar::analysis::{self, StateSpaceError};
use qcar::c64;
use qcar::model::{CoordKind, InputKind, MatrixKind, Model, OutputKind};
use qcar::syntax::{Diagnostic, name_list};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Dense JSON is refused above this many coordinates (use `--format mtx` or `npz`), and
/// the state-space JSON above this many states.
const DENSE_LIMIT: usize = 2000;

/// `--format`, or the one `-o`'s extension names (`.json`, `.npz`), or JSON.
fn format_of(args: &MatricesArgs) -> MatrixFormat {
    if let Some(f) = args.format {
        return f;
    }
    let ext = args
        .output_file
        .as_deref()
        .and_then(Path::extension)
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("npz") => MatrixFormat::Npz,
        _ => MatrixFormat::Json,
    }
}

/// Writes `bytes` to `-o` (refusing the command's own inputs), or to stdout.
fn emit(loaded: &Loaded, path: Option<&PathBuf>, bytes: &[u8]) -> Result<(), Failure> {
    match path {
        Some(path) => {
            crate::output::refuse_inputs(std::slice::from_ref(path), &loaded.sources.paths())?;
            crate::output::write(path, bytes)
        }
        None => crate::console::out(std::str::from_utf8(bytes).expect("JSON is UTF-8")),
    }
}

pub fn run(args: &MatricesArgs) -> Result<(), Failure> {
    let loaded = load(&args.model)?;
    let model = &loaded.model;
    match format_of(args) {
        MatrixFormat::Json => {
            if model.n_coords() > DENSE_LIMIT {
                return Err(Failure::Usage(format!(
                    "{} coordinates is too many for dense JSON (limit {DENSE_LIMIT}); use --format mtx or --format npz",
                    model.n_coords()
                )));
            }
            let doc =
                crate::emit::with_header(crate::emit::header(model, &args.model.set), json(model));
            let text = crate::emit::pretty(&doc);
            emit(&loaded, args.output_file.as_ref(), text.as_bytes())?;
        }
        MatrixFormat::StateSpace => {
            let ss = analysis::state_space(model).map_err(|e| {
                print_diagnostics(
                    &loaded.sources,
                    &[refusal(model, &e)],
                    args.model.diagnostic_format,
                );
                Failure::Invalid
            })?;
            if ss.states.len() > DENSE_LIMIT {
                return Err(Failure::Usage(format!(
                    "{} states is too many for the dense state-space JSON (limit {DENSE_LIMIT}); \
                     use --format npz (sparse M, C, K and the input and output matrices) or --format mtx",
                    ss.states.len()
                )));
            }
            let doc = crate::emit::with_header(
                crate::emit::header(model, &args.model.set),
                state_space_json(&ss),
            );
            let text = crate::emit::pretty(&doc);
            emit(&loaded, args.output_file.as_ref(), text.as_bytes())?;
        }
        MatrixFormat::Npz => {
            let Some(path) = &args.output_file else {
                return Err(Failure::Usage(
                    "--format npz writes a binary file: give it with -o FILE.npz".into(),
                ));
            };
            if let Some(d) = model.delayed.first() {
                return Err(Failure::Usage(format!(
                    "--format npz does not carry delayed inputs (`{}` follows `{}`): its B_K, B_C, B_M hold the independent inputs only; use --format mtx or json for the matrices",
                    d.name, model.inputs[d.source].name
                )));
            }
            let bytes = npz::archive(&npz_arrays(model, &args.model.set))
                .map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
            crate::output::refuse_inputs(std::slice::from_ref(path), &loaded.sources.paths())?;
            crate::output::write(path, &bytes)?;
        }
        MatrixFormat::Mtx => {
            let prefix = args
                .output_file
                .clone()
                .unwrap_or_else(|| PathBuf::from(&model.name));
            // The six files appear together or not at all.
            let files: Vec<(PathBuf, String)> = mtx_files(model)
                .into_iter()
                .map(|(suffix, text)| {
                    (
                        PathBuf::from(format!("{}_{suffix}", prefix.display())),
                        text,
                    )
                })
                .collect();
            let paths: Vec<PathBuf> = files.iter().map(|(p, _)| p.clone()).collect();
            crate::output::refuse_inputs(&paths, &loaded.sources.paths())?;
            let set: Vec<(PathBuf, &[u8])> = files
                .iter()
                .map(|(p, t)| (p.clone(), t.as_bytes()))
                .collect();
            crate::output::write_set(&set)?;
            for path in &paths {
                crate::console::out(&format!("wrote {}\n", path.display()))?;
            }
        }
    }
    Ok(())
}

fn dense_real(n: usize, entries: impl Iterator<Item = (usize, usize, f64)>) -> Vec<Vec<f64>> {
    let mut m = vec![vec![0.0; n]; n];
    for (i, j, v) in entries {
        m[i][j] += v;
    }
    m
}

/// The input columns: a unit vector on the prescribed coordinate for a displacement
/// input, the generalized force direction for a force input; over all coordinates.
pub fn input_column(model: &Model, kind: &InputKind) -> Vec<f64> {
    let mut col = vec![0.0; model.n_coords()];
    match kind {
        InputKind::Displacement { coord } => col[*coord] = 1.0,
        InputKind::Force { form } => {
            for &(i, c) in &form.terms {
                col[i] += c;
            }
        }
    }
    col
}

fn json(model: &Model) -> serde_json::Value {
    let n = model.n_coords();
    let m = &model.matrices;
    let real = |mat: &qcar::faer::sparse::SparseColMat<usize, f64>| {
        dense_real(n, mat.triplet_iter().map(|t| (t.row, t.col, *t.val)))
    };
    let k_re = dense_real(
        n,
        m.stiffness.triplet_iter().map(|t| (t.row, t.col, t.val.re)),
    );
    let k_im = dense_real(
        n,
        m.stiffness.triplet_iter().map(|t| (t.row, t.col, t.val.im)),
    );
    let coords: Vec<serde_json::Value> = model
        .coords
        .iter()
        .enumerate()
        .map(|(i, c)| {
            serde_json::json!({
                "index": i,
                "name": c.name,
                "kind": crate::check::coord_kind(c.kind),
                "free": c.kind != CoordKind::Input,
            })
        })
        .collect();
    let inputs: Vec<serde_json::Value> = model
        .inputs
        .iter()
        .map(|i| {
            serde_json::json!({
                "name": i.name,
                "kind": match i.kind { InputKind::Displacement { .. } => "displacement", InputKind::Force { .. } => "force" },
                "column": input_column(model, &i.kind),
            })
        })
        .collect();
    serde_json::json!({
        "model": model.name,
        "case": model.case,
        "coordinates": coords,
        "n_free": model.n_free,
        "M": real(&m.mass),
        "C": real(&m.damping),
        "K_re": k_re,
        "K_im": k_im,
        "inputs": inputs,
    })
}

fn mtx_real(
    n: usize,
    entries: impl Iterator<Item = (usize, usize, f64)>,
    nnz: usize,
    ncols: usize,
) -> String {
    let mut s = format!("%%MatrixMarket matrix coordinate real general\n{n} {ncols} {nnz}\n");
    for (i, j, v) in entries {
        let _ = writeln!(s, "{} {} {:e}", i + 1, j + 1, v);
    }
    s
}

fn mtx_files(model: &Model) -> Vec<(&'static str, String)> {
    let n = model.n_coords();
    let m = &model.matrices;
    let real = |mat: &qcar::faer::sparse::SparseColMat<usize, f64>| {
        mtx_real(
            n,
            mat.triplet_iter().map(|t| (t.row, t.col, *t.val)),
            mat.symbolic().compute_nnz(),
            n,
        )
    };
    let mut k = format!(
        "%%MatrixMarket matrix coordinate complex general\n{n} {n} {}\n",
        m.stiffness.symbolic().compute_nnz()
    );
    for t in m.stiffness.triplet_iter() {
        let v: &c64 = t.val;
        // `+ 0.0` writes a negative zero as 0.
        let _ = writeln!(
            k,
            "{} {} {:e} {:e}",
            t.row + 1,
            t.col + 1,
            v.re + 0.0,
            v.im + 0.0
        );
    }
    let columns: Vec<Vec<f64>> = model
        .inputs
        .iter()
        .map(|i| input_column(model, &i.kind))
        .collect();
    let b_entries: Vec<(usize, usize, f64)> = columns
        .iter()
        .enumerate()
        .flat_map(|(j, col)| {
            col.iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(move |(i, v)| (i, j, *v))
        })
        .collect();
    let b = mtx_real(
        n,
        b_entries.iter().copied(),
        b_entries.len(),
        model.inputs.len(),
    );
    let mut coords = String::from("# index name kind (free coordinates first, then prescribed)\n");
    for (i, c) in model.coords.iter().enumerate() {
        let kind = match c.kind {
            CoordKind::Mass => "mass",
            CoordKind::Node => "node",
            CoordKind::Input => "input",
        };
        let _ = writeln!(coords, "{} {} {kind}", i + 1, c.name);
    }
    let mut inputs = String::from("# column input kind\n");
    for (j, i) in model.inputs.iter().enumerate() {
        let kind = match i.kind {
            InputKind::Displacement { .. } => "displacement",
            InputKind::Force { .. } => "force",
        };
        let _ = writeln!(inputs, "{} {} {kind}", j + 1, i.name);
    }
    vec![
        ("M.mtx", real(&m.mass)),
        ("C.mtx", real(&m.damping)),
        ("K.mtx", k),
        ("B.mtx", b),
        ("coords.txt", coords),
        ("inputs.txt", inputs),
    ]
}

/// Why `--format state-space` refuses the model, at the declaring lines.
fn refusal(model: &Model, e: &StateSpaceError) -> Diagnostic {
    match e {
        StateSpaceError::Hysteretic(elements) => {
            let names = name_list(
                elements
                    .iter()
                    .map(|&i| format!("`{}`", model.elements[i].name)),
            );
            let first = &model.elements[elements[0]];
            let mut d = Diagnostic::error(
                first.span,
                format!(
                    "no real state space: {names} {} hysteretic loss (a stiffness k (1 + i loss) that does not grow with frequency has no real, rational E, A, B, C, D)",
                    if elements.len() == 1 { "has" } else { "have" }
                ),
            );
            for &i in elements.iter().skip(1).take(9) {
                let el = &model.elements[i];
                d = d.with_label(el.span, format!("`{}` has loss = {}", el.name, el.loss));
            }
            d.with_hint(
                "replace `loss` by a viscous damper in parallel (c = k loss / w at the frequency that matters), set the loss to 0 (e.g. with --set), or export the complex K with --format npz or --format json",
            )
        }
        StateSpaceError::Delayed(delayed) => {
            let names = name_list(
                delayed
                    .iter()
                    .map(|&i| format!("`{}`", model.delayed[i].name)),
            );
            Diagnostic::error(
                model.delayed[delayed[0]].span,
                format!(
                    "no rational state space: {names} {} a delayed input (e^(-s T) is not rational)",
                    if delayed.len() == 1 { "is" } else { "are" }
                ),
            )
            .with_hint(
                "make the delayed input an independent input for the export, or use --format npz or --format json",
            )
        }
    }
}

/// The state-space document (after the `model`, `case`, `set` header).
fn state_space_json(ss: &analysis::StateSpace) -> serde_json::Value {
    serde_json::json!({
        "form": "descriptor",
        "equations": "E x' = A x + B u, y = C x + D u",
        "states": ss.states,
        "inputs": ss.inputs,
        "outputs": ss.outputs,
        "E": ss.e.to_dense(),
        "A": ss.a.to_dense(),
        "B": ss.b.to_dense(),
        "C": ss.c.to_dense(),
        "D": ss.d.to_dense(),
    })
}

/// A matrix over all coordinates as scipy's CSC components `NAME_data`, `NAME_indices`,
/// `NAME_indptr`, `NAME_shape` (rows sorted within each column, no duplicates).
fn csc<T: Copy>(
    name: &str,
    n: usize,
    entries: impl Iterator<Item = (usize, usize, T)>,
    data: impl FnOnce(Vec<T>, usize) -> Array,
) -> Vec<(String, Array)> {
    let mut cols: Vec<Vec<(usize, T)>> = vec![Vec::new(); n];
    for (i, j, v) in entries {
        cols[j].push((i, v));
    }
    let mut indptr = Vec::with_capacity(n + 1);
    indptr.push(0i64);
    let (mut indices, mut values) = (Vec::new(), Vec::new());
    for col in &mut cols {
        col.sort_by_key(|e| e.0);
        for &(i, v) in col.iter() {
            indices.push(i as i64);
            values.push(v);
        }
        indptr.push(indices.len() as i64);
    }
    let nnz = values.len();
    vec![
        (format!("{name}_data"), data(values, nnz)),
        (
            format!("{name}_indices"),
            Array::i64(vec![indices.len()], indices),
        ),
        (format!("{name}_indptr"), Array::i64(vec![n + 1], indptr)),
        (
            format!("{name}_shape"),
            Array::i64(vec![2], vec![n as i64, n as i64]),
        ),
    ]
}

/// A row-major dense matrix, real or (where an entry has an imaginary part) complex.
fn dense_array(rows: usize, cols: usize, v: Vec<c64>, complex: bool) -> Array {
    if complex {
        Array::c128(vec![rows, cols], v.iter().map(|z| (z.re, z.im)).collect())
    } else {
        Array::f64(vec![rows, cols], v.iter().map(|z| z.re).collect())
    }
}

/// The `.npz` arrays (keys documented in docs/analyses.md, "qcar matrices"):
/// `M`, `C`, `K` over all coordinates as CSC components; `B` (the input columns, as in
/// the JSON); `B_K`, `B_C`, `B_M` with `M_ff x'' + C_ff x' + K_ff x = B_K u + B_C u' +
/// B_M u''`; `Y_x`, `Y_v`, `Y_a` with `y = Y_x X + Y_v X' + Y_a X''` over all coordinates
/// `X`; the names, `n_free`, `model`, `case`, `set`.
fn npz_arrays(model: &Model, set: &[String]) -> Vec<(String, Array)> {
    let n = model.n_coords();
    let nf = model.n_free;
    let ni = model.inputs.len();
    let no = model.outputs.len();
    let m = &model.matrices;
    let lossy = m.stiffness.val().iter().any(|v| v.im != 0.0);
    let mut arrays: Vec<(String, Array)> = Vec::new();
    let real = |v: Vec<f64>, nnz: usize| Array::f64(vec![nnz], v);
    arrays.extend(csc(
        "M",
        n,
        m.mass.triplet_iter().map(|t| (t.row, t.col, *t.val)),
        real,
    ));
    arrays.extend(csc(
        "C",
        n,
        m.damping.triplet_iter().map(|t| (t.row, t.col, *t.val)),
        real,
    ));
    arrays.extend(csc(
        "K",
        n,
        m.stiffness.triplet_iter().map(|t| (t.row, t.col, *t.val)),
        |v: Vec<c64>, nnz| {
            if lossy {
                Array::c128(vec![nnz], v.iter().map(|z| (z.re, z.im)).collect())
            } else {
                Array::f64(vec![nnz], v.iter().map(|z| z.re).collect())
            }
        },
    ));
    // B: the input columns over all coordinates.
    let mut b = vec![0.0; n * ni];
    for (j, input) in model.inputs.iter().enumerate() {
        for (i, v) in input_column(model, &input.kind).into_iter().enumerate() {
            b[i * ni + j] = v;
        }
    }
    arrays.push(("B".into(), Array::f64(vec![n, ni], b)));
    // B_K, B_C, B_M: -Z_fp split by matrix, and the forces in B_K.
    let zero = c64::new(0.0, 0.0);
    let (mut bk, mut bc, mut bm) = (
        vec![zero; nf * ni],
        vec![zero; nf * ni],
        vec![zero; nf * ni],
    );
    let mut column_of = vec![usize::MAX; n];
    for (j, input) in model.inputs.iter().enumerate() {
        match &input.kind {
            InputKind::Displacement { coord } => column_of[*coord] = j,
            InputKind::Force { form } => {
                for &(i, v) in &form.terms {
                    if i < nf {
                        bk[i * ni + j] += v;
                    }
                }
            }
        }
    }
    let add = |dst: &mut Vec<c64>, row: usize, col: usize, v: c64| {
        if row < nf && col >= nf && column_of[col] != usize::MAX {
            dst[row * ni + column_of[col]] -= v;
        }
    };
    for t in m.stiffness.triplet_iter() {
        add(&mut bk, t.row, t.col, *t.val);
    }
    for t in m.damping.triplet_iter() {
        add(&mut bc, t.row, t.col, c64::new(*t.val, 0.0));
    }
    for t in m.mass.triplet_iter() {
        add(&mut bm, t.row, t.col, c64::new(*t.val, 0.0));
    }
    arrays.push(("B_K".into(), dense_array(nf, ni, bk, lossy)));
    arrays.push(("B_C".into(), dense_array(nf, ni, bc, false)));
    arrays.push(("B_M".into(), dense_array(nf, ni, bm, false)));
    // Y_x, Y_v, Y_a: each output's row, by the derivative it takes.
    let (mut yx, mut yv, mut ya) = (vec![zero; no * n], vec![zero; no * n], vec![zero; no * n]);
    let mut y_lossy = false;
    for (o, output) in model.outputs.iter().enumerate() {
        let (form, k, factor) = match &output.kind {
            OutputKind::Displacement(f) => (f, 0, c64::new(1.0, 0.0)),
            OutputKind::Velocity(f) => (f, 1, c64::new(1.0, 0.0)),
            OutputKind::Acceleration(f) => (f, 2, c64::new(1.0, 0.0)),
            OutputKind::Force { element } => {
                let e = &model.elements[*element];
                match e.kind.matrix() {
                    MatrixKind::Stiffness => {
                        y_lossy |= e.loss != 0.0;
                        (&e.form, 0, c64::new(e.coefficient, e.coefficient * e.loss))
                    }
                    MatrixKind::Damping => (&e.form, 1, c64::new(e.coefficient, 0.0)),
                    MatrixKind::Mass => (&e.form, 2, c64::new(e.coefficient, 0.0)),
                }
            }
        };
        let dst = match k {
            0 => &mut yx,
            1 => &mut yv,
            _ => &mut ya,
        };
        for &(i, v) in &form.terms {
            dst[o * n + i] += factor * v;
        }
    }
    arrays.push(("Y_x".into(), dense_array(no, n, yx, y_lossy)));
    arrays.push(("Y_v".into(), dense_array(no, n, yv, false)));
    arrays.push(("Y_a".into(), dense_array(no, n, ya, false)));
    let kind_name = |k: CoordKind| match k {
        CoordKind::Mass => "mass",
        CoordKind::Node => "node",
        CoordKind::Input => "input",
    };
    arrays.push((
        "coords".into(),
        Array::strings(model.coords.iter().map(|c| c.name.clone()).collect()),
    ));
    arrays.push((
        "coord_kinds".into(),
        Array::strings(
            model
                .coords
                .iter()
                .map(|c| kind_name(c.kind).to_string())
                .collect(),
        ),
    ));
    arrays.push(("n_free".into(), Array::i64(vec![], vec![nf as i64])));
    arrays.push((
        "inputs".into(),
        Array::strings(model.inputs.iter().map(|i| i.name.clone()).collect()),
    ));
    arrays.push((
        "input_kinds".into(),
        Array::strings(
            model
                .inputs
                .iter()
                .map(|i| match i.kind {
                    InputKind::Displacement { .. } => "displacement".to_string(),
                    InputKind::Force { .. } => "force".to_string(),
                })
                .collect(),
        ),
    ));
    arrays.push((
        "outputs".into(),
        Array::strings(model.outputs.iter().map(|o| o.name.clone()).collect()),
    ));
    arrays.push(("model".into(), Array::string(&model.name)));
    arrays.push((
        "case".into(),
        Array::string(model.case.as_deref().unwrap_or("")),
    ));
    arrays.push((
        "set".into(),
        Array::strings(
            set.iter()
                .map(|s| match s.split_once('=') {
                    Some((name, value)) => format!("{}={}", name.trim(), value.trim()),
                    None => s.clone(),
                })
                .collect(),
        ),
    ));
    arrays
}
