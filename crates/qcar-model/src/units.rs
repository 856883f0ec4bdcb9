//! Physical dimensions and the unit table.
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

    pub fn scale(self, n: i8) -> Exps {
        Exps([self.0[0] * n, self.0[1] * n, self.0[2] * n])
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
}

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

impl std::ops::Add for Exps {
    type Output = Exps;
    /// The dimension of a product.
    fn add(self, o: Exps) -> Exps {
        Exps([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl std::ops::Sub for Exps {
    type Output = Exps;
    /// The dimension of a quotient.
    fn sub(self, o: Exps) -> Exps {
        Exps([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

impl std::ops::Mul for Dim {
    type Output = Dim;
    /// The dimension of a product; a free factor counts as a pure number.
    #[allow(clippy::suspicious_arithmetic_impl)] // exponents add when values multiply
    fn mul(self, o: Dim) -> Dim {
        match (self, o) {
            (Dim::Free, Dim::Free) => Dim::Free,
            (a, b) => Dim::Known(a.exps() + b.exps()),
        }
    }
}

impl std::ops::Div for Dim {
    type Output = Dim;
    /// The dimension of a quotient; a free operand counts as a pure number.
    #[allow(clippy::suspicious_arithmetic_impl)] // exponents subtract when values divide
    fn div(self, o: Dim) -> Dim {
        match (self, o) {
            (Dim::Free, Dim::Free) => Dim::Free,
            (a, b) => Dim::Known(a.exps() - b.exps()),
        }
    }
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
        "rpm" => (1.0 / 60.0, freq),
        "rad" => (1.0, none),
        "deg" => (std::f64::consts::PI / 180.0, none),
        _ => return None,
    })
}

/// Every unit name, for suggestions.
pub const UNIT_NAMES: &[&str] = &[
    "kg", "g", "mg", "t", "m", "km", "cm", "mm", "um", "s", "ms", "us", "min", "h", "N", "mN",
    "kN", "MN", "J", "kJ", "W", "kW", "Pa", "kPa", "MPa", "GPa", "Hz", "kHz", "MHz", "rpm", "rad",
    "deg",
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
        assert_eq!(Dim::Free * kn_per_m, kn_per_m);
        assert_eq!(Dim::Free * Dim::Free, Dim::Free);
        assert_eq!(Dim::Free.unify(kn_per_m), Some(kn_per_m));
        assert_eq!(Dim::NONE.unify(kn_per_m), None);
        assert!(Dim::Free.fits(Exps::MASS));
    }
}
