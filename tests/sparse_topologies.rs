//! The supernodal `L D L^T` engine (and faer's sparse LU beside it) on general sparse
//! topologies, against the test's own dense solve: trees, 2-D grids, rings, random graphs,
//! with levers across the network, massless coordinates (inertia only through inerters,
//! levers and masses at points), dampers and inerters to the inputs, hysteretic springs, a
//! force input and outputs of every kind. The networks are written as `.qcar` text from a
//! seeded description; `common::networks::reference_responses` assembles `Z(w)` from that
//! description (not from qcar's matrices) and solves it densely.
//!
//! Sizes run from a few coordinates to about 300, so `Solver::Auto` is exercised both
//! below and above `SMALL_MODEL` (where it takes the supernodal engine for a wide band).

mod common;

use common::assert_close;
use common::networks::{Element, Kind, Net, Output, Rng, reference_responses, unit, write_form};
use qcar::analysis::frequency_response_with;
use qcar::analysis::{SMALL_MODEL, Solver, SolverKind, SweepOptions, SweepSystem};
use qcar::model::CompileOptions;
use std::fmt::Write;

#[derive(Debug, Clone, Copy)]
enum Topology {
    Tree,
    Grid,
    Ring,
    Random,
}

/// A network of `size` free coordinates on `topology` (a fraction of them massless
/// nodes), two displacement inputs, a force input and a few outputs.
fn topology_net(seed: u64, topology: Topology, size: usize) -> Net {
    let mut rng = Rng(seed);
    let n_free = size.max(2);
    let n_node = n_free / 8;
    let n_mass = n_free - n_node;
    let n = n_free + 2;
    let mut names: Vec<String> = (0..n_mass).map(|i| format!("m{i}")).collect();
    names.extend((0..n_node).map(|i| format!("n{i}")));
    names.extend(["ya".to_string(), "yb".to_string()]);
    let masses: Vec<f64> = (0..n_mass).map(|_| rng.log_uniform(0.1, 10.0)).collect();
    // The edges of the topology over the free coordinates.
    let mut edges: Vec<(usize, usize)> = Vec::new();
    match topology {
        Topology::Tree => {
            for i in 1..n_free {
                edges.push((rng.below(i), i));
            }
        }
        Topology::Ring => {
            for i in 0..n_free {
                edges.push((i, (i + 1) % n_free));
            }
        }
        Topology::Grid => {
            let side = (n_free as f64).sqrt().ceil() as usize;
            for i in 0..n_free {
                let (r, c) = (i / side, i % side);
                if c + 1 < side && i + 1 < n_free {
                    edges.push((i, i + 1));
                }
                if r + 1 < side && i + side < n_free {
                    edges.push((i, i + side));
                }
            }
        }
        Topology::Random => {
            // A random spanning tree (connected), then about one more edge per coordinate.
            for i in 1..n_free {
                edges.push((rng.below(i), i));
            }
            for _ in 0..n_free {
                let (a, b) = (rng.below(n_free), rng.below(n_free));
                if a != b {
                    edges.push((a, b));
                }
            }
        }
    }
    // Shuffle the coordinates' names against the topology so that the model's order is
    // not the topology's natural one.
    let mut relabel: Vec<usize> = (0..n_free).collect();
    for i in (1..n_free).rev() {
        relabel.swap(i, rng.below(i + 1));
    }
    let mut elements = Vec::new();
    let push = |elements: &mut Vec<Element>, kind: Kind, p: Vec<f64>, q: Option<Vec<f64>>| {
        let name = format!("e{}", elements.len());
        elements.push(Element { name, kind, p, q });
    };
    // Lossy springs on every edge: with the springs to ground and inputs below, `Im Z_ff`
    // is definite, so `Z_ff` is nonsingular at every frequency.
    for &(a, b) in &edges {
        let kind = Kind::Spring {
            k: rng.log_uniform(10.0, 1e4),
            loss: rng.uniform(0.02, 0.3),
        };
        push(
            &mut elements,
            kind,
            unit(n, relabel[a]),
            Some(unit(n, relabel[b])),
        );
    }
    let anchor = Kind::Spring {
        k: rng.log_uniform(10.0, 1e4),
        loss: 0.1,
    };
    push(&mut elements, anchor, unit(n, relabel[0]), None);
    let input_spring = Kind::Spring {
        k: rng.log_uniform(100.0, 1e4),
        loss: 0.05,
    };
    push(
        &mut elements,
        input_spring,
        unit(n, relabel[n_free - 1]),
        Some(unit(n, n_free)),
    );
    // Dampers and inerters to the inputs, levers across the network (also on an input),
    // masses at points, and plain dampers and inerters between far coordinates.
    let extra = 2 + n_free / 10;
    for _ in 0..extra {
        let a = rng.below(n_free);
        let b = rng.below(n_free);
        let input = n_free + rng.below(2);
        match rng.below(6) {
            0 => push(
                &mut elements,
                Kind::Damper {
                    c: rng.log_uniform(0.1, 100.0),
                },
                unit(n, a),
                Some(unit(n, input)),
            ),
            1 => push(
                &mut elements,
                Kind::Inerter {
                    b: rng.log_uniform(0.01, 5.0),
                },
                unit(n, a),
                Some(unit(n, input)),
            ),
            2 if a != b => {
                let load = if rng.chance(0.3) { input } else { b };
                push(
                    &mut elements,
                    Kind::Lever {
                        ratio: rng.uniform(1.1, 6.0),
                        mass: rng.log_uniform(0.001, 1.0),
                    },
                    unit(n, a),
                    Some(unit(n, load)),
                )
            }
            3 => {
                let mut p = unit(n, a);
                p[b] += rng.uniform(0.2, 0.8);
                push(
                    &mut elements,
                    Kind::MassAt {
                        m: rng.log_uniform(0.01, 2.0),
                    },
                    p,
                    None,
                )
            }
            4 if a != b => push(
                &mut elements,
                Kind::Damper {
                    c: rng.log_uniform(0.1, 100.0),
                },
                unit(n, a),
                Some(unit(n, b)),
            ),
            _ if a != b => push(
                &mut elements,
                Kind::Inerter {
                    b: rng.log_uniform(0.01, 5.0),
                },
                unit(n, a),
                Some(unit(n, b)),
            ),
            _ => {}
        }
    }
    // The massless nodes get inertia from inerters to their neighbours (and their springs):
    // at least one inerter each keeps `Re Z` from vanishing identically there.
    for i in n_mass..n_free {
        let other = rng.below(n_mass);
        push(
            &mut elements,
            Kind::Inerter {
                b: rng.log_uniform(0.01, 1.0),
            },
            unit(n, i),
            Some(unit(n, other)),
        );
    }
    let mut text = format!("model topo \"a {topology:?} network\"\ninput ya\ninput yb\n");
    for (i, m) in masses.iter().enumerate() {
        writeln!(text, "mass m{i} = {m:?} kg").unwrap();
    }
    for i in 0..n_node {
        writeln!(text, "node n{i}").unwrap();
    }
    for el in &elements {
        let p = write_form(&names, &el.p);
        let terminals = match &el.q {
            Some(q) => format!("({p}, {})", write_form(&names, q)),
            None => format!("({p}, ground)"),
        };
        let line = match el.kind {
            Kind::Spring { k, loss } => {
                format!("spring {} {terminals} k = {k:?}, loss = {loss:?}", el.name)
            }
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
    let mut force = vec![0.0; n];
    force[rng.below(n_free)] = 1.0;
    force[rng.below(n_free)] += 0.5;
    writeln!(text, "force push at {}", write_form(&names, &force)).unwrap();
    let mut outputs = Vec::new();
    for o in 0..3 {
        let name = format!("o{o}");
        let form = unit(n, rng.below(n_free));
        let (expr, out) = match o {
            0 => (write_form(&names, &form), Output::Disp(form)),
            1 => (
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
        force: Some(force),
        outputs,
        text,
    }
}

/// The network's responses at four frequencies on `solver` against the dense reference.
fn check(seed: u64, topology: Topology, size: usize, solver: Solver) -> SolverKind {
    let net = topology_net(seed, topology, size);
    let model = qcar::compile_str(&net.text, &CompileOptions::default())
        .unwrap_or_else(|d| panic!("seed {seed}: does not compile: {d:#?}\n{}", net.text));
    assert_eq!(model.n_free, net.n_free);
    let kind = SweepSystem::with_solver(&model, solver).unwrap().solver();
    let mut rng = Rng(seed ^ 0x5EED);
    let freqs: Vec<f64> = (0..4).map(|_| rng.log_uniform(0.05, 30.0)).collect();
    let options = SweepOptions {
        solver,
        ..SweepOptions::default()
    };
    let frf = frequency_response_with(&model, &freqs, &options).unwrap();
    assert!(frf.singular_hz.is_empty(), "seed {seed}: singular");
    for (k, f) in freqs.iter().enumerate() {
        for (output, input, v, size) in reference_responses(&net, *f) {
            let got = frf.response(&output, &input).unwrap();
            assert_close(
                got.values[k],
                v,
                1e-8,
                1e-3 * size,
                &format!(
                    "seed {seed} {topology:?} n={size} ({solver:?} -> {kind:?}), {output}/{input} at {f} Hz"
                ),
            );
        }
    }
    kind
}

const TOPOLOGIES: [Topology; 4] = [
    Topology::Tree,
    Topology::Grid,
    Topology::Ring,
    Topology::Random,
];

#[test]
fn supernodal_matches_dense_on_every_topology_and_size() {
    for (t, topology) in TOPOLOGIES.into_iter().enumerate() {
        for (s, size) in [3usize, 9, 40, 130, 260].into_iter().enumerate() {
            let seed = 1000 + 10 * t as u64 + s as u64;
            let kind = check(seed, topology, size, Solver::SupernodalLdlt);
            assert_eq!(kind, SolverKind::SupernodalLdlt);
        }
    }
}

#[test]
fn sparse_lu_matches_dense_on_the_same_networks() {
    for (t, topology) in TOPOLOGIES.into_iter().enumerate() {
        for size in [40usize, 130] {
            check(
                2000 + t as u64 * 7 + size as u64,
                topology,
                size,
                Solver::SparseLu,
            );
        }
    }
}

/// Above `SMALL_MODEL`, `Solver::Auto` takes the supernodal engine for a grid and a random
/// graph, and keeps the band below it; the answers are right either way.
#[test]
fn auto_takes_the_supernodal_engine_for_wide_bands() {
    const { assert!(200 > SMALL_MODEL) };
    let small = check(30, Topology::Random, 40, Solver::Auto);
    assert!(matches!(small, SolverKind::Banded { .. }), "{small:?}");
    let grid = check(32, Topology::Grid, 300, Solver::Auto);
    assert_eq!(grid, SolverKind::SupernodalLdlt);
    let random = check(33, Topology::Random, 200, Solver::Auto);
    assert_eq!(random, SolverKind::SupernodalLdlt);
}

#[test]
fn many_seeds_small_and_medium() {
    for seed in 0..24u64 {
        let topology = TOPOLOGIES[(seed % 4) as usize];
        let size = 5 + (seed as usize * 37) % 150;
        check(5000 + seed, topology, size, Solver::SupernodalLdlt);
    }
}
