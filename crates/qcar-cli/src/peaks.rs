//! `qcar peaks`: the resonance peaks and antiresonance notches of each response, found on
//! the sweep and refined by Brent's minimiser on the exact response.

use crate::emit::Format;
use crate::frf::{check_outputs, sweep_from_args};
use crate::load::load;
use crate::text::{num, table};
use crate::{Failure, PeaksArgs};
use qcar::analysis::{Extremum, ExtremumKind, channel_extrema};
use qcar::model::Model;
use qcar::syntax::name_list;

pub fn run(args: &PeaksArgs) -> Result<(), Failure> {
    let format = args
        .out
        .format("peaks", &[Format::Table, Format::Csv, Format::Json])?;
    let loaded = load(&args.model)?;
    args.out.refuse_inputs(&loaded.sources.paths())?;
    let model = &loaded.model;
    let sweep = sweep_from_args(model, &args.sweep)?;
    check_outputs(model, &args.output)?;
    if let Some(input) = &args.input
        && !model.inputs.iter().any(|i| &i.name == input)
    {
        let names: Vec<&str> = model.inputs.iter().map(|i| i.name.as_str()).collect();
        return Err(Failure::Usage(format!(
            "unknown input `{input}` (the model's inputs: {})",
            name_list(&names)
        )));
    }
    let grid = sweep.frequencies_hz();
    let mut responses = Vec::new();
    for (o, output) in model.outputs.iter().enumerate() {
        if !args.output.is_empty() && !args.output.contains(&output.name) {
            continue;
        }
        for (i, input) in model.inputs.iter().enumerate() {
            if args.input.as_ref().is_some_and(|name| name != &input.name) {
                continue;
            }
            let extrema = channel_extrema(model, o, i, &grid)
                .map_err(|e| Failure::Numerical(e.to_string()))?;
            responses.push((output.name.as_str(), input.name.as_str(), extrema));
        }
    }
    let text = match format {
        Format::Json => json(model, &args.model.set, &responses),
        Format::Csv => csv(&responses),
        Format::Table => {
            let mut out = format!("{} on {}\n", label(model), sweep);
            for (output, input, extrema) in &responses {
                out.push_str(&format!("\n{output} / {input}\n"));
                out.push_str(&extrema_table(extrema, 2));
            }
            out
        }
    };
    args.out.write(&loaded.sources.paths(), &text)
}

/// One row an extremum: `output,input,kind,frequency_hz,magnitude,db,singular`.
fn csv(responses: &[(&str, &str, Vec<Extremum>)]) -> String {
    let mut out = String::from("output,input,kind,frequency_hz,magnitude,db,singular\n");
    for (output, input, extrema) in responses {
        for e in extrema {
            let kind = match e.kind {
                ExtremumKind::Peak => "peak",
                ExtremumKind::Notch => "notch",
            };
            out.push_str(&format!(
                "{output},{input},{kind},{:e},{:e},{:e},{}\n",
                e.frequency_hz,
                e.magnitude,
                e.db(),
                e.singular
            ));
        }
    }
    out
}

fn label(model: &Model) -> String {
    match &model.case {
        Some(case) => format!("{}@{case}", model.name),
        None => model.name.clone(),
    }
}

/// `{"frequency_hz", "magnitude", "db"}` for each extremum of `kind`.
pub fn extrema_json(extrema: &[Extremum], kind: ExtremumKind) -> serde_json::Value {
    extrema
        .iter()
        .filter(|e| e.kind == kind)
        .map(|e| {
            serde_json::json!({
                "frequency_hz": e.frequency_hz,
                "magnitude": e.magnitude,
                "db": e.db(),
                "singular": e.singular,
            })
        })
        .collect()
}

fn json(model: &Model, set: &[String], responses: &[(&str, &str, Vec<Extremum>)]) -> String {
    let list: Vec<serde_json::Value> = responses
        .iter()
        .map(|(output, input, extrema)| {
            serde_json::json!({
                "output": output,
                "input": input,
                "peaks": extrema_json(extrema, ExtremumKind::Peak),
                "notches": extrema_json(extrema, ExtremumKind::Notch),
            })
        })
        .collect();
    let mut doc = serde_json::Value::Object(crate::emit::header(model, set));
    // One response: its lists at the top level too.
    if let [only] = list.as_slice() {
        doc["output"] = only["output"].clone();
        doc["input"] = only["input"].clone();
        doc["peaks"] = only["peaks"].clone();
        doc["notches"] = only["notches"].clone();
    }
    doc["responses"] = list.into();
    serde_json::to_string_pretty(&doc).expect("JSON values serialise") + "\n"
}

/// How many digits a table of extrema shows.
#[derive(Debug, Clone, Copy)]
pub struct Digits {
    /// Significant digits of the frequency and of the magnitude.
    pub frequency: usize,
    pub magnitude: usize,
    /// Decimals of the dB value.
    pub db: usize,
}

/// Enough digits to compare refined values (`qcar peaks`, `qcar tune`).
pub const PRECISE: Digits = Digits {
    frequency: 7,
    magnitude: 5,
    db: 2,
};

/// The peaks and the notches as two small tables.
pub fn extrema_table(extrema: &[Extremum], indent: usize) -> String {
    extrema_table_with(extrema, indent, PRECISE)
}

/// [`extrema_table`] with the given digits.
pub fn extrema_table_with(extrema: &[Extremum], indent: usize, digits: Digits) -> String {
    let pad = " ".repeat(indent);
    let mut out = String::new();
    for (kind, title) in [
        (ExtremumKind::Peak, "peaks"),
        (ExtremumKind::Notch, "notches"),
    ] {
        let rows: Vec<Vec<String>> = extrema
            .iter()
            .filter(|e| e.kind == kind)
            .map(|e| {
                let f = num(e.frequency_hz, digits.frequency);
                match singular_cells(e) {
                    Some((mag, db)) => vec![f, mag, db],
                    None => vec![
                        f,
                        num(e.magnitude, digits.magnitude),
                        format!("{:.*}", digits.db, e.db()),
                    ],
                }
            })
            .collect();
        if rows.is_empty() {
            out.push_str(&format!("{pad}{title}: none in the sweep\n"));
        } else {
            out.push_str(&format!("{pad}{title}:\n"));
            out.push_str(&table(&["f [Hz]", "|T|", "dB"], &rows, indent + 2));
        }
    }
    out
}

/// How a table shows an extremum on a root of the real frequency axis, whose value is
/// only rounding: `None` for an ordinary one.
pub fn singular_cells(e: &Extremum) -> Option<(String, String)> {
    match (e.singular, e.kind) {
        (false, _) => None,
        (true, ExtremumKind::Peak) => Some(("~inf (undamped)".into(), "inf".into())),
        (true, ExtremumKind::Notch) => Some(("~0 (a zero)".into(), "-inf".into())),
    }
}
