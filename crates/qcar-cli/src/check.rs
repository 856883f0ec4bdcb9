//! `qcar check`: parse and compile, then list what the model is made of.

use crate::load::load;
use crate::text::{form, num, quantity, quantity_with_angle, table};
use crate::{Failure, ModelArgs};
use qcar::model::units::Dim;
use qcar::model::{CoordKind, ElementKind, InputKind, Model, OutputKind, ValueSource};

pub fn run(args: &ModelArgs) -> Result<(), Failure> {
    let loaded = load(args)?;
    crate::console::out(&report(&loaded.model))?;
    Ok(())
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
            let kind = match c.kind {
                CoordKind::Mass => "mass",
                CoordKind::Node => "node",
                CoordKind::Input => "input",
            };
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
