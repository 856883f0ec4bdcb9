//! The abstract syntax tree of a `.qcar` file. Every node keeps the byte span it was
//! parsed from (exactly its tokens: no trailing space or comment), so later phases can
//! point back at the text.
//!
//! The tree is compact, because a generated flat file has a million statements: a name is
//! a [`Name`] (inline up to 24 bytes, no allocation), a one-segment path keeps its segment
//! inline, a unit sits behind one box (most numbers have none) and a call's arguments in
//! a boxed slice.

use crate::span::{Span, Spanned};

/// The text of a name: a string that stores up to 24 bytes inline. Derefs to `&str`.
pub type Name = compact_str::CompactString;

/// A parsed file: its statements in source order.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceFile {
    pub stmts: Vec<Stmt>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    pub text: Name,
    pub span: Span,
}

impl Ident {
    pub fn new(text: impl Into<Name>, span: Span) -> Ident {
        Ident {
            text: text.into(),
            span,
        }
    }

    pub fn as_str(&self) -> &str {
        &self.text
    }
}

/// A declared name, optionally indexed (`m[i]`). Derefs to its identifier; after
/// elaboration (which evaluates the index into the text, `m[3]`) `index` is `None`.
#[derive(Clone, Debug, PartialEq)]
pub struct DeclName {
    pub ident: Ident,
    pub index: Option<Box<Expr>>,
}

impl std::ops::Deref for DeclName {
    type Target = Ident;
    fn deref(&self) -> &Ident {
        &self.ident
    }
}

impl From<Ident> for DeclName {
    fn from(ident: Ident) -> Self {
        DeclName { ident, index: None }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    pub kind: StmtKind,
    pub span: Span,
}

impl Stmt {
    /// An element statement kept without its terminals and arguments by
    /// [`crate::parse_stubbed`] (the grammar gives every element at least one terminal):
    /// [`crate::reparse_statement`] gives it back whole.
    pub fn is_stub(&self) -> bool {
        matches!(&self.kind, StmtKind::Element { terminals, .. } if terminals.is_empty())
    }

    /// Drops the terminals and arguments of an element statement whose name has no index.
    pub(crate) fn stub(&mut self) {
        if let StmtKind::Element {
            name,
            terminals,
            args,
            ..
        } = &mut self.kind
            && name.index.is_none()
        {
            *terminals = Vec::new();
            *args = Vec::new();
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    /// `model NAME ["description"]`
    Model {
        name: Ident,
        description: Option<Spanned<String>>,
    },
    /// `param NAME = EXPR`
    Param { name: Ident, value: Expr },
    /// `let NAME = EXPR`
    Let { name: Ident, value: Expr },
    /// `input NAME`, or `input NAME = delay(SOURCE, TIME)` (a delayed copy of another input)
    Input { name: DeclName, value: Option<Expr> },
    /// `force NAME at FORM`
    Force { name: DeclName, at: Expr },
    /// `node NAME`
    Node { name: DeclName },
    /// `mass NAME = EXPR [at FORM]`
    Mass {
        name: DeclName,
        value: Expr,
        /// Boxed: rare, and a statement is as large as its largest form.
        at: Option<Box<Expr>>,
    },
    /// `point NAME = FORM`
    Point { name: DeclName, form: Expr },
    /// `spring|damper|inerter|lever NAME (FORM[, FORM]) key = EXPR, ...`
    Element {
        kind: Spanned<ElementKind>,
        name: DeclName,
        terminals: Vec<Expr>,
        args: Vec<Arg>,
    },
    /// `output NAME = FORM | vel(FORM) | acc(FORM) | force(ELEMENT)`
    Output { name: DeclName, value: Expr },
    /// `sweep FROM .. TO, N points[, log|lin]`
    /// (Its expressions are boxed: one sweep a file, and a statement is as large as its
    /// largest form.)
    Sweep {
        from: Box<Expr>,
        to: Box<Expr>,
        points: Box<Expr>,
        spacing: Option<Spanned<Spacing>>,
    },
    /// `case NAME { PARAM = EXPR, ... }`
    Case { name: Ident, overrides: Vec<Arg> },
    /// `import "PATH"`: a library of components, the path relative to this file.
    Import { path: Spanned<String> },
    /// `component NAME (PARAM [= DEFAULT], ...) (PORT, ...) { STMTS }`
    Component {
        name: Ident,
        params: Vec<ComponentParam>,
        ports: Vec<Ident>,
        body: Vec<Stmt>,
    },
    /// `use COMPONENT INSTANCE (PARAM = EXPR, ...) (FORM, ...)`
    Use {
        component: Ident,
        name: DeclName,
        args: Vec<Arg>,
        ports: Vec<Expr>,
    },
    /// `for VAR in FROM .. TO { STMTS }`: inclusive; empty when TO < FROM.
    For {
        var: Ident,
        from: Box<Expr>,
        to: Box<Expr>,
        body: Vec<Stmt>,
    },
}

/// A component's parameter and its default.
#[derive(Clone, Debug, PartialEq)]
pub struct ComponentParam {
    pub name: Ident,
    pub default: Option<Expr>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ElementKind {
    Spring,
    Damper,
    Inerter,
    Lever,
}

impl ElementKind {
    pub fn keyword(self) -> &'static str {
        match self {
            ElementKind::Spring => "spring",
            ElementKind::Damper => "damper",
            ElementKind::Inerter => "inerter",
            ElementKind::Lever => "lever",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Spacing {
    Log,
    Lin,
}

/// `name = value`, in element arguments and case bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct Arg {
    pub name: Ident,
    pub value: Expr,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A numeric literal with an optional unit: `454 kg`, `2.2 kN*s/m`, `0.1`.
    Number {
        value: f64,
        unit: Option<Box<Spanned<Unit>>>,
    },
    /// A reference to a name: `body`, `car.z`, `tire.m[1]`.
    Path(Path),
    /// `f(args)`: functions (`sqrt`, ...) and output wrappers (`vel`, `acc`, `force`).
    Call {
        func: Ident,
        args: Box<[Expr]>,
    },
    Unary {
        op: UnaryOp,
        operand: Box<Expr>,
    },
    Binary {
        op: BinaryOp,
        lhs: Box<Expr>,
        rhs: Box<Expr>,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnaryOp {
    Neg,
    Plus,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinaryOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinaryOp {
    pub fn symbol(self) -> &'static str {
        match self {
            BinaryOp::Add => "+",
            BinaryOp::Sub => "-",
            BinaryOp::Mul => "*",
            BinaryOp::Div => "/",
            BinaryOp::Pow => "^",
        }
    }
}

/// A dotted, optionally indexed name: `a`, `car.z`, `tire.m[1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// One segment is stored inline (most paths are one name).
    pub segments: smallvec::SmallVec<[Segment; 1]>,
}

impl Path {
    /// The name as written, without indices evaluated (`tire.m[..]` prints as `tire.m[..]`).
    pub fn simple_name(&self) -> Option<&Ident> {
        match self.segments.as_slice() {
            [only] if only.index.is_none() => Some(&only.name),
            _ => None,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub name: Ident,
    pub index: Option<Box<Expr>>,
}

/// A unit as written: a product of named factors with integer powers.
/// `kN*s/m` is `[(kN, 1), (s, 1), (m, -1)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub factors: Vec<UnitFactor>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct UnitFactor {
    pub name: Ident,
    pub power: i32,
}
