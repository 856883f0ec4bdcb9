//! Random networks in the core syntax, with their own dense description: what the
//! cross-checks compile with qcar and compute independently.

#![allow(dead_code)]

use super::dense_solve;
use qcar::c64;
use std::f64::consts::TAU;
use std::fmt::Write;

/// A tiny deterministic generator (splitmix64), so one proptest seed is one network.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        (self.uniform(lo.ln(), hi.ln())).exp()
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.uniform(0.0, 1.0) < p
    }
}

/// A linear form as the test sees it: dense coefficients over all coordinates.
pub type Form = Vec<f64>;

#[derive(Debug, Clone, Copy)]
pub enum Kind {
    Spring {
        k: f64,
        loss: f64,
    },
    Damper {
        c: f64,
    },
    Inerter {
        b: f64,
    },
    /// `lever (BASE, LOAD)`: mass at ratio*LOAD - (ratio-1)*BASE.
    Lever {
        ratio: f64,
        mass: f64,
    },
    MassAt {
        m: f64,
    },
}

pub struct Element {
    pub name: String,
    pub kind: Kind,
    /// For a lever: (BASE, LOAD); otherwise (p, q); `None` is ground / a missing terminal.
    pub p: Form,
    pub q: Option<Form>,
}

pub struct Net {
    pub names: Vec<String>,
    pub n_free: usize,
    pub masses: Vec<f64>,
    pub elements: Vec<Element>,
    pub force: Option<Form>,
    pub outputs: Vec<(String, String, Output)>,
    pub text: String,
}

#[derive(Clone)]
pub enum Output {
    Disp(Form),
    Vel(Form),
    Acc(Form),
    Force(usize),
}

pub fn write_form(names: &[String], form: &Form) -> String {
    let mut s = String::new();
    for (i, &c) in form.iter().enumerate() {
        if c == 0.0 {
            continue;
        }
        if !s.is_empty() {
            s.push_str(" + ");
        }
        if c == 1.0 {
            s.push_str(&names[i]);
        } else {
            write!(s, "({c:?})*{}", names[i]).unwrap();
        }
    }
    if s.is_empty() { "ground".into() } else { s }
}

pub fn unit(n: usize, i: usize) -> Form {
    let mut f = vec![0.0; n];
    f[i] = 1.0;
    f
}

/// A random terminal: a coordinate, a two-coordinate combination, or (rarely) ground.
fn random_form(rng: &mut Rng, n: usize) -> Form {
    let mut f = unit(n, rng.below(n));
    if rng.chance(0.25) {
        let j = rng.below(n);
        f[j] += rng.uniform(-2.0, 2.0);
    }
    f
}

pub fn generate(seed: u64) -> Net {
    generate_with(seed, false)
}

/// A random network; `lossless` drops every loss factor (a real pencil).
pub fn generate_with(seed: u64, lossless: bool) -> Net {
    generate_opts(seed, lossless, false)
}

/// A random lossless network without `mass` coordinates: one to three nodes, whose only
/// inertia is from inerters, levers and masses at forms (the extra elements, four to
/// nine of them), so `M_ff` is usually singular.
pub fn generate_massless(seed: u64) -> Net {
    generate_opts(seed, true, true)
}

fn generate_opts(seed: u64, lossless: bool, massless: bool) -> Net {
    let mut rng = Rng(seed);
    // The same draws either way, so `generate_with`'s networks do not change.
    let n_mass = 1 + rng.below(4);
    let n_node = rng.below(3);
    let (n_mass, n_node) = if massless {
        (0, n_node + 1)
    } else {
        (n_mass, n_node)
    };
    let n_input = 1 + rng.below(2);
    let n_free = n_mass + n_node;
    let n = n_free + n_input;
    let mut names: Vec<String> = Vec::new();
    names.extend((0..n_mass).map(|i| format!("m{i}")));
    names.extend((0..n_node).map(|i| format!("n{i}")));
    names.extend((0..n_input).map(|i| format!("y{i}")));

    let mut text = String::from("model random \"a random network\"\n");
    let masses: Vec<f64> = (0..n_mass).map(|_| rng.log_uniform(0.1, 10.0)).collect();
    // Declarations in shuffled-ish order: inputs first or last.
    let inputs_first = rng.chance(0.5);
    let declare_inputs = |text: &mut String| {
        for i in 0..n_input {
            writeln!(text, "input y{i}").unwrap();
        }
    };
    if inputs_first {
        declare_inputs(&mut text);
    }
    for (i, m) in masses.iter().enumerate() {
        // Alternate units so that unit scaling is exercised.
        if i % 2 == 0 {
            writeln!(text, "mass m{i} = {m:?} kg").unwrap();
        } else {
            writeln!(text, "mass m{i} = {:?} g", m * 1000.0).unwrap();
        }
    }
    for i in 0..n_node {
        writeln!(text, "node n{i}").unwrap();
    }
    if !inputs_first {
        declare_inputs(&mut text);
    }

    let mut elements = Vec::new();
    // A backbone of lossy springs ties every free coordinate to an earlier coordinate, an
    // input or ground, so Z_ff is nonsingular at every frequency (Im Z is definite).
    for i in 0..n_free {
        let choice = rng.below(i + n_input + 1);
        let q = if choice < i {
            Some(unit(n, choice))
        } else if choice < i + n_input {
            Some(unit(n, n_free + choice - i))
        } else {
            None
        };
        elements.push(Element {
            name: format!("b{i}"),
            kind: Kind::Spring {
                k: rng.log_uniform(10.0, 1e4),
                loss: if lossless {
                    0.0
                } else {
                    rng.uniform(0.02, 0.3)
                },
            },
            p: unit(n, i),
            q,
        });
    }
    let extra = rng.below(6) + if massless { 4 } else { 0 };
    for e in 0..extra {
        let kind = match rng.below(5) {
            0 => Kind::Spring {
                k: rng.log_uniform(10.0, 1e4),
                loss: if lossless || rng.chance(0.5) {
                    0.0
                } else {
                    rng.uniform(0.0, 0.2)
                },
            },
            1 => Kind::Damper {
                c: rng.log_uniform(0.1, 100.0),
            },
            2 => Kind::Inerter {
                b: rng.log_uniform(0.01, 5.0),
            },
            3 => Kind::Lever {
                ratio: rng.uniform(1.1, 6.0),
                mass: rng.log_uniform(0.001, 1.0),
            },
            _ => Kind::MassAt {
                m: rng.log_uniform(0.01, 2.0),
            },
        };
        let (p, q) = match kind {
            Kind::Lever { .. } => {
                let base = rng.below(n);
                let mut load = rng.below(n);
                if load == base {
                    load = (base + 1) % n;
                }
                (unit(n, base), Some(unit(n, load)))
            }
            Kind::MassAt { .. } => (random_form(&mut rng, n), None),
            _ => (
                random_form(&mut rng, n),
                if rng.chance(0.3) {
                    None
                } else {
                    Some(random_form(&mut rng, n))
                },
            ),
        };
        // Skip an element whose ends cancel: qcar rightly refuses it (tested elsewhere).
        let d: Vec<f64> = match (&kind, &q) {
            (Kind::Lever { ratio, .. }, Some(load)) => load
                .iter()
                .zip(&p)
                .map(|(l, b)| ratio * l - (ratio - 1.0) * b)
                .collect(),
            (_, Some(q)) => p.iter().zip(q).map(|(a, b)| a - b).collect(),
            (_, None) => p.clone(),
        };
        if d.iter().all(|x| x.abs() < 1e-12) {
            continue;
        }
        elements.push(Element {
            name: format!("e{e}"),
            kind,
            p,
            q,
        });
    }

    for el in &elements {
        let p = write_form(&names, &el.p);
        let terminals = match &el.q {
            Some(q) => format!("({p}, {})", write_form(&names, q)),
            None if matches!(el.kind, Kind::MassAt { .. }) => String::new(),
            None if el.name.len() % 2 == 0 => format!("({p}, ground)"),
            None => format!("({p})"),
        };
        let line = match el.kind {
            Kind::Spring { k, loss } if loss > 0.0 => format!(
                "spring {} {terminals} k = {:?} kN/m, loss = {loss:?}",
                el.name,
                k / 1000.0
            ),
            Kind::Spring { k, .. } => format!("spring {} {terminals} k = {k:?}", el.name),
            Kind::Damper { c } => format!("damper {} {terminals} c = {c:?} N*s/m", el.name),
            Kind::Inerter { b } => format!("inerter {} {terminals} b = {b:?} kg", el.name),
            Kind::Lever { ratio, mass } => format!(
                "lever {} {terminals} ratio = {ratio:?}, mass = {mass:?} kg",
                el.name
            ),
            Kind::MassAt { m } => format!("mass {} = {m:?} kg at {p}", el.name),
        };
        writeln!(text, "{line}").unwrap();
    }

    let force = rng.chance(0.5).then(|| {
        let mut f = vec![0.0; n];
        f[rng.below(n_free)] = 1.0;
        if rng.chance(0.3) {
            f[rng.below(n_free)] += rng.uniform(-1.0, 1.0);
        }
        f
    });
    if let Some(f) = &force {
        writeln!(text, "force push at {}", write_form(&names, f)).unwrap();
    }

    let mut outputs = Vec::new();
    let n_out = 1 + rng.below(4);
    for o in 0..n_out {
        let name = format!("o{o}");
        let form = random_form(&mut rng, n);
        let (expr, out) = match rng.below(4) {
            0 => (write_form(&names, &form), Output::Disp(form)),
            1 => (
                format!("vel({})", write_form(&names, &form)),
                Output::Vel(form),
            ),
            2 => (
                format!("acc({})", write_form(&names, &form)),
                Output::Acc(form),
            ),
            _ => {
                let e = rng.below(elements.len());
                (format!("force({})", elements[e].name), Output::Force(e))
            }
        };
        writeln!(text, "output {name} = {expr}").unwrap();
        outputs.push((name, expr, out));
    }
    Net {
        names,
        n_free,
        masses,
        elements,
        force,
        outputs,
        text,
    }
}

/// The element's `d` and what it adds to `Z(w)` per unit `d d^T`.
pub fn reference_element(el: &Element, omega: f64) -> (Form, c64) {
    let d: Form = match (&el.kind, &el.q) {
        (Kind::Lever { ratio, .. }, Some(load)) => load
            .iter()
            .zip(&el.p)
            .map(|(l, b)| ratio * l - (ratio - 1.0) * b)
            .collect(),
        (_, Some(q)) => el.p.iter().zip(q).map(|(a, b)| a - b).collect(),
        (_, None) => el.p.clone(),
    };
    let w2 = omega * omega;
    let z = match el.kind {
        Kind::Spring { k, loss } => c64::new(k, k * loss),
        Kind::Damper { c } => c64::new(0.0, omega * c),
        Kind::Inerter { b } => c64::new(-w2 * b, 0.0),
        Kind::Lever { mass, .. } => c64::new(-w2 * mass, 0.0),
        Kind::MassAt { m } => c64::new(-w2 * m, 0.0),
    };
    (d, z)
}

/// Every response of the network at `freq_hz`: (output name, input name, value, and the
/// size of the terms summed into the value, which sets the round-off floor when they cancel).
pub fn reference_responses(net: &Net, freq_hz: f64) -> Vec<(String, String, c64, f64)> {
    let omega = TAU * freq_hz;
    let n = net.names.len();
    let nf = net.n_free;
    let mut z = vec![vec![c64::new(0.0, 0.0); n]; n];
    for (i, m) in net.masses.iter().enumerate() {
        z[i][i] += c64::new(-omega * omega * m, 0.0);
    }
    for el in &net.elements {
        let (d, coef) = reference_element(el, omega);
        for i in 0..n {
            for j in 0..n {
                z[i][j] += coef * (d[i] * d[j]);
            }
        }
    }
    let zff: Vec<Vec<c64>> = (0..nf).map(|i| z[i][..nf].to_vec()).collect();
    // Inputs: each displacement input, then the force.
    let mut inputs: Vec<(String, Vec<c64>, Vec<c64>)> = Vec::new();
    for k in nf..n {
        let b: Vec<c64> = (0..nf).map(|i| -z[i][k]).collect();
        let mut y = vec![c64::new(0.0, 0.0); n - nf];
        y[k - nf] = c64::new(1.0, 0.0);
        inputs.push((net.names[k].clone(), b, y));
    }
    if let Some(f) = &net.force {
        let b: Vec<c64> = (0..nf).map(|i| c64::new(f[i], 0.0)).collect();
        inputs.push(("push".into(), b, vec![c64::new(0.0, 0.0); n - nf]));
    }
    let mut out = Vec::new();
    for (input, b, y) in &inputs {
        let xf = dense_solve(&zff, b);
        let x: Vec<c64> = xf.iter().chain(y.iter()).copied().collect();
        let eval = |f: &Form| {
            f.iter()
                .zip(&x)
                .fold(c64::new(0.0, 0.0), |acc, (c, xi)| acc + *xi * *c)
        };
        // Round-off in any component of x is relative to the largest one (a coordinate
        // the input cannot reach still gets a leak of eps * max|x|).
        let x_max = x.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let terms = |f: &Form| f.iter().map(|c| c.abs()).sum::<f64>() * x_max;
        for (name, _, o) in &net.outputs {
            let (v, size) = match o {
                Output::Disp(f) => (eval(f), terms(f)),
                Output::Vel(f) => (eval(f) * c64::new(0.0, omega), terms(f) * omega),
                Output::Acc(f) => (
                    eval(f) * c64::new(-omega * omega, 0.0),
                    terms(f) * omega * omega,
                ),
                Output::Force(e) => {
                    let (d, coef) = reference_element(&net.elements[*e], omega);
                    (coef * eval(&d), coef.norm() * terms(&d))
                }
            };
            out.push((name.clone(), input.clone(), v, size));
        }
    }
    out
}

/// Dense `M`, `C` (real) and `K` (complex), row-major.
pub type DenseMatrices = (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<c64>>);

/// The network's own dense `M`, `C`, `K` over all coordinates (free first, then inputs),
/// assembled here from its description, not by qcar.
pub fn dense_matrices(net: &Net) -> DenseMatrices {
    let n = net.names.len();
    let mut m = vec![vec![0.0; n]; n];
    let mut c = vec![vec![0.0; n]; n];
    let mut k = vec![vec![c64::new(0.0, 0.0); n]; n];
    for (i, mass) in net.masses.iter().enumerate() {
        m[i][i] += mass;
    }
    for el in &net.elements {
        let (d, _) = reference_element(el, 1.0);
        for i in 0..n {
            for j in 0..n {
                let dd = d[i] * d[j];
                match el.kind {
                    Kind::Spring { k: kk, loss } => k[i][j] += c64::new(kk * dd, kk * loss * dd),
                    Kind::Damper { c: cc } => c[i][j] += cc * dd,
                    Kind::Inerter { b } => m[i][j] += b * dd,
                    Kind::Lever { mass, .. } => m[i][j] += mass * dd,
                    Kind::MassAt { m: mm } => m[i][j] += mm * dd,
                }
            }
        }
    }
    (m, c, k)
}

/// The largest loss factor of the network's springs.
pub fn max_loss(net: &Net) -> f64 {
    net.elements
        .iter()
        .map(|e| match e.kind {
            Kind::Spring { loss, .. } => loss,
            _ => 0.0,
        })
        .fold(0.0, f64::max)
}
