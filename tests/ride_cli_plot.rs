//! `qcar plot --kind psd`: the response PSD on a random road, through the built binary.
//! The curve's pixels are read back through the axis ticks of the SVG and compared with
//! `|H|^2 G(f)` computed here from the library's frequency response.

mod cli;

use cli::{qcar, stderr};
use qcar::analysis::ride::Road;

const QUARTER: &str = "models/paper/quarter_car_2dof.qcar";
const HALF: &str = "models/ride/half_car_delay.qcar";

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("qcar-psd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn ok(args: &[&str]) {
    let out = qcar(args);
    assert!(
        out.status.success(),
        "qcar {}: {}",
        args.join(" "),
        stderr(&out)
    );
}

fn usage_error(args: &[&str], needle: &str) {
    let out = qcar(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "qcar {}: {err}", args.join(" "));
    assert!(err.contains(needle), "qcar {}: {err}", args.join(" "));
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

/// The `points` of every polyline in the SVG.
fn polylines(svg: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("points=\"")
        .skip(1)
        .map(|s| {
            s.split('"')
                .next()
                .unwrap()
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

/// The tick labels: (anchor, x, y, text).
fn ticks(svg: &str) -> Vec<(String, f64, f64, String)> {
    svg.split("<text ")
        .skip(1)
        .map(|s| {
            let attr = |name: &str| {
                let a = s.split(&format!("{name}=\"")).nth(1).unwrap();
                a.split('"').next().unwrap().to_string()
            };
            let text = s.split('>').nth(1).unwrap().split('<').next().unwrap();
            (
                attr("text-anchor"),
                attr("x").parse().unwrap(),
                attr("y").parse().unwrap(),
                text.trim().to_string(),
            )
        })
        .collect()
}

/// A log axis from two ticks: pixel = a + b log10(value).
fn log_axis(ticks: &[(f64, f64)]) -> impl Fn(f64) -> f64 {
    let (p0, v0) = ticks[0];
    let (p1, v1) = *ticks.last().unwrap();
    let b = (p1 - p0) / (v1.log10() - v0.log10());
    move |pixel: f64| 10f64.powf(v0.log10() + (pixel - p0) / b)
}

#[test]
fn psd_curve_matches_the_response_times_the_road() {
    let svg = tmp("quarter.svg");
    ok(&[
        "plot",
        QUARTER,
        "--kind",
        "psd",
        "--road",
        "C",
        "--speed",
        "72km/h",
        "-o",
        svg.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    for label in ["PSD [m^2/Hz]", "frequency [Hz]", "class C road at 20 m/s"] {
        assert!(text.contains(label), "the SVG lacks `{label}`");
    }
    // One solid curve: one long polyline (the others are the frame, ticks and legend).
    let lines = polylines(&text);
    let long: Vec<&Vec<(f64, f64)>> = lines.iter().filter(|l| l.len() > 100).collect();
    assert_eq!(long.len(), 1, "one curve");
    let curve = long[0];
    let ticks = ticks(&text);
    let number = |t: &str| t.parse::<f64>().ok().filter(|v| *v > 0.0);
    let xs: Vec<(f64, f64)> = ticks
        .iter()
        .filter(|t| t.0 == "middle")
        .filter_map(|t| number(&t.3).map(|v| (t.1, v)))
        .collect();
    let ys: Vec<(f64, f64)> = ticks
        .iter()
        .filter(|t| t.0 == "end")
        .filter_map(|t| number(&t.3).map(|v| (t.2, v)))
        .collect();
    assert!(xs.len() >= 2 && ys.len() >= 2, "{xs:?} {ys:?}");
    let (fx, fy) = (log_axis(&xs), log_axis(&ys));

    let source = std::fs::read_to_string(cli::root().join(QUARTER)).unwrap();
    let model = qcar::compile_str(&source, &qcar::CompileOptions::default()).unwrap();
    let road = Road::class('C').unwrap();
    let mut checked = 0;
    for f in [0.3, 1.0, 3.0, 10.0, 30.0] {
        // The curve's vertex nearest the frequency.
        let &(px, py) = curve
            .iter()
            .min_by(|a, b| {
                (fx(a.0).ln() - f64::ln(f))
                    .abs()
                    .total_cmp(&(fx(b.0).ln() - f64::ln(f)).abs())
            })
            .unwrap();
        let f_drawn = fx(px);
        let h = qcar::frequency_response(&model, &[f_drawn])
            .unwrap()
            .responses[0]
            .values[0];
        let expected = h.norm_sqr() * road.temporal_psd(f_drawn, 20.0);
        // Pixels are whole numbers: a pixel is about 1/35 of a decade here.
        let error = (fy(py) / expected).log10().abs();
        assert!(error < 0.05, "{f} Hz: drawn {} vs {expected}", fy(py));
        checked += 1;
    }
    assert_eq!(checked, 5);
    // Everything inside the figure.
    for (x, y) in curve {
        assert!((0.0..=900.0).contains(x) && (0.0..=600.0).contains(y));
    }
}

#[test]
fn psd_draws_one_curve_per_model_and_output_with_weighting() {
    let svg = tmp("half.svg");
    let png = tmp("half.png");
    for path in [&svg, &png] {
        ok(&[
            "plot",
            HALF,
            QUARTER,
            "--kind",
            "psd",
            "--road",
            "B",
            "--speed",
            "20m/s",
            "-o",
            path.to_str().unwrap(),
        ]);
    }
    // Every output of both models, named with the model, each unit in the legend.
    let text = std::fs::read_to_string(&svg).unwrap();
    for label in [
        "half_car_delay heave_acc [(m/s^2)^2/Hz]",
        "half_car_delay tyre_r_load [N^2/Hz]",
        "quarter_car_2dof T [m^2/Hz]",
        "half_car_delay vs quarter_car_2dof, class B road at 20 m/s",
    ] {
        assert!(text.contains(label), "the SVG lacks `{label}`");
    }
    // An output named must be in every model, as for the other kinds.
    usage_error(
        &[
            "plot",
            HALF,
            QUARTER,
            "--kind",
            "psd",
            "--road",
            "B",
            "--speed",
            "20m/s",
            "--output",
            "heave_acc",
            "-o",
            "x.svg",
        ],
        "unknown output `heave_acc`",
    );
    let svg = tmp("two.svg");
    ok(&[
        "plot",
        HALF,
        "--kind",
        "psd",
        "--road",
        "B",
        "--speed",
        "20m/s",
        "--output",
        "heave_acc",
        "--output",
        "travel_f",
        "--weight",
        "heave_acc=wk",
        "--param",
        "kf=18kN/m,26kN/m",
        "-o",
        svg.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&svg).unwrap();
    for label in [
        "kf=18000 N/m heave_acc (Wk weighted)",
        "kf=26000 N/m travel_f",
        "see legend",
        "(m/s^2)^2/Hz",
    ] {
        assert!(text.contains(label), "the SVG lacks `{label}`");
    }
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
}

#[test]
fn psd_usage_errors() {
    let base = ["plot", QUARTER, "-o", "never.svg"];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [base, extra].concat()
    }
    usage_error(
        &with(&base, &["--kind", "psd", "--speed", "20m/s"]),
        "--kind psd needs --road",
    );
    usage_error(
        &with(&base, &["--kind", "psd", "--road", "B"]),
        "--kind psd needs --speed",
    );
    usage_error(
        &with(
            &base,
            &["--kind", "psd", "--road", "B", "--speed", "10m/s,20m/s"],
        ),
        "draws one speed",
    );
    usage_error(&with(&base, &["--road", "B"]), "--road: only `--kind psd`");
    usage_error(
        &with(&base, &["--kind", "bode", "--speed", "20m/s"]),
        "--speed: only `--kind psd`",
    );
    usage_error(
        &with(
            &base,
            &[
                "--kind", "psd", "--road", "B", "--speed", "20m/s", "--weight", "T=wk",
            ],
        ),
        "translational accelerations",
    );
    usage_error(
        &with(&base, &["--kind", "psd", "--road", "Q", "--speed", "20m/s"]),
        "--road Q",
    );
    assert!(!cli::root().join("never.svg").exists());
}
