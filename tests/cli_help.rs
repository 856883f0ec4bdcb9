//! The command-line help: `--output` names a channel and a file name given to it gets a
//! hint towards `-o`; `--format` is explained on every command that has it; `tune`'s
//! summary names all three targets.

mod cli;

use cli::{qcar, stderr, stdout};

const SDOF: &str = "models/paper/sdof.qcar";
const HALF: &str = "models/ride/half_car_delay.qcar";

/// The subcommands `qcar --help` lists.
fn subcommands() -> Vec<String> {
    let help = stdout(&qcar(&["--help"]));
    help.split("Commands:")
        .nth(1)
        .unwrap()
        .split("Options:")
        .next()
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// The short help line of `flag` in `qcar COMMAND -h`, if the command has it.
fn flag_help(command: &str, flag: &str) -> Option<String> {
    let out = qcar(&[command, "-h"]);
    assert!(out.status.success(), "{command} -h: {}", stderr(&out));
    let help = stdout(&out);
    let mut lines = help.lines();
    while let Some(line) = lines.next() {
        let trimmed = line.trim_start();
        if trimmed.starts_with(&format!("{flag} ")) || trimmed.contains(&format!(", {flag} ")) {
            // The text after the flag and its value name, or on the next line when the
            // value name is long.
            let rest = trimmed.split_once('>').map_or("", |(_, r)| r).trim();
            let text = if rest.is_empty() {
                lines.next().unwrap_or("").trim().to_string()
            } else {
                rest.to_string()
            };
            return Some(text);
        }
    }
    None
}

#[test]
fn format_is_explained_on_every_command_that_has_it() {
    let commands = subcommands();
    assert!(commands.len() >= 14, "{commands:?}");
    let mut with_format = 0;
    for command in &commands {
        if let Some(text) = flag_help(command, "--format") {
            with_format += 1;
            // More than clap's own `[default: ...] [possible values: ...]`.
            let own = text.split('[').next().unwrap().trim();
            assert!(
                own.len() > 10,
                "`qcar {command} --format` has no help: {text:?}"
            );
        }
    }
    assert!(with_format >= 10, "{with_format} commands with --format");
}

#[test]
fn output_says_it_names_a_channel_and_a_file_name_gets_a_hint_to_o() {
    let mut with_output = 0;
    for command in subcommands() {
        if let Some(text) = flag_help(&command, "--output") {
            with_output += 1;
            assert!(
                text.contains("channel") || text.contains("`output` of the model"),
                "`qcar {command} --output`: {text:?}"
            );
        }
    }
    // frf, peaks, zeros, compare, tune, sweep, plot, ride.
    assert!(with_output >= 8, "{with_output} commands with --output");
    let cases: [&[&str]; 6] = [
        &["frf", SDOF, "--output", "out.csv"],
        &["peaks", SDOF, "--output", "peaks.JSON"],
        &["zeros", SDOF, "--output", "results/T"],
        &["plot", SDOF, "--output", "fig.png", "-o", "never.svg"],
        &["sweep", SDOF, "--param", "f0=1Hz,2Hz", "--output", "t.txt"],
        &[
            "ride", HALF, "--road", "B", "--speed", "20m/s", "--output", "ride.csv",
        ],
    ];
    for args in cases {
        let out = qcar(args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "qcar {}: {err}", args.join(" "));
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        let name = args[args.iter().position(|a| *a == "--output").unwrap() + 1];
        assert!(
            err.contains(&format!("unknown output `{name}`"))
                && err.contains(&format!("to write a file, use -o {name}")),
            "qcar {}: {err}",
            args.join(" ")
        );
    }
    assert!(!cli::root().join("never.svg").exists());
    // A name that is no file name gets the model's outputs and no such hint.
    let out = qcar(&["frf", SDOF, "--output", "X"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("unknown output `X`") && !err.contains("-o"),
        "{err}"
    );
    // And a channel is still a channel.
    assert!(qcar(&["zeros", SDOF, "--output", "T"]).status.success());
}

#[test]
fn tune_help_names_every_target() {
    let help = stdout(&qcar(&["tune", "--help"]));
    let summary: String = help.split("Usage:").next().unwrap().into();
    for flag in ["--zero-at", "--pole-at", "--peak-at"] {
        assert!(summary.contains(flag), "{summary}");
    }
    let top = stdout(&qcar(&["--help"]));
    let line = top
        .lines()
        .find(|l| l.trim_start().starts_with("tune "))
        .unwrap();
    assert!(line.contains("--peak-at"), "{line}");
}
