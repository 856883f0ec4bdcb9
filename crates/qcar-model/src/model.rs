//! The compiled model: coordinates, elements, inputs, outputs and the assembled matrices.
//! Everything here is in SI units, frequencies in the sweep in Hz. Also the one table of
//! element kinds ([`KINDS`]).
//!
//! Architecture invariant: data and the facts of the language about it; no evaluation.

use crate::form::LinearForm;
use crate::units::{Dim, Exps};
use faer::c64;
use faer::sparse::SparseColMat;
use qcar_syntax::{Diagnostic, Span};

/// A compiled network: what every analysis takes.
#[derive(Debug, Clone)]
pub struct Model {
    pub name: String,
    pub description: Option<String>,
    /// The case the parameters were evaluated under, if any.
    pub case: Option<String>,
    /// Free coordinates first (indices `0..n_free`), then the prescribed ones (inputs).
    pub coords: Vec<Coordinate>,
    pub n_free: usize,
    pub elements: Vec<Element>,
    /// The independent inputs: every response is to one of them.
    pub inputs: Vec<Input>,
    /// Inputs that follow another with a delay (`input road_r = delay(road_f, TIME)`):
    /// not independent, their paths are part of the responses to their source.
    pub delayed: Vec<DelayedInput>,
    pub outputs: Vec<Output>,
    pub sweep: Sweep,
    pub params: Vec<ParamValue>,
    pub lets: Vec<ParamValue>,
    /// Names of every case the file declares, in order.
    pub case_names: Vec<String>,
    pub matrices: Matrices,
    pub warnings: Vec<Diagnostic>,
}

impl Model {
    pub fn n_coords(&self) -> usize {
        self.coords.len()
    }

    pub fn n_prescribed(&self) -> usize {
        self.coords.len() - self.n_free
    }

    pub fn coord_index(&self, name: &str) -> Option<usize> {
        self.coords.iter().position(|c| c.name == name)
    }

    /// The delayed inputs that follow input `input` (an index into `inputs`).
    pub fn delays_of(&self, input: usize) -> impl Iterator<Item = &DelayedInput> {
        self.delayed.iter().filter(move |d| d.source == input)
    }

    pub fn output(&self, name: &str) -> Option<&Output> {
        self.outputs.iter().find(|o| o.name == name)
    }

    pub fn param(&self, name: &str) -> Option<&ParamValue> {
        self.params.iter().find(|p| p.name == name)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoordKind {
    /// A coordinate that carries mass (`mass NAME = ...`).
    Mass,
    /// A massless coordinate (`node NAME`).
    Node,
    /// A prescribed displacement (`input NAME`).
    Input,
}

#[derive(Debug, Clone)]
pub struct Coordinate {
    pub name: String,
    pub kind: CoordKind,
    /// Length for translations, dimensionless for rotations (a mass in `kg*m^2`).
    pub dim: Dim,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementKind {
    /// A mass on its own coordinate, or `mass NAME = EXPR at FORM`.
    Mass,
    Spring,
    Damper,
    Inerter,
    /// A lever's isolator mass, moving at `ratio*LOAD - (ratio-1)*BASE`.
    Lever,
}

/// What an element kind is and needs: the one table of element kinds.
#[derive(Debug)]
pub struct KindSpec {
    pub kind: ElementKind,
    pub keyword: &'static str,
    /// The matrix it adds to.
    pub matrix: MatrixKind,
    /// The key of its coefficient (what goes into its matrix).
    pub coefficient: &'static str,
    /// Its arguments (`k = ...`).
    pub keys: &'static [&'static str],
    /// The ones it cannot do without.
    pub required: &'static [&'static str],
    /// The coefficient, as messages name it ("a spring's k").
    pub what: &'static str,
    /// An example of each key, for hints, in the order of `keys`.
    pub examples: &'static [&'static str],
}

/// Every element kind, in the order of [`ElementKind`].
pub const KINDS: &[KindSpec] = &[
    KindSpec {
        kind: ElementKind::Mass,
        coefficient: "mass",
        keyword: "mass",
        matrix: MatrixKind::Mass,
        keys: &[],
        required: &[],
        what: "a mass",
        examples: &[],
    },
    KindSpec {
        kind: ElementKind::Spring,
        coefficient: "k",
        keyword: "spring",
        matrix: MatrixKind::Stiffness,
        keys: &["k", "loss"],
        required: &["k"],
        what: "a spring's k",
        examples: &["k = 20 kN/m", "loss = 0.1"],
    },
    KindSpec {
        kind: ElementKind::Damper,
        coefficient: "c",
        keyword: "damper",
        matrix: MatrixKind::Damping,
        keys: &["c"],
        required: &["c"],
        what: "a damper's c",
        examples: &["c = 2 kN*s/m"],
    },
    KindSpec {
        kind: ElementKind::Inerter,
        coefficient: "b",
        keyword: "inerter",
        matrix: MatrixKind::Mass,
        keys: &["b"],
        required: &["b"],
        what: "an inerter's b",
        examples: &["b = 50 kg"],
    },
    KindSpec {
        kind: ElementKind::Lever,
        coefficient: "mass",
        keyword: "lever",
        matrix: MatrixKind::Mass,
        keys: &["ratio", "mass"],
        required: &["ratio", "mass"],
        what: "a lever's mass",
        examples: &["ratio = 3.3", "mass = 0.5 kg"],
    },
];

impl ElementKind {
    /// This kind's row of [`KINDS`].
    pub fn spec(self) -> &'static KindSpec {
        &KINDS[self as usize]
    }

    pub fn keyword(self) -> &'static str {
        self.spec().keyword
    }

    /// Whether the element adds to the mass matrix (a mass, lever or inerter).
    pub fn is_inertial(self) -> bool {
        self.matrix() == MatrixKind::Mass
    }

    /// Which matrix the element adds to.
    pub fn matrix(self) -> MatrixKind {
        self.spec().matrix
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatrixKind {
    Mass,
    Damping,
    Stiffness,
}

/// One element: `coefficient * d d^T` added to its matrix, `d = p - q`.
#[derive(Debug, Clone)]
pub struct Element {
    pub name: String,
    pub kind: ElementKind,
    /// kg (or kg*m^2), N*s/m or N/m in SI; for a spring the real stiffness.
    pub coefficient: f64,
    /// A spring's loss factor (structural damping): its stiffness is `k (1 + i loss)`.
    pub loss: f64,
    /// `d = p - q` over the model's coordinates.
    pub form: LinearForm,
    /// The dimension of `d`: length for translations, 1 for rotations.
    pub form_dim: Exps,
    pub span: Span,
}

impl Element {
    /// The dimension of `coefficient`: N/m, N*s/m or kg for a translation.
    pub fn coefficient_dim(&self) -> Exps {
        coefficient_exps(self.kind, self.form_dim).expect("checked when the element was lowered")
    }
}

/// The dimension an element's coefficient needs when its form has dimension `form_dim`:
/// `energy * s^t / form_dim^2`, with `t` = 0 (stiffness), 1 (damping) or 2 (mass);
/// `None` when that is out of range (a form of an absurd dimension).
pub fn coefficient_exps(kind: ElementKind, form_dim: Exps) -> Option<Exps> {
    let time_power = match kind.matrix() {
        MatrixKind::Stiffness => 0,
        MatrixKind::Damping => 1,
        MatrixKind::Mass => 2,
    };
    Exps::ENERGY
        .combine(time_power, Exps::TIME)?
        .combine(-2, form_dim)
}

impl Element {
    /// The element's contribution to `Z(w) = K + i w C - w^2 M`, per unit `d`:
    /// the force it transmits is `impedance(w) * d`.
    pub fn impedance(&self, omega: f64) -> c64 {
        match self.kind.matrix() {
            MatrixKind::Stiffness => c64::new(self.coefficient, self.coefficient * self.loss),
            MatrixKind::Damping => c64::new(0.0, omega * self.coefficient),
            MatrixKind::Mass => c64::new(-omega * omega * self.coefficient, 0.0),
        }
    }
}

#[derive(Debug, Clone)]
pub enum InputKind {
    /// A prescribed displacement of coordinate `coord` (an index into `Model::coords`).
    Displacement { coord: usize },
    /// A force applied along a form: generalized force column `form`.
    Force { form: LinearForm },
}

#[derive(Debug, Clone)]
pub struct Input {
    pub name: String,
    pub kind: InputKind,
    pub span: Span,
}

/// A prescribed displacement that is the input `source` delayed by `delay_s` seconds:
/// the response to `source` at `w` is the sum of the paths through its own coordinate and
/// through `coord` times `e^(-i w delay_s)`.
#[derive(Debug, Clone)]
pub struct DelayedInput {
    pub name: String,
    /// The prescribed coordinate (an index into `Model::coords`).
    pub coord: usize,
    /// The independent input it follows (an index into `Model::inputs`; a delay of a
    /// delayed input is followed back to its independent source, the delays summed).
    pub source: usize,
    pub delay_s: f64,
    pub span: Span,
}

#[derive(Debug, Clone)]
pub enum OutputKind {
    Displacement(LinearForm),
    Velocity(LinearForm),
    Acceleration(LinearForm),
    /// The force transmitted by an element (an index into `Model::elements`).
    Force {
        element: usize,
    },
}

#[derive(Debug, Clone)]
pub struct Output {
    pub name: String,
    pub kind: OutputKind,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spacing {
    Log,
    Lin,
}

/// A frequency grid, in Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    pub from_hz: f64,
    pub to_hz: f64,
    pub points: usize,
    pub spacing: Spacing,
}

impl std::fmt::Display for Sweep {
    /// `0.1 Hz .. 1000 Hz, 2000 points, log`, as the `sweep` line writes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let spacing = match self.spacing {
            Spacing::Log => "log",
            Spacing::Lin => "lin",
        };
        write!(
            f,
            "{} Hz .. {} Hz, {} points, {spacing}",
            self.from_hz, self.to_hz, self.points
        )
    }
}

impl Sweep {
    /// The grid a model gets when it has no `sweep` line.
    pub const DEFAULT: Sweep = Sweep {
        from_hz: 0.1,
        to_hz: 1000.0,
        points: 1000,
        spacing: Spacing::Log,
    };

    pub fn frequencies_hz(&self) -> Vec<f64> {
        let n = self.points;
        if n == 1 {
            return vec![self.from_hz];
        }
        // Across more than the range of f64 (1e-300 .. 1e300 Hz) the ratio overflows:
        // interpolate the logarithms instead.
        let ratio = self.to_hz / self.from_hz;
        let (ln_from, ln_to) = (self.from_hz.ln(), self.to_hz.ln());
        (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                match self.spacing {
                    Spacing::Lin => self.from_hz + t * (self.to_hz - self.from_hz),
                    Spacing::Log if ratio.is_finite() => self.from_hz * ratio.powf(t),
                    Spacing::Log if i + 1 == n => self.to_hz,
                    Spacing::Log => (ln_from + t * (ln_to - ln_from)).exp().max(self.from_hz),
                }
            })
            .collect()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueSource {
    Default,
    Case,
    CommandLine,
}

/// A param's or let's value as the model was compiled.
#[derive(Debug, Clone)]
pub struct ParamValue {
    pub name: String,
    pub value: f64,
    pub dim: Dim,
    /// The radians in the value's unit (1 for `62.83 rad/s` or `10 deg`): the value is
    /// in rad/s, not Hz, or in rad (see `Quantity::angle`).
    pub angle: i8,
    pub source: ValueSource,
}

/// `M`, `C`, `K` over all coordinates (free first, then prescribed); `K` is complex where
/// a spring has a loss factor.
#[derive(Debug, Clone)]
pub struct Matrices {
    pub mass: SparseColMat<usize, f64>,
    pub damping: SparseColMat<usize, f64>,
    pub stiffness: SparseColMat<usize, c64>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_kind_table_is_in_the_order_of_the_kinds() {
        for (i, spec) in KINDS.iter().enumerate() {
            assert_eq!(spec.kind as usize, i, "{}", spec.keyword);
            assert_eq!(spec.keys.len(), spec.examples.len(), "{}", spec.keyword);
            assert!(spec.required.iter().all(|k| spec.keys.contains(k)));
            assert!(spec.keys.is_empty() || spec.keys.contains(&spec.coefficient));
        }
    }
}
