//! `qcar matrices`: the assembled `M`, `C`, `K` and the input columns, as dense JSON (small
//! models) or Matrix Market files (any size).

use crate::load::load;
use crate::{Failure, MatricesArgs, MatrixFormat};
use qcar::c64;
use qcar::model::{CoordKind, InputKind, Model};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Dense JSON is refused above this many coordinates (use `--format mtx`).
const DENSE_LIMIT: usize = 2000;

pub fn run(args: &MatricesArgs) -> Result<(), Failure> {
    let loaded = load(&args.model)?;
    let model = &loaded.model;
    match args.format {
        MatrixFormat::Json => {
            if model.n_coords() > DENSE_LIMIT {
                return Err(Failure::Usage(format!(
                    "{} coordinates is too many for dense JSON (limit {DENSE_LIMIT}); use --format mtx",
                    model.n_coords()
                )));
            }
            let doc =
                crate::emit::with_header(crate::emit::header(model, &args.model.set), json(model));
            let text = crate::emit::pretty(&doc);
            match &args.output_file {
                Some(path) => {
                    let inputs = loaded.sources.paths();
                    crate::output::refuse_inputs(std::slice::from_ref(path), &inputs)?;
                    crate::output::write(path, text.as_bytes())?
                }
                None => crate::console::out(&text)?,
            }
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
                "kind": match c.kind { CoordKind::Mass => "mass", CoordKind::Node => "node", CoordKind::Input => "input" },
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
