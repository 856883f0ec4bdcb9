//! Physical dimensions, the unit table (the one of the program: the CLI reads its
//! quantities through [`crate::eval_constant`]) and the names of dimensions.
//!
//! Architecture invariant: no other module combines exponents ([`Exps::combine`] is the one
//! checked place) or lists units or dimension names.
//!
//! A dimension is a vector of integer exponents over mass, length and time. Angles are
//! dimensionless (`rad`), so a rotational coordinate has dimension 1 and its inertia
//! `kg*m^2`. A bare number has no dimension of its own ([`Dim::Free`]): alone it is the
//! SI value of whatever the slot needs; in a product it counts as a pure number.

use std::fmt;

/// Exponents of (kg, m, s).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Default)]
pub struct Exps(pub [i8; 3]);

impl Exps {
    pub const NONE: Exps = Exps([0, 0, 0]);
    pub const MASS: Exps = Exps([1, 0, 0]);
    pub const LENGTH: Exps = Exps([0, 1, 0]);
    pub const TIME: Exps = Exps([0, 0, 1]);
    pub const FREQUENCY: Exps = Exps([0, 0, -1]);
    /// Energy, kg*m^2/s^2: what `coefficient * d^2` must be, with a stiffness.
    pub const ENERGY: Exps = Exps([1, 2, -2]);
    /// A rotational inertia, kg*m^2.
    pub const INERTIA: Exps = Exps([1, 2, 0]);

    /// `self + n * other`, exponent by exponent: the one place exponents are combined.
    /// `None` when an exponent leaves the range a dimension can hold (|e| <= 127): the
    /// caller reports "unit power out of range".
    pub fn combine(self, n: i64, other: Exps) -> Option<Exps> {
        let mut out = [0i8; 3];
        for ((o, &a), &b) in out.iter_mut().zip(&self.0).zip(&other.0) {
            let e = i64::from(a).checked_add(i64::from(b).checked_mul(n)?)?;
            *o = i8::try_from(e).ok()?;
        }
        Some(Exps(out))
    }

    /// The dimension of a product.
    pub fn times(self, o: Exps) -> Option<Exps> {
        self.combine(1, o)
    }

    /// The dimension of a quotient.
    pub fn over(self, o: Exps) -> Option<Exps> {
        self.combine(-1, o)
    }

    /// The dimension of `self^n`.
    pub fn pow(self, n: i64) -> Option<Exps> {
        Exps::NONE.combine(n, self)
    }

    /// Half of each exponent, if all are even (for `sqrt`).
    pub fn half(self) -> Option<Exps> {
        self.0
            .iter()
            .all(|e| e % 2 == 0)
            .then(|| Exps([self.0[0] / 2, self.0[1] / 2, self.0[2] / 2]))
    }

    pub fn is_none(self) -> bool {
        self == Exps::NONE
    }

    /// What a value of this dimension is, with its SI unit and an example, when it is one
    /// the language names: ("a stiffness", "N/m", "30 kN/m or 30 N/m").
    pub fn quantity_name(self) -> Option<&'static DimName> {
        DIM_NAMES.iter().find(|n| n.exps == self)
    }
}

/// A dimension the language has a name for (the one table of them).
#[derive(Debug)]
pub struct DimName {
    pub exps: Exps,
    /// "a stiffness"
    pub name: &'static str,
    /// "N/m"
    pub unit: &'static str,
    /// Units to write a value of it in, for hints: `["kN/m", "N/m"]`.
    pub examples: &'static [&'static str],
}

/// The dimensions the language names, in messages and hints.
pub const DIM_NAMES: &[DimName] = &[
    DimName {
        exps: Exps([1, 0, -2]),
        name: "a stiffness",
        unit: "N/m",
        examples: &["kN/m", "N/m"],
    },
    DimName {
        exps: Exps([1, 0, -1]),
        name: "a damping",
        unit: "N*s/m",
        examples: &["kN*s/m", "N*s/m"],
    },
    DimName {
        exps: Exps([1, 0, 0]),
        name: "a mass",
        unit: "kg",
        examples: &["kg", "g"],
    },
    DimName {
        exps: Exps([1, 2, 0]),
        name: "a rotational inertia",
        unit: "kg*m^2",
        examples: &["kg*m^2"],
    },
    DimName {
        exps: Exps([1, 2, -2]),
        name: "a rotational stiffness",
        unit: "N*m",
        examples: &["kN*m", "N*m"],
    },
    DimName {
        exps: Exps([1, 2, -1]),
        name: "a rotational damping",
        unit: "N*m*s",
        examples: &["N*m*s"],
    },
    DimName {
        exps: Exps([0, 1, 0]),
        name: "a length",
        unit: "m",
        examples: &["mm", "m"],
    },
    DimName {
        exps: Exps([0, 0, 1]),
        name: "a time",
        unit: "s",
        examples: &["ms", "s"],
    },
    DimName {
        exps: Exps([0, 0, -1]),
        name: "a frequency",
        unit: "Hz",
        examples: &["Hz", "kHz"],
    },
    DimName {
        exps: Exps([1, 1, -2]),
        name: "a force",
        unit: "N",
        examples: &["kN", "N"],
    },
    DimName {
        exps: Exps([0, 1, -1]),
        name: "a speed",
        unit: "m/s",
        examples: &["m/s"],
    },
    DimName {
        exps: Exps([0, 1, -2]),
        name: "an acceleration",
        unit: "m/s^2",
        examples: &["m/s^2"],
    },
    DimName {
        exps: Exps([1, -1, -2]),
        name: "a pressure",
        unit: "Pa",
        examples: &["kPa", "Pa"],
    },
];

impl fmt::Display for Exps {
    /// Writes the dimension in the units people use for it: `N/m`, `N*s/m`, `kg*m^2`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const NAMED: &[([i8; 3], &str)] = &[
            ([0, 0, 0], "1 (dimensionless)"),
            ([1, 0, 0], "kg"),
            ([0, 1, 0], "m"),
            ([0, 0, 1], "s"),
            ([0, 0, -1], "Hz (1/s)"),
            ([1, 0, -2], "N/m"),
            ([1, 0, -1], "N*s/m"),
            ([1, 1, -2], "N"),
            ([1, 2, -2], "N*m (J)"),
            ([1, 2, -1], "N*m*s"),
            ([1, 2, 0], "kg*m^2"),
            ([0, 1, -1], "m/s"),
            ([0, 1, -2], "m/s^2"),
        ];
        if let Some((_, name)) = NAMED.iter().find(|(e, _)| *e == self.0) {
            return f.write_str(name);
        }
        let mut parts = Vec::new();
        for (e, base) in self.0.iter().zip(["kg", "m", "s"]) {
            match e {
                0 => {}
                1 => parts.push(base.to_string()),
                e => parts.push(format!("{base}^{e}")),
            }
        }
        f.write_str(&parts.join("*"))
    }
}

/// The SI unit of a dimension written so that the language reads it back (`kg*s^-2`
/// for a stiffness, empty for a dimensionless value): for a caller that has an SI value
/// and must hand it back as an expression (`format!("{v:e} {}", si_unit(e))`).
pub fn si_unit(e: Exps) -> String {
    let mut parts = Vec::new();
    for (p, base) in e.0.iter().zip(["kg", "m", "s"]) {
        match p {
            0 => {}
            1 => parts.push(base.to_string()),
            p => parts.push(format!("{base}^{p}")),
        }
    }
    parts.join("*")
}

/// The dimension of a value: known exponents, or free (a bare number).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Dim {
    Free,
    Known(Exps),
}

impl Dim {
    pub const NONE: Dim = Dim::Known(Exps::NONE);

    /// Exponents, with a free dimension taken as dimensionless (as in a product).
    pub fn exps(self) -> Exps {
        match self {
            Dim::Free => Exps::NONE,
            Dim::Known(e) => e,
        }
    }

    /// Whether a value of this dimension may stand where `required` is needed.
    pub fn fits(self, required: Exps) -> bool {
        match self {
            Dim::Free => true,
            Dim::Known(e) => e == required,
        }
    }

    /// The dimension of a product; a free factor counts as a pure number. `None`: an
    /// exponent is out of range.
    pub fn times(self, o: Dim) -> Option<Dim> {
        match (self, o) {
            (Dim::Free, Dim::Free) => Some(Dim::Free),
            (a, b) => a.exps().times(b.exps()).map(Dim::Known),
        }
    }

    /// The dimension of a quotient; a free operand counts as a pure number.
    pub fn over(self, o: Dim) -> Option<Dim> {
        match (self, o) {
            (Dim::Free, Dim::Free) => Some(Dim::Free),
            (a, b) => a.exps().over(b.exps()).map(Dim::Known),
        }
    }

    /// The common dimension of a sum, or `None` if the terms disagree.
    pub fn unify(self, o: Dim) -> Option<Dim> {
        match (self, o) {
            (Dim::Free, d) | (d, Dim::Free) => Some(d),
            (Dim::Known(a), Dim::Known(b)) => (a == b).then_some(Dim::Known(a)),
        }
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Dim::Free => f.write_str("a bare number"),
            Dim::Known(e) => e.fmt(f),
        }
    }
}

/// A unit name's SI scale and dimension, or `None` if the name is not a unit.
pub fn lookup_unit(name: &str) -> Option<(f64, Exps)> {
    let m = Exps::MASS;
    let l = Exps::LENGTH;
    let t = Exps::TIME;
    let force = Exps([1, 1, -2]);
    let energy = Exps::ENERGY;
    let pressure = Exps([1, -1, -2]);
    let freq = Exps::FREQUENCY;
    let none = Exps::NONE;
    Some(match name {
        "kg" => (1.0, m),
        "g" => (1e-3, m),
        "mg" => (1e-6, m),
        "t" => (1e3, m),
        "m" => (1.0, l),
        "km" => (1e3, l),
        "cm" => (1e-2, l),
        "mm" => (1e-3, l),
        "um" => (1e-6, l),
        "s" => (1.0, t),
        "ms" => (1e-3, t),
        "us" => (1e-6, t),
        "min" => (60.0, t),
        "h" => (3600.0, t),
        "N" => (1.0, force),
        "mN" => (1e-3, force),
        "kN" => (1e3, force),
        "MN" => (1e6, force),
        "J" => (1.0, energy),
        "kJ" => (1e3, energy),
        "W" => (1.0, Exps([1, 2, -3])),
        "kW" => (1e3, Exps([1, 2, -3])),
        "Pa" => (1.0, pressure),
        "kPa" => (1e3, pressure),
        "MPa" => (1e6, pressure),
        "GPa" => (1e9, pressure),
        "Hz" => (1.0, freq),
        "kHz" => (1e3, freq),
        "MHz" => (1e6, freq),
        "mHz" => (1e-3, freq),
        "rpm" => (1.0 / 60.0, freq),
        "rad" => (1.0, none),
        "deg" => (std::f64::consts::PI / 180.0, none),
        _ => return None,
    })
}

/// Every unit name, for suggestions.
pub const UNIT_NAMES: &[&str] = &[
    "kg", "g", "mg", "t", "m", "km", "cm", "mm", "um", "s", "ms", "us", "min", "h", "N", "mN",
    "kN", "MN", "J", "kJ", "W", "kW", "Pa", "kPa", "MPa", "GPa", "Hz", "kHz", "MHz", "mHz", "rpm",
    "rad", "deg",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_unit_resolves() {
        for name in UNIT_NAMES {
            assert!(lookup_unit(name).is_some(), "{name}");
        }
    }

    #[test]
    fn stiffness_and_damping_print_as_engineers_write_them() {
        assert_eq!(Exps([1, 0, -2]).to_string(), "N/m");
        assert_eq!(Exps([1, 0, -1]).to_string(), "N*s/m");
        assert_eq!(Exps([2, 1, 0]).to_string(), "kg^2*m");
    }

    #[test]
    fn free_dimension_acts_as_pure_number_in_products() {
        let kn_per_m = Dim::Known(Exps([1, 0, -2]));
        assert_eq!(Dim::Free.times(kn_per_m), Some(kn_per_m));
        assert_eq!(Dim::Free.times(Dim::Free), Some(Dim::Free));
        assert_eq!(Dim::Free.unify(kn_per_m), Some(kn_per_m));
        assert_eq!(Dim::NONE.unify(kn_per_m), None);
        assert!(Dim::Free.fits(Exps::MASS));
    }
}

#[cfg(test)]
mod range_tests {
    use super::*;

    #[test]
    fn exponent_arithmetic_is_checked() {
        assert_eq!(Exps::MASS.pow(12), Some(Exps([12, 0, 0])));
        assert_eq!(Exps::MASS.pow(12).unwrap().times(Exps([120, 0, 0])), None);
        assert_eq!(Exps::LENGTH.pow(8_916_100_448_256), None);
        assert_eq!(Exps::LENGTH.pow(i64::MIN), None);
        assert_eq!(Exps([-128, 0, 0]).pow(-1), None);
        assert_eq!(Exps::NONE.over(Exps([-128, 0, 0])), None);
    }

    #[test]
    fn every_named_dimension_is_named_once() {
        for (i, a) in DIM_NAMES.iter().enumerate() {
            assert!(
                DIM_NAMES[i + 1..].iter().all(|b| b.exps != a.exps),
                "{}",
                a.name
            );
            assert_eq!(a.exps.quantity_name().map(|n| n.name), Some(a.name));
        }
        assert_eq!(lookup_unit("mHz"), Some((1e-3, Exps::FREQUENCY)));
        assert_eq!(si_unit(Exps([1, 0, -2])), "kg*s^-2");
        assert_eq!(si_unit(Exps::NONE), "");
    }
}

/// The radians in a unit: 1 for `rad` and `deg`, 0 for every other. Carried by
/// arithmetic (see [`crate::Quantity::angle`]) and ignored by dimension checks.
pub fn angle_power(name: &str) -> i64 {
    match name {
        "rad" | "deg" => 1,
        _ => 0,
    }
}
