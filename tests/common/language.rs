//! The random networks of [`super::networks`], written through the whole language rather
//! than the core statements: coefficients as params with units, lets, case entries and
//! `--set` overrides; terminals as `point`s and as forms with cancelling terms; elements
//! inside components (also nested) placed with `use`; coordinates declared in `for` loops
//! under indexed names; a chain of masses from a component with loops (the test's own or
//! the shipped `chain` of `models/lib/tires.qcar`, imported); statements in shuffled order,
//! some joined with `;` or continued with `\`.
//!
//! The network's description (`Net`) is extended to match what the text adds, so the
//! dense reference of `networks` checks the compiled model as it is.

#![allow(dead_code)]

use super::networks::{Element, Form, Kind, Net, Output, Rng, generate};
use std::fmt::Write;

/// A generated model: the network (its `text` is the language rendering), the case to
/// select and the `--set` overrides to give, as `NAME`, `EXPR`.
pub struct LanguageNet {
    pub net: Net,
    pub case: Option<String>,
    pub set: Vec<(String, String)>,
}

#[derive(Clone, Copy)]
enum Dim {
    Stiffness,
    Damping,
    Mass,
    Number,
}

/// A literal of `v` in one of the units of `dim`, or as a bare number (the SI value).
fn literal(rng: &mut Rng, v: f64, dim: Dim) -> String {
    let choice = rng.below(3);
    literal_as(choice, v, dim)
}

/// A literal of `v` with a unit (unless `dim` is a pure number): an overridden param's
/// default needs one for an override with a unit to be accepted.
fn literal_with_unit(rng: &mut Rng, v: f64, dim: Dim) -> String {
    let choice = rng.below(2);
    literal_as(choice, v, dim)
}

fn literal_as(choice: usize, v: f64, dim: Dim) -> String {
    match (dim, choice) {
        (Dim::Stiffness, 0) => format!("{:?} kN/m", v / 1000.0),
        (Dim::Stiffness, 1) => format!("{v:?} N/m"),
        (Dim::Damping, 0) => format!("{:?} kN*s/m", v / 1000.0),
        (Dim::Damping, 1) => format!("{v:?} N*s/m"),
        (Dim::Mass, 0) => format!("{:?} g", v * 1000.0),
        (Dim::Mass, 1) => format!("{v:?} kg"),
        // A bare number in a slot is the SI value.
        _ => format!("{v:?}"),
    }
}

struct Writer {
    rng: Rng,
    /// Top-level statements, each one item (a block is one item); shuffled at the end.
    items: Vec<String>,
    /// Entries of `case real { ... }`, selected at compile time.
    case_entries: Vec<String>,
    set: Vec<(String, String)>,
    n_values: usize,
    n_points: usize,
    components: std::collections::BTreeSet<&'static str>,
    /// Text names of the coordinates, in the network's order.
    names: Vec<String>,
}

impl Writer {
    /// An expression for the value `v`: a literal, or a param, a let, a case entry or a
    /// `--set` override that gives it.
    fn value(&mut self, v: f64, dim: Dim) -> String {
        let name = format!("v{}", self.n_values);
        self.n_values += 1;
        let lit = literal(&mut self.rng, v, dim);
        match self.rng.below(6) {
            0 => lit,
            1 => {
                self.items.push(format!("param {name} = {lit}"));
                name
            }
            2 => {
                let half = literal(&mut self.rng, v / 2.0, dim);
                self.items.push(format!("param {name}_half = {half}"));
                self.items.push(format!("let {name} = 2 * {name}_half"));
                name
            }
            3 => {
                // A wrong default that the selected case corrects.
                let wrong = literal_with_unit(&mut self.rng, 3.0 * v + 1.0, dim);
                self.items.push(format!("param {name} = {wrong}"));
                self.case_entries.push(format!("{name} = {lit}"));
                name
            }
            4 => {
                let wrong = literal_with_unit(&mut self.rng, 5.0 * v + 2.0, dim);
                self.items.push(format!("param {name} = {wrong}"));
                // On the command line a dimensioned param needs a unit.
                let set = match dim {
                    Dim::Stiffness => format!("{v:?}N/m"),
                    Dim::Damping => format!("{v:?} N*s/m"),
                    Dim::Mass => format!("{:?}g", v * 1000.0),
                    Dim::Number => format!("{v:?}"),
                };
                self.set.push((name.clone(), set));
                name
            }
            _ => format!("({lit})"),
        }
    }

    /// A form in the language: terms written in varied ways, sometimes with a term that
    /// cancels, sometimes through a `point`.
    fn form(&mut self, form: &Form) -> String {
        let mut s = String::new();
        for (i, &c) in form.iter().enumerate() {
            if c == 0.0 {
                continue;
            }
            let name = &self.names[i];
            let term = if c == 1.0 {
                name.clone()
            } else if c == -1.0 {
                format!("(-{name})")
            } else {
                match self.rng.below(3) {
                    0 => format!("({c:?})*{name}"),
                    1 => format!("{name}*({c:?})"),
                    _ => format!("({:?})*{name}/2", 2.0 * c),
                }
            };
            if !s.is_empty() {
                s.push_str(" + ");
            }
            s.push_str(&term);
        }
        if s.is_empty() {
            return "ground".into();
        }
        if self.rng.chance(0.15) {
            let extra = self.names[self.rng.below(self.names.len())].clone();
            s = format!("({s} + {extra}) - {extra}");
        }
        if self.rng.chance(0.2) {
            let name = format!("pt{}", self.n_points);
            self.n_points += 1;
            self.items.push(format!("point {name} = {s}"));
            return name;
        }
        s
    }
}

const COMPONENTS: &[(&str, &str)] = &[
    (
        "spr",
        "component spr (stiff, eta = 0) (p, q) {\n    spring s (p, q) k = stiff, loss = eta\n}",
    ),
    (
        "dmp",
        "component dmp (visc) (p, q) {\n    damper s (p, q) c = visc\n}",
    ),
    (
        "inr",
        "component inr (inert) (p, q) {\n    inerter s (p, q) b = inert\n}",
    ),
    (
        "lvr",
        "component lvr (arm_ratio, arm_mass) (base, load) {\n    lever s (base, load) ratio = arm_ratio, mass = arm_mass\n}",
    ),
    (
        "pmass",
        "component pmass (pm) (p) {\n    mass s = pm at p\n}",
    ),
    (
        "wrap",
        "component wrap (stiff, eta) (p, q) {\n    use spr inner (stiff = stiff, eta = eta) (p, q)\n}",
    ),
    (
        "chn",
        "component chn (n, m_each, k_each, eta = 0) (a, b) {\n    for i in 1 .. n {\n        mass m[i] = m_each\n    }\n    spring s[1] (a, m[1]) k = k_each, loss = eta\n    for i in 2 .. n {\n        spring s[i] (m[i-1], m[i]) k = k_each, loss = eta\n    }\n    spring s[n+1] (m[n], b) k = k_each, loss = eta\n}",
    ),
];

fn unit(n: usize, i: usize) -> Form {
    let mut f = vec![0.0; n];
    f[i] = 1.0;
    f
}

/// Adds `count` free coordinates named `names` after the existing free ones.
fn insert_free(net: &mut Net, names: &[String]) {
    let at = net.n_free;
    let grow = |f: &mut Form| {
        for _ in names {
            f.insert(at, 0.0);
        }
    };
    for e in &mut net.elements {
        grow(&mut e.p);
        if let Some(q) = &mut e.q {
            grow(q);
        }
    }
    if let Some(f) = &mut net.force {
        grow(f);
    }
    for (_, _, o) in &mut net.outputs {
        match o {
            Output::Disp(f) | Output::Vel(f) | Output::Acc(f) => grow(f),
            Output::Force(_) => {}
        }
    }
    for (k, name) in names.iter().enumerate() {
        net.names.insert(at + k, name.clone());
    }
    net.n_free += names.len();
}

/// The network of `seed` (as [`generate`] makes it, plus a chain and node dampers), in
/// the language.
pub fn generate_language(seed: u64) -> LanguageNet {
    let mut net = generate(seed);
    let mut rng = Rng(seed ^ 0x1A46_0A6E);
    let n_mass = net.masses.len();
    let n_node = net.n_free - n_mass;
    let n_old = net.names.len();

    // Text names: masses and nodes indexed, inputs as they are (they name responses).
    let mut names: Vec<String> = Vec::new();
    names.extend((0..n_mass).map(|i| format!("mc[{i}]")));
    names.extend((0..n_node).map(|i| format!("nd[{i}]")));
    names.extend(net.names[n_mass + n_node..].iter().cloned());

    // A chain of equal masses and springs between a form of the network and another form
    // (or ground): 0 to 3 masses.
    let chain = rng.below(4);
    let library = rng.chance(0.5);
    let mut chain_line = None;
    let mut chain_elements = Vec::new();
    if chain > 0 {
        let a = {
            let mut f = unit(n_old, rng.below(n_old));
            if rng.chance(0.3) {
                f[rng.below(n_old)] += 0.5;
            }
            f
        };
        let b = rng.chance(0.6).then(|| unit(n_old, rng.below(n_old)));
        let m_each = rng.log_uniform(0.05, 3.0);
        let k_each = rng.log_uniform(100.0, 1e4);
        let loss = rng.uniform(0.02, 0.2);
        chain_line = Some((a.clone(), b.clone(), m_each, k_each, loss));
        let chain_names: Vec<String> = (1..=chain).map(|i| format!("ch.m[{i}]")).collect();
        let at = net.n_free;
        insert_free(&mut net, &chain_names);
        for (k, name) in chain_names.iter().enumerate() {
            names.insert(at + k, name.clone());
        }
        let n = net.names.len();
        let widen = |f: &Form| {
            let mut g = f.clone();
            for _ in 0..chain {
                g.insert(at, 0.0);
            }
            g
        };
        let spring = |name: String, p: Form, q: Option<Form>| Element {
            name,
            kind: Kind::Spring { k: k_each, loss },
            p,
            q,
        };
        for i in 0..chain {
            chain_elements.push(Element {
                name: format!("ch.m[{}]", i + 1),
                kind: Kind::MassAt { m: m_each },
                p: unit(n, at + i),
                q: None,
            });
        }
        chain_elements.push(spring("ch.s[1]".into(), widen(&a), Some(unit(n, at))));
        for i in 2..=chain {
            chain_elements.push(spring(
                format!("ch.s[{i}]"),
                unit(n, at + i - 2),
                Some(unit(n, at + i - 1)),
            ));
        }
        chain_elements.push(spring(
            format!("ch.s[{}]", chain + 1),
            unit(n, at + chain - 1),
            b.as_ref().map(&widen),
        ));
        if let Some(line) = &mut chain_line {
            line.0 = widen(&line.0);
            line.1 = line.1.as_ref().map(&widen);
        }
    }
    let n = net.names.len();

    let mut w = Writer {
        rng: Rng(seed ^ 0x5EED),
        items: Vec::new(),
        case_entries: Vec::new(),
        set: Vec::new(),
        n_values: 0,
        n_points: 0,
        components: Default::default(),
        names,
    };

    // Coordinates: masses one by one, nodes in a loop, inputs as they are.
    for (i, &m) in net.masses.clone().iter().enumerate() {
        let v = w.value(m, Dim::Mass);
        w.items.push(format!("mass mc[{i}] = {v}"));
    }
    if n_node > 0 {
        w.items.push(format!(
            "for i in 0 .. {} {{\n    node nd[i]\n}}",
            n_node - 1
        ));
    }
    for name in &net.names[net.n_free..] {
        w.items.push(format!("input {name}"));
    }

    // Elements: as statements, or through a component.
    let mut elements = std::mem::take(&mut net.elements);
    for el in &mut elements {
        // A grounded element written `(ground, x)`: d = -x, the same matrices, the
        // opposite force, so the description swaps its terminals.
        if el.q.is_none() && !matches!(el.kind, Kind::MassAt { .. }) && w.rng.chance(0.2) {
            el.q = Some(std::mem::replace(&mut el.p, vec![0.0; n]));
        }
        let p = w.form(&el.p);
        let q = el.q.as_ref().map(|q| w.form(q));
        let through = w.rng.chance(0.4);
        let base = el.name.clone();
        let both = |p: &str, q: &Option<String>| match q {
            Some(q) => format!("({p}, {q})"),
            None => format!("({p}, ground)"),
        };
        let line = match (el.kind, through) {
            (Kind::Spring { k, loss }, false) => {
                let (k, loss) = (w.value(k, Dim::Stiffness), w.value(loss, Dim::Number));
                let terminals = match &q {
                    Some(q) => format!("({p}, {q})"),
                    None => format!("({p})"),
                };
                format!("spring {base} {terminals} k = {k}, loss = {loss}")
            }
            (Kind::Spring { k, loss }, true) => {
                let (k, loss) = (w.value(k, Dim::Stiffness), w.value(loss, Dim::Number));
                if w.rng.chance(0.3) {
                    w.components.insert("spr");
                    w.components.insert("wrap");
                    el.name = format!("{base}.inner.s");
                    format!(
                        "use wrap {base} (stiff = {k}, eta = {loss}) {}",
                        both(&p, &q)
                    )
                } else {
                    w.components.insert("spr");
                    el.name = format!("{base}.s");
                    format!(
                        "use spr {base} (stiff = {k}, eta = {loss}) {}",
                        both(&p, &q)
                    )
                }
            }
            (Kind::Damper { c }, false) => {
                let c = w.value(c, Dim::Damping);
                format!("damper {base} {} c = {c}", both(&p, &q))
            }
            (Kind::Damper { c }, true) => {
                let c = w.value(c, Dim::Damping);
                w.components.insert("dmp");
                el.name = format!("{base}.s");
                format!("use dmp {base} (visc = {c}) {}", both(&p, &q))
            }
            (Kind::Inerter { b }, false) => {
                let b = w.value(b, Dim::Mass);
                format!("inerter {base} {} b = {b}", both(&p, &q))
            }
            (Kind::Inerter { b }, true) => {
                let b = w.value(b, Dim::Mass);
                w.components.insert("inr");
                el.name = format!("{base}.s");
                format!("use inr {base} (inert = {b}) {}", both(&p, &q))
            }
            (Kind::Lever { ratio, mass }, through) => {
                let (r, m) = (w.value(ratio, Dim::Number), w.value(mass, Dim::Mass));
                let q = q.expect("a lever has two terminals");
                if through {
                    w.components.insert("lvr");
                    el.name = format!("{base}.s");
                    format!("use lvr {base} (arm_ratio = {r}, arm_mass = {m}) ({p}, {q})")
                } else {
                    format!("lever {base} ({p}, {q}) ratio = {r}, mass = {m}")
                }
            }
            (Kind::MassAt { m }, through) => {
                let m = w.value(m, Dim::Mass);
                if through {
                    w.components.insert("pmass");
                    el.name = format!("{base}.s");
                    format!("use pmass {base} (pm = {m}) ({p})")
                } else {
                    format!("mass {base} = {m} at {p}")
                }
            }
        };
        w.items.push(line);
    }

    if let Some((a, b, m_each, k_each, loss)) = chain_line {
        let (pa, pb) = (
            w.form(&a),
            b.as_ref().map_or("ground".into(), |b| w.form(b)),
        );
        if library {
            // The shipped chain: n - 1 masses of m_total / (n - 1), n springs of n * k_total.
            let m_total = w.value(m_each * chain as f64, Dim::Mass);
            let k_total = w.value(k_each / (chain + 1) as f64, Dim::Stiffness);
            let loss = w.value(loss, Dim::Number);
            w.items.push("import \"../lib/tires.qcar\"".into());
            w.items.push(format!(
                "use chain ch (n = {}, m_total = {m_total}, k_total = {k_total}, loss = {loss}) ({pa}, {pb})",
                chain + 1
            ));
        } else {
            let (m, k, loss) = (
                w.value(m_each, Dim::Mass),
                w.value(k_each, Dim::Stiffness),
                w.value(loss, Dim::Number),
            );
            w.components.insert("chn");
            w.items.push(format!(
                "use chn ch (n = {chain}, m_each = {m}, k_each = {k}, eta = {loss}) ({pa}, {pb})"
            ));
        }
        let first = elements.len();
        elements.extend(chain_elements);
        // Observe the chain: a mass's displacement or a spring's force.
        let o = net.outputs.len();
        if w.rng.chance(0.5) {
            let e = first + w.rng.below(elements.len() - first);
            let expr = format!("force({})", elements[e].name);
            net.outputs.push((format!("o{o}"), expr, Output::Force(e)));
        } else {
            let at = net.n_free - chain + w.rng.below(chain);
            net.outputs
                .push((format!("o{o}"), String::new(), Output::Disp(unit(n, at))));
        }
    }

    // Dampers from every node to ground, in a loop.
    if n_node > 0 && rng.chance(0.5) {
        let c = rng.log_uniform(0.1, 50.0);
        let v = w.value(c, Dim::Damping);
        w.items.push(format!(
            "for j in 0 .. {} {{\n    damper dn[j] (nd[j]) c = {v}\n}}",
            n_node - 1
        ));
        for j in 0..n_node {
            elements.push(Element {
                name: format!("dn[{j}]"),
                kind: Kind::Damper { c },
                p: unit(n, n_mass + j),
                q: None,
            });
        }
    }
    net.elements = elements;

    if let Some(f) = net.force.clone() {
        let f = w.form(&f);
        w.items.push(format!("force push at {f}"));
    }
    for k in 0..net.outputs.len() {
        let expr = match net.outputs[k].2.clone() {
            Output::Disp(f) => w.form(&f),
            Output::Vel(f) => format!("vel({})", w.form(&f)),
            Output::Acc(f) => format!("acc({})", w.form(&f)),
            Output::Force(e) => format!("force({})", net.elements[e].name),
        };
        w.items
            .push(format!("output {} = {expr}", net.outputs[k].0));
        net.outputs[k].1 = expr;
    }

    let case = (!w.case_entries.is_empty()).then(|| "real".to_string());
    if case.is_some() {
        let entries = w.case_entries.join("\n    ");
        w.items.push(format!("case real {{\n    {entries}\n}}"));
        w.items.push("case other { }".into());
    }
    for c in w.components.clone() {
        let text = COMPONENTS.iter().find(|(n, _)| *n == c).unwrap().1;
        w.items.push(text.to_string());
    }

    // Any order: statements may come before the names they use.
    let mut items = std::mem::take(&mut w.items);
    if w.rng.chance(0.7) {
        for i in (1..items.len()).rev() {
            items.swap(i, w.rng.below(i + 1));
        }
    }
    let mut text = format!("model random_language \"seed {seed}\"\n");
    for item in items {
        let single = !item.contains('\n');
        match w.rng.below(8) {
            0 if single => write!(text, "{item}; ").unwrap(),
            1 if single && item.contains(", ") => {
                writeln!(text, "{}", item.replacen(", ", ", \\\n    ", 1)).unwrap()
            }
            _ => writeln!(text, "{item}").unwrap(),
        }
    }
    text.push('\n');
    net.text = text;
    LanguageNet {
        net,
        case,
        set: w.set,
    }
}
