//! Compile the paper's 2-DOF quarter car, print its mass and stiffness matrices, and find
//! the body-bounce peak of the transmissibility on a fine grid.
//!
//! Run with `cargo run -p qcar --example quarter_car_matrices`.

use qcar::{CompileOptions, compile_str, frequency_response};

const MODEL: &str = "
model quarter_car_2dof
param ms = 454 kg; param mus = 45.4 kg
param ktr = 176 kN/m; param ks = 22 kN/m; param cs = 2.2 kN*s/m
input road
mass wheel = mus
mass body = ms
spring tire (road, wheel) k = ktr
spring susp (wheel, body) k = ks
damper shock (wheel, body) c = cs
output T = body
";

/// Returns the body-bounce peak (frequency in Hz, |T|).
fn run() -> (f64, f64) {
    let model = compile_str(MODEL, &CompileOptions::default()).expect("the model compiles");
    let names: Vec<&str> = model.coords.iter().map(|c| c.name.as_str()).collect();
    println!("coordinates (free first): {names:?}");
    let m = model.matrices.mass.to_dense();
    let k = model.matrices.stiffness.to_dense();
    for i in 0..model.n_coords() {
        let m_row: Vec<String> = (0..model.n_coords())
            .map(|j| format!("{:>8.1}", m[(i, j)]))
            .collect();
        let k_row: Vec<String> = (0..model.n_coords())
            .map(|j| format!("{:>9.0}", k[(i, j)].re))
            .collect();
        println!(
            "M[{}] = {}    K[{}] = {}",
            names[i],
            m_row.join(" "),
            names[i],
            k_row.join(" ")
        );
    }
    let freqs: Vec<f64> = (0..2000).map(|i| 0.5 + i as f64 * 0.001).collect();
    let frf = frequency_response(&model, &freqs).expect("the sweep runs");
    let t = &frf.response("T", "road").expect("T/road exists").values;
    let (i, peak) = t
        .iter()
        .map(|v| v.norm())
        .enumerate()
        .fold(
            (0, 0.0),
            |best, (i, v)| if v > best.1 { (i, v) } else { best },
        );
    println!("body bounce peak: |T| = {peak:.3} at {:.3} Hz", freqs[i]);
    (freqs[i], peak)
}

fn main() {
    run();
}

#[test]
fn bounce_peak_is_near_one_hertz() {
    let (f, peak) = run();
    // The paper's body mode: damped natural frequency 1.02 Hz, damping ratio ~0.3.
    assert!((0.9..1.1).contains(&f), "{f}");
    assert!((1.5..3.0).contains(&peak), "{peak}");
}
