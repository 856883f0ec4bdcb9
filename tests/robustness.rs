//! No input panics: arbitrary strings, token soup, and random mutations of the shipped
//! models either compile or give diagnostics; whatever compiles also survives the
//! analyses (frequency response, poles, zeros, modes) without a panic.

mod common;

use common::networks::Rng;
use proptest::prelude::*;
use qcar::model::CompileOptions;

const WORDS: &[&str] = &[
    "model", "param", "let", "input", "force", "at", "node", "mass", "point", "spring", "damper",
    "inerter", "lever", "output", "sweep", "case", "vel(", "acc(", "force(", "sqrt(", "ground",
    "pi", "k", "c", "b", "loss", "ratio", "=", ",", "(", ")", "{", "}", "[", "]", ".", "..", "+",
    "-", "*", "/", "^", "\n", ";", "#", "\"", "\\\n", "0", "1", "-1", "0.5", "1e308", "1e-308",
    "3.3", "kg", "kN/m", "N*s/m", "Hz", "kHz", "kg*m^2", "m", "s", "points", "log", "lin", "x",
    "y", "body", "road", "a.b", "x[1]", "é", "\u{0}", "  ",
];

/// Parse, compile and, if that works, run every analysis; report nothing, panic never.
fn exercise(source: &str) {
    // As if the text were a file in models/paper, so that its imports resolve.
    let Ok(model) = common::compile_text_at(
        "models/paper/mutated.qcar",
        source,
        &CompileOptions::default(),
    ) else {
        return;
    };
    if model.n_free > 40 {
        return;
    }
    let _ = qcar::frequency_response(&model, &[0.0, 0.1, 1.0, 10.0, 1e3]);
    let _ = qcar::analysis::poles(&model);
    let _ = qcar::analysis::modes(&model);
    for o in 0..model.outputs.len().min(2) {
        for i in 0..model.inputs.len().min(2) {
            let _ = qcar::analysis::zeros(&model, o, i);
        }
    }
}

fn shipped_models() -> Vec<String> {
    let root = common::repo_root();
    let mut out = Vec::new();
    for dir in ["models/paper", "examples"] {
        for e in std::fs::read_dir(root.join(dir)).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "qcar") {
                out.push(std::fs::read_to_string(p).unwrap());
            }
        }
    }
    out.sort();
    out
}

/// One random edit: delete a span, insert a word, duplicate or drop a line, or replace
/// a number with an extreme one.
fn mutate(source: &str, rng: &mut Rng) -> String {
    let mut s = source.to_string();
    let at = |s: &str, rng: &mut Rng| {
        let mut i = rng.below(s.len() + 1);
        while !s.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    match rng.below(5) {
        0 => {
            let i = at(&s, rng);
            let mut j = (i + 1 + rng.below(12)).min(s.len());
            while !s.is_char_boundary(j) {
                j -= 1;
            }
            s.replace_range(i..j.max(i), "");
        }
        1 => {
            let i = at(&s, rng);
            s.insert_str(i, WORDS[rng.below(WORDS.len())]);
        }
        2 => {
            let lines: Vec<&str> = s.lines().collect();
            let k = rng.below(lines.len().max(1));
            let mut out: Vec<&str> = lines.clone();
            if rng.chance(0.5) {
                out.insert(k, lines.get(k).copied().unwrap_or(""));
            } else if !out.is_empty() {
                out.remove(k);
            }
            s = out.join("\n");
        }
        _ => {
            let digits: Vec<usize> = s
                .char_indices()
                .filter(|(_, c)| c.is_ascii_digit())
                .map(|(i, _)| i)
                .collect();
            if let Some(&i) = digits.get(rng.below(digits.len().max(1))) {
                let extreme = [
                    "0",
                    "1e308",
                    "1e-308",
                    "-5",
                    "1e200",
                    "0.0000001",
                    "99999999999",
                ][rng.below(7)];
                s.replace_range(i..i + 1, extreme);
            }
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn any_string_compiles_or_gives_diagnostics(source in ".{0,200}") {
        exercise(&source);
    }

    #[test]
    fn token_soup_compiles_or_gives_diagnostics(words in proptest::collection::vec(0..WORDS.len(), 0..60)) {
        let source: String = words.iter().map(|&w| format!("{} ", WORDS[w])).collect();
        exercise(&source);
    }

    #[test]
    fn mutated_models_never_panic(seed in any::<u64>()) {
        exercise(&mutated(&shipped_models(), seed));
    }
}

/// One of the models, picked and edited 1 to 4 times by the generator seeded with `seed`.
fn mutated(models: &[String], seed: u64) -> String {
    let mut rng = Rng(seed);
    let mut source = models[rng.below(models.len())].clone();
    for _ in 0..1 + rng.below(4) {
        source = mutate(&source, &mut rng);
    }
    source
}

#[test]
fn hundreds_of_fixed_mutations_never_panic() {
    let models = shipped_models();
    for seed in 0..400u64 {
        exercise(&mutated(&models, seed));
    }
}

#[test]
fn pathological_inputs_are_refused_quickly() {
    for source in [
        format!("let a = {}1{}", "(".repeat(100_000), ")".repeat(100_000)),
        format!("let a = {}1", "-".repeat(100_000)),
        format!("let a = 1{}", " + 1".repeat(100_000)),
        "\"".repeat(10_000),
        "#".repeat(100_000),
        "{".repeat(100_000),
    ] {
        exercise(&source);
    }
}
