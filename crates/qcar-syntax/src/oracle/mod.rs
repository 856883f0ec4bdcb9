//! The pest grammar (`qcar.pest`) and its lowering to the AST: the parser the language
//! was first defined with, kept only as a test oracle. The hand-written parser must give
//! exactly this tree (spans trimmed of trailing trivia, see `parser/tests.rs`) on every
//! text pest accepts, and must report an error on every text pest rejects.

use crate::ast::*;
use crate::diagnostic::Diagnostic;
use crate::span::{FileId, Span, Spanned};
use pest::Parser as _;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::OnceLock;

#[derive(pest_derive::Parser)]
#[grammar = "oracle/qcar.pest"]
struct QcarParser;

/// The statements as pest parses and lowers them, or `None` on a syntax error.
pub(crate) fn parse_with_pest(source: &str, file: FileId) -> Option<Vec<Stmt>> {
    let mut pairs = QcarParser::parse(Rule::file, source).ok()?;
    let lower = Lower { file, offset: 0 };
    pairs
        .next()?
        .into_inner()
        .filter(|p| p.as_rule() != Rule::EOI)
        .map(|p| lower.stmt(p).ok())
        .collect()
}

struct Lower {
    file: FileId,
    /// Where the parsed text starts in the file (a part of a large file).
    offset: usize,
}

type Result<T, E = Diagnostic> = std::result::Result<T, E>;

fn pratt() -> &'static PrattParser<Rule> {
    static PRATT: OnceLock<PrattParser<Rule>> = OnceLock::new();
    PRATT.get_or_init(|| {
        PrattParser::new()
            .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
            .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
            .op(Op::prefix(Rule::neg) | Op::prefix(Rule::pos))
            .op(Op::infix(Rule::pow, Assoc::Right))
    })
}

impl Lower {
    fn span(&self, pair: &Pair<'_, Rule>) -> Span {
        let s = pair.as_span();
        Span::new(self.file, self.offset + s.start(), self.offset + s.end())
    }

    fn ident(&self, pair: Pair<'_, Rule>) -> Ident {
        debug_assert_eq!(pair.as_rule(), Rule::ident);
        Ident::new(pair.as_str(), self.span(&pair))
    }

    fn stmt(&self, pair: Pair<'_, Rule>) -> Result<Stmt> {
        let span = self.span(&pair);
        let rule = pair.as_rule();
        // Keyword pairs are kept in the tree; skip them.
        let mut inner = pair.into_inner().filter(|p| {
            !matches!(
                p.as_rule(),
                Rule::kw_model
                    | Rule::kw_param
                    | Rule::kw_let
                    | Rule::kw_input
                    | Rule::kw_force
                    | Rule::kw_node
                    | Rule::kw_mass
                    | Rule::kw_point
                    | Rule::kw_output
                    | Rule::kw_sweep
                    | Rule::kw_case
                    | Rule::kw_at
                    | Rule::kw_points
                    | Rule::kw_import
                    | Rule::kw_component
                    | Rule::kw_use
                    | Rule::kw_for
                    | Rule::kw_in
            )
        });
        let mut next = || inner.next().expect("grammar guarantees this child");
        let kind = match rule {
            Rule::model_stmt => {
                let name = self.ident(next());
                let description = inner.next().map(|s| {
                    let span = self.span(&s);
                    let body = s.into_inner().next().map_or("", |b| b.as_str());
                    Spanned::new(body.to_string(), span)
                });
                StmtKind::Model { name, description }
            }
            Rule::param_stmt => StmtKind::Param {
                name: self.ident(next()),
                value: self.expr(next())?,
            },
            Rule::let_stmt => StmtKind::Let {
                name: self.ident(next()),
                value: self.expr(next())?,
            },
            Rule::input_stmt => StmtKind::Input {
                name: self.decl_name(next())?,
                value: inner.next().map(|p| self.expr(p)).transpose()?,
            },
            Rule::force_stmt => StmtKind::Force {
                name: self.decl_name(next())?,
                at: self.expr(next())?,
            },
            Rule::node_stmt => StmtKind::Node {
                name: self.decl_name(next())?,
            },
            Rule::mass_stmt => {
                let name = self.decl_name(next())?;
                let value = self.expr(next())?;
                let at = inner.next().map(|p| self.expr(p)).transpose()?;
                StmtKind::Mass {
                    name,
                    value,
                    at: at.map(Box::new),
                }
            }
            Rule::point_stmt => StmtKind::Point {
                name: self.decl_name(next())?,
                form: self.expr(next())?,
            },
            Rule::element_stmt => {
                let kind_pair = next();
                let kind_span = self.span(&kind_pair);
                let kind = match kind_pair.into_inner().next().map(|p| p.as_rule()) {
                    Some(Rule::spring) => ElementKind::Spring,
                    Some(Rule::damper) => ElementKind::Damper,
                    Some(Rule::inerter) => ElementKind::Inerter,
                    _ => ElementKind::Lever,
                };
                let name = self.decl_name(next())?;
                let terminals = next()
                    .into_inner()
                    .map(|p| self.expr(p))
                    .collect::<Result<_>>()?;
                let args = match inner.next() {
                    Some(args) => args
                        .into_inner()
                        .map(|a| self.arg(a))
                        .collect::<Result<_>>()?,
                    None => Vec::new(),
                };
                StmtKind::Element {
                    kind: Spanned::new(kind, kind_span),
                    name,
                    terminals,
                    args,
                }
            }
            Rule::output_stmt => StmtKind::Output {
                name: self.decl_name(next())?,
                value: self.expr(next())?,
            },
            Rule::sweep_stmt => {
                let from = self.expr(next())?;
                let to = self.expr(next())?;
                let points = self.expr(next())?;
                let spacing = inner.next().map(|s| {
                    let span = self.span(&s);
                    let spacing = match s.into_inner().next().map(|p| p.as_rule()) {
                        Some(Rule::lin) => Spacing::Lin,
                        _ => Spacing::Log,
                    };
                    Spanned::new(spacing, span)
                });
                StmtKind::Sweep {
                    from: Box::new(from),
                    to: Box::new(to),
                    points: Box::new(points),
                    spacing,
                }
            }
            Rule::case_stmt => {
                let name = self.ident(next());
                let overrides = inner.map(|a| self.arg(a)).collect::<Result<_>>()?;
                StmtKind::Case { name, overrides }
            }
            Rule::import_stmt => {
                let s = next();
                let span = self.span(&s);
                let body = s.into_inner().next().map_or("", |b| b.as_str());
                StmtKind::Import {
                    path: Spanned::new(body.to_string(), span),
                }
            }
            Rule::component_stmt => {
                let name = self.ident(next());
                let params = next()
                    .into_inner()
                    .map(|p| {
                        let mut inner = p.into_inner();
                        let name = self.ident(inner.next().unwrap());
                        let default = inner.next().map(|e| self.expr(e)).transpose()?;
                        Ok(ComponentParam { name, default })
                    })
                    .collect::<Result<_>>()?;
                let ports = next().into_inner().map(|p| self.ident(p)).collect();
                let body = self.block(next())?;
                StmtKind::Component {
                    name,
                    params,
                    ports,
                    body,
                }
            }
            Rule::use_stmt => {
                let component = self.ident(next());
                let name = self.decl_name(next())?;
                let args = next()
                    .into_inner()
                    .map(|a| self.arg(a))
                    .collect::<Result<_>>()?;
                let ports = next()
                    .into_inner()
                    .map(|e| self.expr(e))
                    .collect::<Result<_>>()?;
                StmtKind::Use {
                    component,
                    name,
                    args,
                    ports,
                }
            }
            Rule::for_stmt => {
                let var = self.ident(next());
                let from = self.expr(next())?;
                let to = self.expr(next())?;
                let body = self.block(next())?;
                StmtKind::For {
                    var,
                    from: Box::new(from),
                    to: Box::new(to),
                    body,
                }
            }
            other => unreachable!("not a statement rule: {other:?}"),
        };
        Ok(Stmt { kind, span })
    }

    fn block(&self, pair: Pair<'_, Rule>) -> Result<Vec<Stmt>> {
        pair.into_inner().map(|p| self.stmt(p)).collect()
    }

    fn decl_name(&self, pair: Pair<'_, Rule>) -> Result<DeclName> {
        let mut inner = pair.into_inner();
        let ident = self.ident(inner.next().unwrap());
        let index = inner.next().map(|e| self.expr(e)).transpose()?;
        Ok(DeclName {
            ident,
            index: index.map(Box::new),
        })
    }

    fn arg(&self, pair: Pair<'_, Rule>) -> Result<Arg> {
        let mut inner = pair.into_inner();
        let name = self.ident(inner.next().unwrap());
        let value = self.expr(inner.next().unwrap())?;
        Ok(Arg { name, value })
    }

    fn expr(&self, pair: Pair<'_, Rule>) -> Result<Expr> {
        debug_assert_eq!(pair.as_rule(), Rule::expr);
        pratt()
            .map_primary(|p| self.primary(p))
            .map_prefix(|op, operand| {
                let operand = operand?;
                let span = self.span(&op).to(operand.span);
                let op = match op.as_rule() {
                    Rule::neg => UnaryOp::Neg,
                    _ => UnaryOp::Plus,
                };
                Ok(Expr {
                    kind: ExprKind::Unary {
                        op,
                        operand: Box::new(operand),
                    },
                    span,
                })
            })
            .map_infix(|lhs, op, rhs| {
                let (lhs, rhs) = (lhs?, rhs?);
                let op = match op.as_rule() {
                    Rule::add => BinaryOp::Add,
                    Rule::sub => BinaryOp::Sub,
                    Rule::mul => BinaryOp::Mul,
                    Rule::div => BinaryOp::Div,
                    _ => BinaryOp::Pow,
                };
                Ok(Expr {
                    span: lhs.span.to(rhs.span),
                    kind: ExprKind::Binary {
                        op,
                        lhs: Box::new(lhs),
                        rhs: Box::new(rhs),
                    },
                })
            })
            .parse(pair.into_inner())
    }

    fn primary(&self, pair: Pair<'_, Rule>) -> Result<Expr> {
        let span = self.span(&pair);
        let kind = match pair.as_rule() {
            Rule::expr => {
                // A parenthesised expression: keep the span of the parentheses' content.
                return self.expr(pair);
            }
            Rule::quantity => {
                let mut inner = pair.into_inner();
                let number = inner.next().unwrap();
                let value: f64 = number
                    .as_str()
                    .parse()
                    .map_err(|_| Diagnostic::error(self.span(&number), "malformed number"))?;
                let unit = inner.next().map(|u| Box::new(self.unit(u)));
                ExprKind::Number { value, unit }
            }
            Rule::call => {
                let mut inner = pair.into_inner();
                let func = self.ident(inner.next().unwrap());
                let args = inner.map(|a| self.expr(a)).collect::<Result<_>>()?;
                ExprKind::Call { func, args }
            }
            Rule::path => {
                let segments = pair
                    .into_inner()
                    .map(|seg| {
                        let mut inner = seg.into_inner();
                        let name = self.ident(inner.next().unwrap());
                        let index = inner.next().map(|e| self.expr(e)).transpose()?;
                        Ok(Segment {
                            name,
                            index: index.map(Box::new),
                        })
                    })
                    .collect::<Result<_>>()?;
                ExprKind::Path(Path { segments })
            }
            other => unreachable!("not a primary rule: {other:?}"),
        };
        Ok(Expr { kind, span })
    }

    fn unit(&self, pair: Pair<'_, Rule>) -> Spanned<Unit> {
        let span = self.span(&pair);
        let mut factors = Vec::new();
        let mut sign: i32 = 1;
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::unit_op => sign = if p.as_str() == "/" { -1 } else { 1 },
                Rule::unit_factor => {
                    let mut inner = p.into_inner();
                    let name = self.ident(inner.next().unwrap());
                    let power: i32 = inner
                        .next()
                        .and_then(|pw| pw.as_str().parse().ok())
                        .unwrap_or(1);
                    factors.push(UnitFactor {
                        name,
                        power: sign.wrapping_mul(power),
                    });
                }
                _ => {}
            }
        }
        Spanned::new(Unit { factors }, span)
    }
}
