//! The model as a real descriptor system
//!
//! ```text
//!   E x' = A x + B u,    y = C x + D u
//! ```
//!
//! whose response `C (i w E - A)^-1 B + D` is the frequency response of every output to
//! every input. The states, in order:
//!
//! - `x:NAME`, the displacement of each free coordinate;
//! - `v:NAME`, its velocity (`x' = v`);
//! - `a:NAME`, its acceleration (`v' = a`), only for the coordinates whose acceleration an
//!   output needs (`acc(...)`, or the force of an inertial element);
//! - `u:IN`, `u':IN`, `u'':IN`, a prescribed-displacement input and its derivatives
//!   (`0 = -u + IN`, `u' = (u)'`, `u'' = (u')'`), only as far as a damper or inerter to
//!   that input, or an output, needs them. An input that reaches the network through
//!   springs alone enters through `B` and `D` directly.
//!
//! The rows, in order: `x' = v` for each free coordinate, the equations of motion
//! `M_ff v' = -K_ff x - C_ff v - K_fp u - C_fp u' - M_fp u'' + F`, then one row per
//! auxiliary state in the order of the states. `E` is singular wherever `M_ff` is (massless
//! coordinates) and on every auxiliary row but the derivative ones; the pencil
//! `s E - A` is regular exactly when `det(s^2 M_ff + s C_ff + K_ff)` is not identically zero.
//! Every matrix is real: a model with hysteretic loss (`k (1 + i loss)`, a stiffness that does
//! not grow with `s`) has no real, rational state space and is refused, and so is a delayed
//! input (`e^(-s T)`).
//!
//! Architecture invariant: sparse triplets over the model's own matrices, no arithmetic
//! on them but sign changes: every coefficient is one of `M`, `C`, `K` or an output's form.

use qcar_model::{CoordKind, InputKind, MatrixKind, Model, OutputKind};
use std::collections::BTreeMap;

/// A real sparse matrix as triplets, each `(row, column)` at most once.
#[derive(Debug, Clone, PartialEq)]
pub struct Triplets {
    pub nrows: usize,
    pub ncols: usize,
    /// `(row, column, value)`, sorted by column then row, no zeros.
    pub entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    /// Row-major dense copy.
    pub fn to_dense(&self) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; self.ncols]; self.nrows];
        for &(i, j, v) in &self.entries {
            m[i][j] = v;
        }
        m
    }
}

/// A descriptor system `E x' = A x + B u`, `y = C x + D u` (SI units throughout: states in
/// m, m/s, m/s^2 or rad, rad/s, rad/s^2; inputs in m or N; outputs in their own units).
#[derive(Debug, Clone)]
pub struct StateSpace {
    pub states: Vec<String>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub e: Triplets,
    pub a: Triplets,
    pub b: Triplets,
    pub c: Triplets,
    pub d: Triplets,
}

/// Why a model has no real rational state space.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StateSpaceError {
    /// Springs with a loss factor (indices into `Model::elements`).
    Hysteretic(Vec<usize>),
    /// Delayed inputs (indices into `Model::delayed`).
    Delayed(Vec<usize>),
}

impl std::fmt::Display for StateSpaceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StateSpaceError::Hysteretic(e) => write!(
                f,
                "{} spring(s) with hysteretic loss: no real state space",
                e.len()
            ),
            StateSpaceError::Delayed(d) => {
                write!(f, "{} delayed input(s): no rational state space", d.len())
            }
        }
    }
}

impl std::error::Error for StateSpaceError {}

/// Accumulates entries, summing repeats.
struct Builder(BTreeMap<(usize, usize), f64>);

impl Builder {
    fn new() -> Self {
        Builder(BTreeMap::new())
    }
    fn add(&mut self, row: usize, col: usize, v: f64) {
        if v != 0.0 {
            *self.0.entry((col, row)).or_insert(0.0) += v;
        }
    }
    fn finish(self, nrows: usize, ncols: usize) -> Triplets {
        Triplets {
            nrows,
            ncols,
            entries: self
                .0
                .into_iter()
                .filter(|&(_, v)| v != 0.0)
                .map(|((c, r), v)| (r, c, v))
                .collect(),
        }
    }
}

/// Where `c * u^(k)` of a displacement input goes: a state, or (for `k = 0` without
/// auxiliary states) straight into `B` or `D`.
enum Term {
    State(usize),
    Direct(usize),
}

/// The model's descriptor system (see the module docs).
pub fn state_space(model: &Model) -> Result<StateSpace, StateSpaceError> {
    let lossy: Vec<usize> = model
        .elements
        .iter()
        .enumerate()
        .filter(|(_, e)| e.kind.matrix() == MatrixKind::Stiffness && e.loss != 0.0)
        .map(|(i, _)| i)
        .collect();
    if !lossy.is_empty() {
        return Err(StateSpaceError::Hysteretic(lossy));
    }
    if !model.delayed.is_empty() {
        return Err(StateSpaceError::Delayed((0..model.delayed.len()).collect()));
    }
    let nf = model.n_free;
    let n = model.n_coords();
    let mats = &model.matrices;

    // Each output as (form, derivative order, factor).
    let rows: Vec<(&qcar_model::LinearForm, usize, f64)> = model
        .outputs
        .iter()
        .map(|o| match &o.kind {
            OutputKind::Displacement(f) => (f, 0, 1.0),
            OutputKind::Velocity(f) => (f, 1, 1.0),
            OutputKind::Acceleration(f) => (f, 2, 1.0),
            OutputKind::Force { element } => {
                let e = &model.elements[*element];
                let order = match e.kind.matrix() {
                    MatrixKind::Stiffness => 0,
                    MatrixKind::Damping => 1,
                    MatrixKind::Mass => 2,
                };
                (&e.form, order, e.coefficient)
            }
        })
        .collect();

    // The highest derivative of each prescribed coordinate that a damper, an inertial
    // element or an output needs (0: none, it enters through B and D), and which free
    // coordinates need an acceleration state.
    let mut order = vec![0usize; n];
    let mut needs_acc = vec![false; nf];
    for t in mats.damping.triplet_iter() {
        if t.row < nf && t.col >= nf && *t.val != 0.0 {
            order[t.col] = order[t.col].max(1);
        }
    }
    for t in mats.mass.triplet_iter() {
        if t.row < nf && t.col >= nf && *t.val != 0.0 {
            order[t.col] = 2;
        }
    }
    for (form, k, _) in &rows {
        for &(i, c) in &form.terms {
            if c == 0.0 {
                continue;
            }
            if i < nf {
                needs_acc[i] |= *k == 2;
            } else {
                order[i] = order[i].max(*k);
            }
        }
    }

    let mut states: Vec<String> = Vec::new();
    for prefix in ["x", "v"] {
        states.extend(
            model.coords[..nf]
                .iter()
                .map(|c| format!("{prefix}:{}", c.name)),
        );
    }
    let mut acc_state = vec![usize::MAX; nf];
    for i in 0..nf {
        if needs_acc[i] {
            acc_state[i] = states.len();
            states.push(format!("a:{}", model.coords[i].name));
        }
    }
    // The input (column of B) of each prescribed coordinate, and its auxiliary states.
    let mut input_of = vec![usize::MAX; n];
    for (j, input) in model.inputs.iter().enumerate() {
        if let InputKind::Displacement { coord } = input.kind {
            input_of[coord] = j;
        }
    }
    let mut aux = vec![Vec::new(); n];
    for p in nf..n {
        debug_assert_eq!(model.coords[p].kind, CoordKind::Input);
        if order[p] == 0 || input_of[p] == usize::MAX {
            continue;
        }
        let name = &model.coords[p].name;
        for prime in ["", "'", "''"].iter().take(order[p] + 1) {
            aux[p].push(states.len());
            states.push(format!("u{prime}:{name}"));
        }
    }
    let ns = states.len();
    let (mut e, mut a, mut b, mut c, mut d) = (
        Builder::new(),
        Builder::new(),
        Builder::new(),
        Builder::new(),
        Builder::new(),
    );
    // `k`-th derivative of prescribed coordinate `p`.
    let term = |p: usize, k: usize| -> Option<Term> {
        if input_of[p] == usize::MAX {
            // A prescribed coordinate of no independent input cannot happen without delays.
            return None;
        }
        match aux[p].get(k) {
            Some(&s) => Some(Term::State(s)),
            None if k == 0 => Some(Term::Direct(input_of[p])),
            None => None,
        }
    };

    // x' = v.
    for i in 0..nf {
        e.add(i, i, 1.0);
        a.add(i, nf + i, 1.0);
    }
    // M_ff v' = -K x - C v - (K_fp u + C_fp u' + M_fp u'') + F.
    let mut coupling = |row: usize, col: usize, k: usize, v: f64, a: &mut Builder| {
        if col < nf {
            let state = if k == 0 { col } else { nf + col };
            a.add(nf + row, state, -v);
        } else {
            match term(col, k) {
                Some(Term::State(s)) => a.add(nf + row, s, -v),
                Some(Term::Direct(j)) => b.add(nf + row, j, -v),
                None => {}
            }
        }
    };
    for t in mats.stiffness.triplet_iter() {
        if t.row < nf {
            coupling(t.row, t.col, 0, t.val.re, &mut a);
        }
    }
    for t in mats.damping.triplet_iter() {
        if t.row < nf {
            coupling(t.row, t.col, 1, *t.val, &mut a);
        }
    }
    for t in mats.mass.triplet_iter() {
        if t.row < nf {
            if t.col < nf {
                e.add(nf + t.row, nf + t.col, *t.val);
            } else if let Some(Term::State(s)) = term(t.col, 2) {
                a.add(nf + t.row, s, -*t.val);
            }
        }
    }
    for (j, input) in model.inputs.iter().enumerate() {
        if let InputKind::Force { form } = &input.kind {
            for &(i, v) in &form.terms {
                if i < nf {
                    b.add(nf + i, j, v);
                }
            }
        }
    }
    // v' = a.
    for (i, &row) in acc_state.iter().enumerate() {
        if row != usize::MAX {
            e.add(row, nf + i, 1.0);
            a.add(row, row, 1.0);
        }
    }
    // 0 = -u + IN, then u' = (u)', u'' = (u')'.
    for p in nf..n {
        for (k, &s) in aux[p].iter().enumerate() {
            if k == 0 {
                a.add(s, s, -1.0);
                b.add(s, input_of[p], 1.0);
            } else {
                e.add(s, aux[p][k - 1], 1.0);
                a.add(s, s, 1.0);
            }
        }
    }
    // y = C x + D u.
    for (o, (form, k, factor)) in rows.iter().enumerate() {
        for &(i, v) in &form.terms {
            let v = v * factor;
            if i < nf {
                let s = match k {
                    0 => i,
                    1 => nf + i,
                    _ => acc_state[i],
                };
                c.add(o, s, v);
            } else {
                match term(i, *k) {
                    Some(Term::State(s)) => c.add(o, s, v),
                    Some(Term::Direct(j)) => d.add(o, j, v),
                    None => {}
                }
            }
        }
    }
    let (ni, no) = (model.inputs.len(), model.outputs.len());
    Ok(StateSpace {
        states,
        inputs: model.inputs.iter().map(|i| i.name.clone()).collect(),
        outputs: model.outputs.iter().map(|o| o.name.clone()).collect(),
        e: e.finish(ns, ns),
        a: a.finish(ns, ns),
        b: b.finish(ns, ni),
        c: c.finish(no, ns),
        d: d.finish(no, ni),
    })
}
