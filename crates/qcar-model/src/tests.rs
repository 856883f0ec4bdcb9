//! Tests of the rules that cross phases: overrides and their origin, angular
//! frequencies, the statement limit, zero terms, checked unit powers.

use crate::{CompileOptions, Override, compile_str, eval_constant, frequency_hz};
use qcar_syntax::{Diagnostic, FileId};

const BASE: &str = "param ks = 22 kN/m\nparam beta = 100\nparam m = 2 kg\ninput road\n\
    mass body = m\nspring s (road, body) k = ks * beta / 100\noutput x = body\n";

fn with_set(source: &str, sets: &[(&str, &str)]) -> Result<crate::Model, Vec<Diagnostic>> {
    let set = sets
        .iter()
        .map(|(name, value)| Override {
            name: name.to_string(),
            value: qcar_syntax::parse_expr(value, FileId::COMMAND_LINE).expect("parses"),
        })
        .collect();
    let options = CompileOptions {
        set,
        ..CompileOptions::default()
    };
    compile_str(source, &options)
}

fn the_error(result: Result<crate::Model, Vec<Diagnostic>>) -> Diagnostic {
    let diags = result.expect_err("refused");
    let errors: Vec<_> = diags.into_iter().filter(Diagnostic::is_error).collect();
    assert_eq!(errors.len(), 1, "{errors:?}");
    errors.into_iter().next().unwrap()
}

#[test]
fn a_bare_number_for_a_dimensioned_param_is_refused_at_the_override() {
    let d = the_error(with_set(BASE, &[("ks", "30")]));
    assert_eq!(
        d.message,
        "`ks` is a stiffness (N/m): a bare number has no unit"
    );
    assert_eq!(d.hints, ["write 30 kN/m or 30 N/m"]);
    let span = d.span.expect("located at the override");
    assert_eq!(span.file, FileId::COMMAND_LINE);
    assert_eq!((span.start, span.end), (0, 2));
    // The library names no flag.
    assert!(!d.message.contains("--"));
}

#[test]
fn zero_is_zero_in_every_unit_and_units_are_accepted() {
    let model = with_set(BASE, &[("ks", "30 kN/m"), ("beta", "50")]).expect("compiles");
    let s = model.elements.iter().find(|e| e.name == "s").unwrap();
    assert_eq!(s.coefficient, 15_000.0);
    let p = model.param("ks").unwrap();
    assert_eq!(
        (p.value, p.source),
        (30_000.0, crate::ValueSource::CommandLine)
    );
    let zero = with_set(
        "param c0 = 1 kN*s/m\ninput road\nmass body = 1 kg\nspring s (road, body) k = 1 kN/m\n\
         damper d (road, body) c = c0\noutput x = body\n",
        &[("c0", "0")],
    )
    .expect("0 is zero in every unit");
    assert_eq!(zero.param("c0").unwrap().value, 0.0);
}

#[test]
fn a_unit_on_a_dimensionless_param_or_a_wrong_dimension_is_refused_at_the_override() {
    let d = the_error(with_set(BASE, &[("beta", "3 kg")]));
    assert_eq!(
        d.message,
        "`beta` is a bare number, but this value is in kg"
    );
    assert_eq!(d.span.map(|s| s.file), Some(FileId::COMMAND_LINE));
    let d = the_error(with_set(BASE, &[("m", "2 N/m")]));
    assert_eq!(d.message, "`m` is in kg (a mass), but this value is in N/m");
    assert_eq!(
        d.span.map(|s| (s.file, s.start, s.end)),
        Some((FileId::COMMAND_LINE, 0, 5))
    );
    let d = the_error(with_set(BASE, &[("body", "1 kg")]));
    assert_eq!(
        d.message,
        "an override can only set params; `body` is a coordinate"
    );
    assert_eq!(d.span.map(|s| s.file), Some(FileId::COMMAND_LINE));
}

#[test]
fn a_case_may_not_change_a_bare_param_into_a_dimension() {
    let d = the_error(compile_str(
        &format!("{BASE}case heavy {{ beta = 2 kg }}\n"),
        &CompileOptions::default(),
    ));
    assert_eq!(
        d.message,
        "`beta` is in 1 (dimensionless), but case `heavy` sets it in kg"
    );
    assert_eq!(
        d.span.map(|s| s.file),
        Some(FileId::MAIN),
        "reported at the case"
    );
}

#[test]
fn rad_per_s_is_an_angular_frequency_where_a_frequency_is_expected() {
    let q = eval_constant(
        &qcar_syntax::parse_expr("62.83rad/s", FileId::COMMAND_LINE).unwrap(),
        "the value",
    )
    .unwrap();
    assert!((frequency_hz(&q).unwrap() - 10.0).abs() < 1e-3);
    let hz = eval_constant(
        &qcar_syntax::parse_expr("10 Hz", FileId::COMMAND_LINE).unwrap(),
        "the value",
    )
    .unwrap();
    assert_eq!(frequency_hz(&hz), Ok(10.0));
    let mhz = eval_constant(
        &qcar_syntax::parse_expr("500 mHz", FileId::COMMAND_LINE).unwrap(),
        "the value",
    )
    .unwrap();
    assert_eq!(frequency_hz(&mhz), Ok(0.5));
    let model = compile_str(
        &format!("{BASE}sweep 62.83 rad/s .. 6283 rad/s, 3 points\n"),
        &CompileOptions::default(),
    )
    .unwrap();
    assert!((model.sweep.from_hz - 10.0).abs() < 1e-3, "{}", model.sweep);
    assert!((model.sweep.to_hz - 1000.0).abs() < 0.1, "{}", model.sweep);
}

#[test]
fn hz_stays_one_per_second_and_rad_per_s_too_outside_frequencies() {
    let model = compile_str(
        "param f0 = 1 Hz\nparam w = 10 rad/s\ninput road\nmass body = 2 kg\n\
         spring s (road, body) k = body_k\nlet body_k = 2 kg * (2*pi*f0)^2\n\
         spring t (road, body) k = 2 kg * w^2\noutput x = body\n",
        &CompileOptions::default(),
    )
    .unwrap();
    let k = |n: &str| {
        model
            .elements
            .iter()
            .find(|e| e.name == n)
            .unwrap()
            .coefficient
    };
    assert!((k("s") - 2.0 * (2.0 * std::f64::consts::PI).powi(2)).abs() < 1e-9);
    assert_eq!(k("t"), 200.0);
}

#[test]
fn a_lever_of_ratio_one_keeps_no_zero_term() {
    let model = compile_str(
        "input base\nmass load = 1 kg\nspring s (base, load) k = 1 kN/m\n\
         lever l (base, load) ratio = 1, mass = 0.5 kg\noutput x = load\n",
        &CompileOptions::default(),
    )
    .unwrap();
    let l = model.elements.iter().find(|e| e.name == "l").unwrap();
    assert_eq!(
        l.form.terms.as_slice(),
        [(model.coord_index("load").unwrap(), 1.0)]
    );
}

#[test]
fn the_statement_limit_is_reported_at_the_loop_that_overflows() {
    // The limit is 10,000 statements in unit tests (4M in the program).
    let source = "input road\nmass body = 1 kg\nspring s (road, body) k = 1 kN/m\noutput x = body\n\
        for i in 1 .. 200 {\n  for j in 1 .. 200 {\n    node n[1000 * i + j]\n  }\n}\nnode after\n";
    let errors: Vec<_> = compile_str(source, &CompileOptions::default())
        .expect_err("too large")
        .into_iter()
        .filter(Diagnostic::is_error)
        .collect();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].message
            == "this loop expands to 40,000 statements; a model may have at most 10,000",
        "{}",
        errors[0].message
    );
    let line = qcar_syntax::line_col(source, errors[0].span.unwrap().start as usize).0;
    assert_eq!(line, 5, "at the outer `for`");
}

/// The errors of a model that `compile_str` refuses.
fn errors_of(source: &str) -> Vec<Diagnostic> {
    compile_str(source, &CompileOptions::default())
        .expect_err("refused")
        .into_iter()
        .filter(Diagnostic::is_error)
        .collect()
}

const SMALL: &str =
    "input road\nmass body = 1 kg\nspring s (road, body) k = 1 kN/m\noutput x = body\n";

#[test]
fn nested_loops_are_counted_before_they_expand() {
    // 1e10 statements: expanding them first ran out of memory. Counted, it is instant.
    let errors = errors_of(&format!(
        "{SMALL}for i in 1 .. 100000 {{\n  for j in 1 .. 100000 {{\n    mass m[100000 * i + j] = 1 kg\n  }}\n}}\n"
    ));
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(
        errors[0].message,
        "this loop expands to 10,000,000,000 statements; a model may have at most 10,000"
    );
    assert!(
        errors[0].hints[0].contains("loop bounds"),
        "{:?}",
        errors[0].hints
    );
}

#[test]
fn empty_loops_count_and_do_not_spin() {
    // A loop whose body produces nothing still makes a frame for each iteration.
    let errors = errors_of(&format!(
        "{SMALL}for i in 1 .. 10000000 {{\n  for j in 1 .. 10000000 {{\n  }}\n}}\n"
    ));
    assert_eq!(
        errors[0].message,
        "this loop expands to 100,000,000,000,000 statements; a model may have at most 10,000"
    );
    // Small empty loops are fine.
    compile_str(
        &format!("{SMALL}for i in 1 .. 100 {{\n  for j in 1 .. 50 {{\n  }}\n}}\n"),
        &CompileOptions::default(),
    )
    .expect("100 x 50 empty iterations fit");
}

#[test]
fn loops_in_components_are_counted_at_the_use() {
    let errors = errors_of(&format!(
        "{SMALL}component chain(n) (a) {{\n  for i in 1 .. n {{\n    for j in 1 .. n {{\n      node m[i * n + j]\n    }}\n  }}\n}}\n\
         use chain c (n = 1000) (road)\n"
    ));
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(
        errors[0].message,
        "this `use` expands to 1,000,001 statements; a model may have at most 10,000"
    );
    // A loop bound that depends on the outer variable is counted iteration by iteration.
    let errors = errors_of(&format!(
        "{SMALL}for i in 1 .. 1000 {{\n  for j in 1 .. i {{\n    node n[10000 * i + j]\n  }}\n}}\n"
    ));
    assert!(
        errors[0]
            .message
            .starts_with("this loop expands to at least 10,"),
        "{}",
        errors[0].message
    );
    // Just under the limit it compiles: 99 * 100 nodes plus the model's statements.
    compile_str(
        &format!(
            "{SMALL}for i in 1 .. 99 {{\n  for j in 1 .. 100 {{\n    mass n[1000 * i + j] = 1 kg\n  }}\n}}\n"
        ),
        &CompileOptions::default(),
    )
    .expect("9,900 masses fit");
}

#[test]
fn many_unknown_names_compile_in_linear_time() {
    // Each unknown name searched all 4,000 declared names for a "did you mean": quadratic.
    let mut source = String::from(SMALL);
    for i in 0..4_000 {
        source.push_str(&format!("spring q{i} (zz{i}, ground) k = 1 N/m\n"));
    }
    let errors = compile_str(&source, &CompileOptions::default()).expect_err("unknown names");
    assert_eq!(errors.len(), 4_000);
    assert_eq!(
        errors[150].hints.len(),
        1,
        "the first ones get a suggestion"
    );
    assert!(errors[3_999].hints.is_empty(), "later ones do not");
    // (Quadratic, this took over 30 s in a debug build; linear, about 2 s. Speed is
    // measured in bench/, not asserted here: what is asserted is the structure that
    // makes it linear, the suggestions' cap.)
}

#[test]
fn a_unit_power_beyond_range_is_refused_whatever_the_parser_gives() {
    for power in [i32::MAX, i32::MIN, 13, -13] {
        let mut e = qcar_syntax::parse_expr("39.48 N/m", FileId::COMMAND_LINE).unwrap();
        let qcar_syntax::ast::ExprKind::Number {
            unit: Some(unit), ..
        } = &mut e.kind
        else {
            panic!("a number with a unit");
        };
        unit.node.factors[1].power = power;
        let d = eval_constant(&e, "the value").expect_err("refused");
        assert_eq!(d[0].message, "unit power out of range", "{power}");
    }
}

#[test]
fn a_param_in_a_loop_bound_of_a_component_argument_is_used() {
    let model = compile_str(
        "param n = 2\ncomponent chain(count) (a) {\n  for i in 1 .. count {\n    spring s[i] (a) k = 1 kN/m\n  }\n}\n\
         input road\nmass body = 1 kg\nspring s (road, body) k = 1 kN/m\nuse chain c (count = n) (body)\noutput x = body\n",
        &CompileOptions::default(),
    )
    .unwrap();
    assert!(
        model
            .warnings
            .iter()
            .all(|w| !w.message.contains("never used")),
        "{:?}",
        model.warnings
    );
    assert_eq!(model.elements.len(), 4);
}

#[test]
fn an_si_value_handed_back_with_si_unit_is_the_same_quantity() {
    for (text, exps) in [
        ("30 kN/m", crate::units::Exps([1, 0, -2])),
        ("2 kN*s/m", crate::units::Exps([1, 0, -1])),
        ("3 kg*m^2", crate::units::Exps::INERTIA),
    ] {
        let q = eval_constant(
            &qcar_syntax::parse_expr(text, FileId::COMMAND_LINE).unwrap(),
            "v",
        )
        .unwrap();
        let back = format!("{:e} {}", q.value, crate::units::si_unit(exps));
        let r = eval_constant(
            &qcar_syntax::parse_expr(&back, FileId::COMMAND_LINE).unwrap(),
            "v",
        )
        .unwrap();
        assert_eq!((r.value, r.dim), (q.value, q.dim), "{back}");
    }
}

#[test]
fn a_count_past_u64_says_more_than() {
    // 64 nested loops of 3: 3^64 (about 3.4e30) iterations saturate the count.
    let mut source = String::from(SMALL);
    for k in 0..64 {
        source.push_str(&format!("for i{k} in 1 .. 3 {{\n"));
    }
    source.push_str("mass m = 1 kg\n");
    for _ in 0..64 {
        source.push_str("}\n");
    }
    let errors = errors_of(&source);
    assert!(
        errors[0]
            .message
            .starts_with("this loop expands to more than 18,446,744,073,709,551,615 statements"),
        "{}",
        errors[0].message
    );
}
