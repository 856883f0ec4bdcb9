//! Checks on the lowered network: coordinates that no spring ties to ground or an input
//! (a warning: rigid-body motion), coordinates whose motion nothing determines (an error:
//! a singular pencil), params nothing uses, a model without inputs or outputs.
//!
//! Architecture invariant: checks read the lowered coordinates and elements and only
//! report; they never change the model or evaluate an expression.

use crate::model::{CoordKind, Coordinate, Element, ElementKind};
use qcar_syntax::{Diagnostic, Span, name_list};

/// Coordinates that no chain of springs connects to ground or to a prescribed
/// coordinate: their static position is undetermined (a rigid-body mode of `K`).
/// `grounded[e]`: element `e` also holds against ground (a one-terminal or grounded
/// element, a lever).
///
/// Union-find over the springs, ground as node `n`: an element acting on a combination of
/// several coordinates joins all of them, and ground too when its coefficients do not sum
/// to zero (its `d` changes under a rigid translation of every coordinate).
pub(crate) fn floating_coordinates(
    coords: &[Coordinate],
    elements: &[Element],
    grounded: &[bool],
) -> Vec<usize> {
    let n = coords.len();
    let mut parent: Vec<usize> = (0..=n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let join = |parent: &mut Vec<usize>, a: usize, b: usize| {
        let (a, b) = (root(parent, a), root(parent, b));
        if a != b {
            parent[a.min(b)] = a.max(b);
        }
    };
    // Ground and the inputs are anchors: join them all to node `n`.
    for (i, c) in coords.iter().enumerate() {
        if c.kind == CoordKind::Input {
            join(&mut parent, i, n);
        }
    }
    for (e, element) in elements.iter().enumerate() {
        if element.kind != ElementKind::Spring {
            continue;
        }
        let terms = &element.form.terms;
        let sum: f64 = terms.iter().map(|&(_, c)| c).sum();
        let size: f64 = terms.iter().map(|&(_, c)| c.abs()).sum();
        let to_ground = grounded[e] || sum.abs() > 1e-12 * size;
        let mut ends = terms.iter().map(|&(i, _)| i).chain(to_ground.then_some(n));
        if let Some(first) = ends.next() {
            for other in ends {
                join(&mut parent, first, other);
            }
        }
    }
    let anchor = root(&mut parent, n);
    (0..n).filter(|&i| root(&mut parent, i) != anchor).collect()
}

/// The warning for floating coordinates (see [`floating_coordinates`]).
pub(crate) fn floating_warning(coords: &[Coordinate], floating: &[usize]) -> Option<Diagnostic> {
    let first = *floating.first()?;
    let names = name_list(floating.iter().map(|&i| format!("`{}`", coords[i].name)));
    let mut d = Diagnostic::warning(
        coords[first].span,
        format!(
            "{names} {} no spring path to ground or an input: rigid-body motion (K is singular at 0 Hz)",
            if floating.len() == 1 { "has" } else { "have" }
        ),
    );
    for &i in floating.iter().skip(1).take(8) {
        d = d.with_label(coords[i].span, "also floating");
    }
    Some(d.with_hint("tie the coordinate to ground or an input with a spring, or expect an infinite response at 0 Hz"))
}

/// Warnings for a model with nothing to excite it or nothing to observe.
pub(crate) fn io_warnings(model_span: Span, inputs: usize, outputs: usize) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    if inputs == 0 {
        out.push(
            Diagnostic::warning(
                model_span,
                "the model has no inputs: there is nothing to excite it",
            )
            .with_hint(
                "declare a base motion with `input NAME` or a force with `force NAME at FORM`",
            ),
        );
    }
    if outputs == 0 {
        out.push(
            Diagnostic::warning(
                model_span,
                "the model has no outputs: frequency responses will be empty",
            )
            .with_hint("add e.g. `output T = body`"),
        );
    }
    out
}

/// One error per dangling coordinate and per group of coordinates that move with
/// nothing resisting, at the line that declared the (first) coordinate.
pub(crate) fn undetermined_errors(
    coords: &[Coordinate],
    found: &[Undetermined],
) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    const NAMED: usize = 4;
    for u in found {
        let d = match u {
            Undetermined::Dangling(i) => Diagnostic::error(
                coords[*i].span,
                format!(
                    "no element acts on `{}`: its motion is undetermined at every frequency (the network's equations are singular)",
                    coords[*i].name
                ),
            )
            .with_hint("connect it with a spring (or another element), or remove it"),
            Undetermined::Group(group) => {
                let mut names: Vec<String> = group
                    .iter()
                    .take(NAMED)
                    .map(|&i| format!("`{}`", coords[i].name))
                    .collect();
                if group.len() > NAMED {
                    names.push(format!("{} more", group.len() - NAMED));
                }
                let list = match names.len() {
                    1 => names[0].clone(),
                    n => format!("{} and {}", names[..n - 1].join(", "), names[n - 1]),
                };
                let mut d = Diagnostic::error(
                    coords[group[0]].span,
                    format!(
                        "{list} can move with no mass, damper or spring resisting: det(s^2 M + s C + K) is zero at every s, so no response, pole or zero exists"
                    ),
                );
                for &i in group.iter().skip(1).take(NAMED - 1) {
                    d = d.with_label(coords[i].span, "also free to move");
                }
                d.with_hint("tie these coordinates to ground, an input or a mass with a spring, give one of them a mass, or remove them")
            }
        };
        out.push(d);
    }
    out
}

/// The elements' free terms, one row an element (zero-coefficient elements and empty rows
/// left out), back to back: one allocation, not one an element.
struct Rows {
    ptr: Vec<usize>,
    terms: Vec<(usize, f64)>,
}

impl Rows {
    fn of(n_free: usize, elements: &[Element]) -> Rows {
        let mut ptr = Vec::with_capacity(elements.len() + 1);
        let mut terms = Vec::with_capacity(2 * elements.len());
        ptr.push(0);
        for e in elements.iter().filter(|e| e.coefficient != 0.0) {
            let free = e
                .form
                .terms
                .iter()
                .filter(|&&(i, c)| i < n_free && c != 0.0);
            terms.extend(free);
            if terms.len() > *ptr.last().expect("starts with 0") {
                ptr.push(terms.len());
            }
        }
        Rows { ptr, terms }
    }

    fn len(&self) -> usize {
        self.ptr.len() - 1
    }

    fn iter(&self) -> impl Iterator<Item = &[(usize, f64)]> {
        self.ptr.windows(2).map(|w| &self.terms[w[0]..w[1]])
    }
}

impl std::ops::Index<usize> for Rows {
    type Output = [(usize, f64)];
    fn index(&self, k: usize) -> &[(usize, f64)] {
        &self.terms[self.ptr[k]..self.ptr[k + 1]]
    }
}

/// Free coordinates whose motion no equation determines: the network's pencil
/// `s^2 M + s C + K` restricted to the free coordinates is singular at every `s`.
#[derive(Debug, Clone, PartialEq)]
pub enum Undetermined {
    /// A free coordinate that no element (with a nonzero coefficient) acts on.
    Dangling(usize),
    /// Free coordinates that can move together (along a common null vector of every
    /// element's form) with no element resisting; the ones the null vector moves most,
    /// largest first.
    Group(Vec<usize>),
}

/// Components (of the coordinates left undetermined by the propagation) up to this size
/// get a dense rank check; larger ones only the rigid-translation test.
pub const DENSE_RANK_LIMIT: usize = 400;

/// The free coordinates along which every element form vanishes, `n_free` being the
/// number of free coordinates (indices `0..n_free`).
///
/// Each element adds `coefficient * d d^T` (complex `k (1 + i loss)` for a spring) to one
/// of `M`, `C`, `K`, so a vector `v` of the free coordinates with `d_e . v = 0` for every
/// element makes `(s^2 M + s C + K) v = 0` at every `s`: the pencil is singular and no
/// response, pole or zero exists. For a passive network (every coefficient and loss
/// factor >= 0) the converse holds too: at `s = 1`, `M + C + K` is a sum of positive
/// semidefinite terms (plus `i` times one), singular only on the common null space of
/// all of them. So this finds exactly the singular pencils of passive networks, and
/// singular pencils (never a false one) of the others.
///
/// The null space of the matrix whose rows are the forms is found without a dense
/// factorisation of the whole network:
/// 1. a row with a single nonzero term pins its coordinate to zero (a mass on its own
///    coordinate, a spring to ground or to an input); removing pinned coordinates from
///    every row pins more (a chain hanging from ground is pinned link by link). This is
///    exact, no rounding involved.
/// 2. What is left falls into connected components (rows join the coordinates they
///    share), whose null spaces are independent. A component all of whose rows sum to
///    zero moves rigidly (the vector of ones is a null vector: springs, dampers and
///    inerters between massless nodes, tied to nothing else); a component of at most
///    [`DENSE_RANK_LIMIT`] coordinates gets a dense singular value decomposition of its
///    rows (scaled to unit rows and columns), rank-deficient below `64 eps n` relative.
///    Larger components that pass neither test are not checked.
pub fn undetermined_coordinates(n_free: usize, elements: &[Element]) -> Vec<Undetermined> {
    // The rows: each element's free terms (zero-coefficient elements add nothing).
    let rows = Rows::of(n_free, elements);
    // Coordinate -> rows (CSR).
    let mut start = vec![0usize; n_free + 1];
    for r in rows.iter() {
        for &(i, _) in r {
            start[i + 1] += 1;
        }
    }
    for i in 0..n_free {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut rows_of = vec![0usize; start[n_free]];
    for (k, r) in rows.iter().enumerate() {
        for &(i, _) in r {
            rows_of[fill[i]] = k;
            fill[i] += 1;
        }
    }
    let mut found = Vec::new();
    for i in 0..n_free {
        if start[i] == start[i + 1] {
            found.push(Undetermined::Dangling(i));
        }
    }
    // 1. Propagation of pinned coordinates.
    let mut pinned = vec![false; n_free];
    let mut open: Vec<usize> = rows.iter().map(<[_]>::len).collect();
    let mut queue: Vec<usize> = (0..rows.len()).filter(|&k| open[k] == 1).collect();
    while let Some(k) = queue.pop() {
        if open[k] != 1 {
            continue;
        }
        let Some(&(i, _)) = rows[k].iter().find(|&&(i, _)| !pinned[i]) else {
            continue;
        };
        pinned[i] = true;
        for &other in &rows_of[start[i]..start[i + 1]] {
            open[other] -= 1;
            if open[other] == 1 {
                queue.push(other);
            }
        }
    }
    // 2. Components of what is left (union-find over the rows' open terms).
    let mut parent: Vec<usize> = (0..n_free).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for r in rows.iter() {
        let mut first = None;
        for &(i, _) in r.iter().filter(|&&(i, _)| !pinned[i]) {
            match first {
                None => first = Some(i),
                Some(f) => {
                    let (a, b) = (root(&mut parent, f), root(&mut parent, i));
                    if a != b {
                        parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
    }
    let mut members: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n_free {
        if !pinned[i] && start[i] < start[i + 1] {
            let r = root(&mut parent, i);
            members.entry(r).or_default().push(i);
        }
    }
    let mut component_rows: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for (k, r) in rows.iter().enumerate() {
        if let Some(&(i, _)) = r.iter().find(|&&(i, _)| !pinned[i]) {
            component_rows
                .entry(root(&mut parent, i))
                .or_default()
                .push(k);
        }
    }
    for (r, coords) in members {
        let ks = component_rows.get(&r).map(Vec::as_slice).unwrap_or(&[]);
        let open_terms = |k: usize| rows[k].iter().filter(|&&(i, _)| !pinned[i]);
        let rigid = ks.iter().all(|&k| {
            let sum: f64 = open_terms(k).map(|&(_, c)| c).sum();
            let size: f64 = open_terms(k).map(|&(_, c)| c.abs()).sum();
            sum.abs() <= 1e-12 * size
        });
        if rigid {
            found.push(Undetermined::Group(coords));
        } else if coords.len() <= DENSE_RANK_LIMIT
            && let Some(null) = dense_null_vector(&coords, ks, &rows, &pinned)
        {
            found.push(Undetermined::Group(null));
        }
    }
    found
}

/// A null vector of a component's rows (dense SVD), as the component's coordinates it
/// moves by more than 1e-6 of its largest entry, largest first; `None` at full rank.
fn dense_null_vector(
    coords: &[usize],
    ks: &[usize],
    rows: &Rows,
    pinned: &[bool],
) -> Option<Vec<usize>> {
    let n = coords.len();
    let local: std::collections::HashMap<usize, usize> =
        coords.iter().enumerate().map(|(j, &i)| (i, j)).collect();
    // At least as many rows as columns, so that the SVD shows every null direction.
    let m = ks.len().max(n);
    let mut a = faer::Mat::<f64>::zeros(m, n);
    for (r, &k) in ks.iter().enumerate() {
        for &(i, c) in rows[k].iter().filter(|&&(i, _)| !pinned[i]) {
            a[(r, local[&i])] = c;
        }
    }
    // Unit rows, then unit columns (by powers of two: exact), so that units do not decide
    // the rank.
    for r in 0..m {
        let size = (0..n).map(|j| a[(r, j)].abs()).fold(0.0, f64::max);
        if size > 0.0 {
            let s = 2f64.powi(-size.log2().round() as i32);
            for j in 0..n {
                a[(r, j)] *= s;
            }
        }
    }
    for j in 0..n {
        let size = (0..m).map(|r| a[(r, j)].abs()).fold(0.0, f64::max);
        if size > 0.0 {
            let s = 2f64.powi(-size.log2().round() as i32);
            for r in 0..m {
                a[(r, j)] *= s;
            }
        }
    }
    let svd = a.svd().ok()?;
    let s = svd.S().column_vector();
    let largest = (0..n).map(|j| s[j]).fold(0.0, f64::max);
    let (j_min, smallest) = (0..n)
        .map(|j| (j, s[j]))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if smallest > 64.0 * f64::EPSILON * n as f64 * largest {
        return None;
    }
    let v = svd.V().col(j_min);
    let big = (0..n).map(|j| v[j].abs()).fold(0.0, f64::max);
    let mut moved: Vec<(usize, f64)> = (0..n)
        .filter(|&j| v[j].abs() > 1e-6 * big)
        .map(|j| (coords[j], v[j].abs()))
        .collect();
    moved.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    Some(moved.into_iter().map(|(i, _)| i).collect())
}

#[cfg(test)]
mod tests {
    use crate::CompileOptions;

    fn compile(body: &str) -> Result<crate::Model, Vec<String>> {
        let source = format!(
            "input road\nmass body = 10 kg\nspring s0 (road, body) k = 1 kN/m\noutput x = body\n{body}"
        );
        crate::compile_str(&source, &CompileOptions::default()).map_err(|d| {
            d.into_iter()
                .filter(|d| d.is_error())
                .map(|d| d.message)
                .collect()
        })
    }

    #[track_caller]
    fn refused(body: &str, needle: &str) {
        match compile(body) {
            Ok(_) => panic!("compiled, expected `{needle}`:\n{body}"),
            Err(e) => assert!(e.iter().any(|m| m.contains(needle)), "{e:?}"),
        }
    }

    #[test]
    fn floating_masses_are_a_rigid_body_mode_not_a_singular_pencil() {
        let m = compile("mass a = 1 kg\nmass b = 2 kg\nspring s (a, b) k = 10 N/m\n").unwrap();
        assert!(m.warnings.iter().any(|w| w.message.contains("rigid-body")));
    }

    #[test]
    fn a_node_chain_hanging_from_ground_or_an_input_is_determined() {
        let mut body = String::from("node n0\nspring g (n0) k = 1 N/m\n");
        for i in 1..200 {
            body += &format!("node n{i}\ndamper d{i} (n{}, n{i}) c = 1 N*s/m\n", i - 1);
        }
        compile(&body).unwrap();
        compile("node a\nnode b\nspring s (road, a) k = 1 N/m\ninerter i (a, b) b = 1 kg\n")
            .unwrap();
        // A node on a lever's base, the lever's load a mass.
        compile("node a\nlever l (a, body) ratio = 2, mass = 1 kg\nspring t (a) k = 1 N/m\n")
            .unwrap();
    }

    #[test]
    fn a_large_floating_group_of_nodes_is_named_with_a_count() {
        let mut body = String::from("node n0\n");
        for i in 1..1000 {
            body += &format!("node n{i}\nspring s{i} (n{}, n{i}) k = 1 N/m\n", i - 1);
        }
        refused(
            &body,
            "`n0`, `n1`, `n2`, `n3` and 996 more can move with no mass",
        );
    }

    #[test]
    fn a_dangling_node_and_a_node_on_a_zero_element_are_refused() {
        refused("node loose\n", "no element acts on `loose`");
        refused(
            "node a\ndamper d (a) c = 0 N*s/m\n",
            "no element acts on `a`",
        );
    }

    #[test]
    fn a_common_null_vector_of_general_forms_is_found() {
        // Every form sees `a`, `b`, `c` only through `a + b - 2c` and `b - c`: the direction
        // (1, 1, 1) moves nothing.
        refused(
            "node a\nnode b\nnode c\nspring p (a + b - 2*c, body) k = 1 N/m\n\
             spring q (b - c) k = 1 N/m\ndamper r (a + b - 2*c) c = 1 N*s/m\n",
            "can move with no mass",
        );
        // With one more independent form the network is determined.
        compile(
            "node a\nnode b\nnode c\nspring p (a + b - 2*c, body) k = 1 N/m\n\
             spring q (b - c) k = 1 N/m\ndamper r (a + b - 2*c) c = 1 N*s/m\nspring t (a - 3*b) k = 1 N/m\n",
        )
        .unwrap();
    }
}
