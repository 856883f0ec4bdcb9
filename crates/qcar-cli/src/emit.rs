//! Where a command's answer goes and in which form: `--format` (or the extension of
//! `-o FILE`), stdout or the file (written atomically by `output`), and the header every
//! JSON document starts with: the `model`, its `case` and the `--set` overrides that
//! produced it (docs/schema/ has every command's keys).

use crate::Failure;
use clap::{Args, ValueEnum};
use qcar::model::Model;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The form of a command's answer.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Aligned text for people (the default).
    Table,
    /// Comma-separated rows with a header line, for spreadsheets, pandas and shells.
    Csv,
    /// One JSON document for other tools; its keys are in docs/schema/.
    Json,
}

impl Format {
    fn name(self) -> &'static str {
        match self {
            Format::Table => "table",
            Format::Csv => "csv",
            Format::Json => "json",
        }
    }
}

/// `--format` and `-o`, the same on every command that answers with a table.
#[derive(Args, Debug, Clone, Default)]
pub struct OutArgs {
    /// The answer's form: table (for people), csv (rows, for spreadsheets and pandas) or
    /// json (for tools; keys in docs/schema/). Default: from the extension of -o (.csv,
    /// .json), otherwise table.
    #[arg(long, value_enum)]
    pub format: Option<Format>,
    /// Write the answer to this file instead of stdout (atomically: the file is whole or
    /// left as it was). Without --format its extension picks the form.
    #[arg(short = 'o', long = "output-file", value_name = "FILE")]
    pub output_file: Option<PathBuf>,
}

impl OutArgs {
    /// The form to write: `--format`, or the extension of `-o`, or the table. A form the
    /// command does not have is a usage error naming the ones it has.
    pub fn format(&self, command: &str, forms: &[Format]) -> Result<Format, Failure> {
        let list = || {
            forms
                .iter()
                .map(|f| f.name())
                .collect::<Vec<_>>()
                .join(", ")
        };
        if let Some(f) = self.format {
            return if forms.contains(&f) {
                Ok(f)
            } else {
                Err(Failure::Usage(format!(
                    "`qcar {command}` has no {} form (it writes {}); use --format json for tools",
                    f.name(),
                    list()
                )))
            };
        }
        let Some(path) = &self.output_file else {
            return Ok(Format::Table);
        };
        let by_extension = match extension(path).as_deref() {
            Some("json") => Format::Json,
            Some("csv") => Format::Csv,
            _ => return Ok(Format::Table),
        };
        if forms.contains(&by_extension) {
            Ok(by_extension)
        } else {
            Err(Failure::Usage(format!(
                "{}: `qcar {command}` has no {} form (it writes {}); name the file .json, or give --format",
                path.display(),
                by_extension.name(),
                list()
            )))
        }
    }

    /// Writes the answer: streamed into `-o FILE` (refused if it is one of `inputs`, the
    /// model's files) or to stdout.
    pub fn write_stream(
        &self,
        inputs: &[PathBuf],
        fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), Failure> {
        match &self.output_file {
            Some(path) => {
                crate::output::refuse_inputs(std::slice::from_ref(path), inputs)?;
                crate::output::write_stream(path, fill)
            }
            None => crate::console::out_stream(fill),
        }
    }

    /// Writes a whole answer (see [`OutArgs::write_stream`]).
    pub fn write(&self, inputs: &[PathBuf], text: &str) -> Result<(), Failure> {
        self.write_stream(inputs, |w| w.write_all(text.as_bytes()))
    }

    /// Refuses `-o FILE` when it is one of the inputs, before any work is done.
    pub fn refuse_inputs(&self, inputs: &[PathBuf]) -> Result<(), Failure> {
        match &self.output_file {
            Some(path) => crate::output::refuse_inputs(std::slice::from_ref(path), inputs),
            None => Ok(()),
        }
    }
}

fn extension(path: &Path) -> Option<String> {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

/// `{"model": NAME, "case": CASE or null, "set": {NAME: EXPR, ...}}`: which model, case
/// and overrides a JSON document answers. `set` holds the `--set NAME=EXPR` arguments as
/// written (the last of a repeated name wins, as in the compiler).
pub fn header(model: &Model, set: &[String]) -> serde_json::Map<String, serde_json::Value> {
    let mut map = serde_json::Map::new();
    map.insert("model".into(), model.name.clone().into());
    map.insert("case".into(), model.case.clone().into());
    map.insert("set".into(), set_json(set));
    map
}

/// The `--set` arguments as a JSON object, NAME -> EXPR.
pub fn set_json(set: &[String]) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for s in set {
        let (name, value) = s.split_once('=').unwrap_or((s.as_str(), ""));
        map.insert(name.trim().to_string(), value.trim().to_string().into());
    }
    serde_json::Value::Object(map)
}

/// `doc` with the header's keys first (replacing any of the same name it had).
pub fn with_header(
    header: serde_json::Map<String, serde_json::Value>,
    doc: serde_json::Value,
) -> serde_json::Value {
    let mut out = header;
    if let serde_json::Value::Object(map) = doc {
        for (k, v) in map {
            if !out.contains_key(&k) {
                out.insert(k, v);
            }
        }
    }
    serde_json::Value::Object(out)
}

/// A sweep as `{"from_hz", "to_hz", "points", "spacing"}`.
pub fn sweep_json(sweep: &qcar::model::Sweep) -> serde_json::Value {
    serde_json::json!({
        "from_hz": sweep.from_hz,
        "to_hz": sweep.to_hz,
        "points": sweep.points,
        "spacing": match sweep.spacing {
            qcar::model::Spacing::Log => "log",
            qcar::model::Spacing::Lin => "lin",
        },
    })
}

/// A JSON document as the commands print it: pretty, with a final line break.
pub fn pretty(doc: &serde_json::Value) -> String {
    serde_json::to_string_pretty(doc).expect("JSON values serialise") + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    fn out(format: Option<Format>, file: Option<&str>) -> OutArgs {
        OutArgs {
            format,
            output_file: file.map(PathBuf::from),
        }
    }

    #[test]
    fn the_extension_picks_the_form_unless_format_is_given() {
        let all = [Format::Table, Format::Csv, Format::Json];
        let pick = |o: OutArgs| o.format("frf", &all).unwrap();
        assert_eq!(pick(out(None, None)), Format::Table);
        assert_eq!(pick(out(None, Some("a/b.JSON"))), Format::Json);
        assert_eq!(pick(out(None, Some("b.csv"))), Format::Csv);
        assert_eq!(pick(out(None, Some("b.txt"))), Format::Table);
        assert_eq!(pick(out(Some(Format::Csv), Some("b.json"))), Format::Csv);
        let some = [Format::Table, Format::Json];
        let e = out(None, Some("t.csv")).format("tune", &some).unwrap_err();
        assert!(matches!(e, Failure::Usage(m) if m.contains("no csv form")));
        let e = out(Some(Format::Csv), None)
            .format("tune", &some)
            .unwrap_err();
        assert!(matches!(e, Failure::Usage(m) if m.contains("table, json")));
    }

    #[test]
    fn set_is_an_object_of_the_overrides_as_written() {
        let v = set_json(&["beta=4".into(), "mis = 0.05 kg".into(), "beta=5".into()]);
        assert_eq!(v, serde_json::json!({"beta": "5", "mis": "0.05 kg"}));
    }
}
