//! Values of expressions: dimensioned scalars and linear forms over coordinates.

use crate::form::LinearForm;
use crate::units::Dim;

/// A number with its dimension, in SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantity {
    pub value: f64,
    pub dim: Dim,
}

/// A linear form with the dimension of its terms (`Dim::Free` for `ground`, which has
/// no terms).
#[derive(Debug, Clone, PartialEq)]
pub struct Form {
    pub form: LinearForm,
    pub dim: Dim,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Scalar(Quantity),
    Form(Form),
}

impl Value {
    pub fn describe(&self) -> &'static str {
        match self {
            Value::Scalar(_) => "a number",
            Value::Form(_) => "a form of coordinates",
        }
    }
}
