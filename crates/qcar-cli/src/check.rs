//! `qcar check`: parse and compile, then list what the model is made of.

use crate::emit::{Format, header, pretty, with_header};
use crate::load::{Loaded, load};
use crate::text::{form, num, quantity, quantity_with_angle, table};
use crate::{CheckArgs, DiagnosticFormat, Failure};
use qcar::model::units::Dim;
use qcar::model::{CoordKind, ElementKind, InputKind, LinearForm, Model, OutputKind, ValueSource};

pub fn run(args: &CheckArgs) -> Result<(), Failure> {
    let format = args.out.format("check", &[Format::Table, Format::Json])?;
    let loaded = load(&args.model)?;
    let inputs = loaded.sources.paths();
    args.out.refuse_inputs(&inputs)?;
    let text = match format {
        Format::Json => pretty(&json(&loaded, &args.model.set)),
        Format::Table | Format::Csv => report(&loaded.model),
    };
    args.out.write(&inputs, &text)
}

/// `mass`, `node` or `input`, as the listings and JSON name a coordinate's kind.
pub fn coord_kind(k: CoordKind) -> &'static str {
    match k {
        CoordKind::Mass => "mass",
        CoordKind::Node => "node",
        CoordKind::Input => "input",
    }
}

/// A linear form as `{COORD: COEFFICIENT}` (SI units of the coordinates).
fn form_json(model: &Model, f: &LinearForm) -> serde_json::Value {
    let map: serde_json::Map<String, serde_json::Value> = f
        .terms
        .iter()
        .map(|&(i, c)| (model.coords[i].name.clone(), c.into()))
        .collect();
    serde_json::Value::Object(map)
}

/// What `check` lists, for tools: every value in SI units.
fn json(loaded: &Loaded, set: &[String]) -> serde_json::Value {
    let model = &loaded.model;
    let coordinates: Vec<serde_json::Value> = model
        .coords
        .iter()
        .enumerate()
        .map(|(i, c)| {
            serde_json::json!({
                "name": c.name,
                "kind": coord_kind(c.kind),
                "motion": if c.dim.exps().is_none() { "rotation" } else { "translation" },
                "free": i < model.n_free,
            })
        })
        .collect();
    let elements: Vec<serde_json::Value> = model
        .elements
        .iter()
        .map(|e| {
            serde_json::json!({
                "name": e.name,
                "kind": e.kind.keyword(),
                "coefficient": e.coefficient,
                "coefficient_unit": Dim::Known(e.coefficient_dim()).to_string(),
                "loss": e.loss,
                "d": form_json(model, &e.form),
            })
        })
        .collect();
    let inputs: Vec<serde_json::Value> = model
        .inputs
        .iter()
        .map(|i| match &i.kind {
            InputKind::Displacement { coord } => serde_json::json!({
                "name": i.name,
                "kind": "displacement",
                "at": model.coords[*coord].name,
            }),
            InputKind::Force { form: f } => serde_json::json!({
                "name": i.name,
                "kind": "force",
                "d": form_json(model, f),
            }),
        })
        .collect();
    let delayed: Vec<serde_json::Value> = model
        .delayed
        .iter()
        .map(|d| {
            serde_json::json!({
                "name": d.name,
                "follows": model.inputs[d.source].name,
                "delay_s": d.delay_s,
            })
        })
        .collect();
    let outputs: Vec<serde_json::Value> = model
        .outputs
        .iter()
        .map(|o| {
            let (kind, of) = match &o.kind {
                OutputKind::Displacement(f) => ("displacement", form_json(model, f)),
                OutputKind::Velocity(f) => ("velocity", form_json(model, f)),
                OutputKind::Acceleration(f) => ("acceleration", form_json(model, f)),
                OutputKind::Force { element } => {
                    ("force", model.elements[*element].name.clone().into())
                }
            };
            let key = if kind == "force" { "element" } else { "d" };
            let mut v = serde_json::json!({ "name": o.name, "kind": kind });
            v[key] = of;
            v
        })
        .collect();
    let value = |p: &qcar::model::ParamValue| {
        serde_json::json!({
            "name": p.name,
            "value": p.value,
            "unit": p.dim.to_string(),
        })
    };
    let params: Vec<serde_json::Value> = model
        .params
        .iter()
        .map(|p| {
            let mut v = value(p);
            v["from"] = match p.source {
                ValueSource::Default => "default",
                ValueSource::Case => "case",
                ValueSource::CommandLine => "set",
            }
            .into();
            v
        })
        .collect();
    let warnings: Vec<serde_json::Value> = model
        .warnings
        .iter()
        .map(|d| {
            let text = qcar::render::render_all(
                &loaded.sources,
                std::slice::from_ref(d),
                DiagnosticFormat::Short.into(),
                false,
            );
            serde_json::json!({ "message": d.message, "text": text.trim_end() })
        })
        .collect();
    with_header(
        header(model, set),
        serde_json::json!({
            "description": model.description,
            "n_free": model.n_free,
            "n_prescribed": model.n_prescribed(),
            "coordinates": coordinates,
            "elements": elements,
            "inputs": inputs,
            "delayed": delayed,
            "outputs": outputs,
            "sweep": crate::emit::sweep_json(&model.sweep),
            "params": params,
            "lets": model.lets.iter().map(value).collect::<Vec<_>>(),
            "cases": model.case_names,
            "warnings": warnings,
        }),
    )
}

/// The listing `qcar check` prints.
pub fn report(model: &Model) -> String {
    let mut out = String::new();
    out.push_str(&format!("model {}", model.name));
    if let Some(d) = &model.description {
        out.push_str(&format!(": {d}"));
    }
    out.push('\n');
    if let Some(case) = &model.case {
        out.push_str(&format!("case {case}\n"));
    }

    // The mass on each coordinate, found in one pass (a lookup per row would be
    // quadratic in the model's size).
    let mut masses: Vec<Option<&qcar::model::Element>> = vec![None; model.n_coords()];
    for e in &model.elements {
        if let (ElementKind::Mass, [(i, c)]) = (e.kind, e.form.terms.as_slice())
            && *c == 1.0
        {
            masses[*i] = Some(e);
        }
    }
    let mass_of = |i: usize| {
        masses[i]
            .map(|e| quantity(e.coefficient, Dim::Known(e.coefficient_dim())))
            .unwrap_or_else(|| "-".into())
    };
    out.push_str(&format!(
        "\ncoordinates: {} free, {} prescribed\n",
        model.n_free,
        model.n_prescribed()
    ));
    let rows: Vec<Vec<String>> = model
        .coords
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let kind = coord_kind(c.kind);
            let motion = if c.dim.exps().is_none() {
                "rotation"
            } else {
                "translation"
            };
            vec![c.name.clone(), kind.into(), motion.into(), mass_of(i)]
        })
        .collect();
    out.push_str(&table(&["name", "kind", "motion", "mass"], &rows, 2));

    out.push_str(&format!("\nelements: {}\n", model.elements.len()));
    let rows: Vec<Vec<String>> = model
        .elements
        .iter()
        .map(|e| {
            let loss = if e.loss != 0.0 {
                num(e.loss, 6)
            } else {
                String::new()
            };
            vec![
                e.name.clone(),
                e.kind.keyword().into(),
                quantity(e.coefficient, Dim::Known(e.coefficient_dim())),
                loss,
                form(model, &normalised(&e.form)),
            ]
        })
        .collect();
    out.push_str(&table(
        &["name", "kind", "coefficient", "loss", "d"],
        &rows,
        2,
    ));

    out.push_str(&format!("\ninputs: {}\n", model.inputs.len()));
    let rows: Vec<Vec<String>> = model
        .inputs
        .iter()
        .map(|i| match &i.kind {
            InputKind::Displacement { coord } => {
                vec![
                    i.name.clone(),
                    "displacement".into(),
                    model.coords[*coord].name.clone(),
                ]
            }
            InputKind::Force { form: f } => vec![i.name.clone(), "force".into(), form(model, f)],
        })
        .collect();
    out.push_str(&table(&["name", "kind", "at"], &rows, 2));
    if !model.delayed.is_empty() {
        out.push_str(&format!(
            "\ndelayed inputs: {} (not independent: each follows its source)\n",
            model.delayed.len()
        ));
        let rows: Vec<Vec<String>> = model
            .delayed
            .iter()
            .map(|d| {
                vec![
                    d.name.clone(),
                    model.inputs[d.source].name.clone(),
                    format!("{} s", crate::text::num(d.delay_s, 8)),
                ]
            })
            .collect();
        out.push_str(&table(&["name", "follows", "delay"], &rows, 2));
    }

    out.push_str(&format!("\noutputs: {}\n", model.outputs.len()));
    let rows: Vec<Vec<String>> = model
        .outputs
        .iter()
        .map(|o| {
            let (kind, of) = match &o.kind {
                OutputKind::Displacement(f) => ("displacement", form(model, f)),
                OutputKind::Velocity(f) => ("velocity", form(model, f)),
                OutputKind::Acceleration(f) => ("acceleration", form(model, f)),
                OutputKind::Force { element } => ("force", model.elements[*element].name.clone()),
            };
            vec![o.name.clone(), kind.into(), of]
        })
        .collect();
    out.push_str(&table(&["name", "kind", "of"], &rows, 2));

    out.push_str(&format!("\nsweep: {}\n", model.sweep));

    if !model.params.is_empty() {
        out.push_str("\nparams:\n");
        let rows: Vec<Vec<String>> = model
            .params
            .iter()
            .map(|p| {
                let from = match p.source {
                    ValueSource::Default => String::new(),
                    ValueSource::Case => format!("(case {})", model.case.as_deref().unwrap_or("")),
                    ValueSource::CommandLine => "(--set)".into(),
                };
                vec![
                    p.name.clone(),
                    quantity_with_angle(p.value, p.dim, p.angle),
                    from,
                ]
            })
            .collect();
        out.push_str(&table(&["name", "value", ""], &rows, 2));
    }
    if !model.lets.is_empty() {
        out.push_str("\nlets:\n");
        let rows: Vec<Vec<String>> = model
            .lets
            .iter()
            .map(|p| vec![p.name.clone(), quantity_with_angle(p.value, p.dim, p.angle)])
            .collect();
        out.push_str(&table(&["name", "value"], &rows, 2));
    }
    if !model.case_names.is_empty() {
        out.push_str(&format!("\ncases: {}\n", model.case_names.join(", ")));
    }
    out.push_str(&format!("\nwarnings: {}\n", model.warnings.len()));
    out
}

/// `d` with its first coefficient positive: `d d^T` does not depend on the sign, and
/// `tread1 - road` reads better than `-tread1 + road`.
fn normalised(f: &qcar::model::LinearForm) -> qcar::model::LinearForm {
    match f.terms.first() {
        Some(&(_, c)) if c < 0.0 => f.scale(-1.0),
        _ => f.clone(),
    }
}
