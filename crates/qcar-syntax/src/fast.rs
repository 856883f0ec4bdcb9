//! A hand-written fast path for parsing a whole `.qcar` file, tried before pest.
//!
//! pest (the grammar in `qcar.pest`, lowered to the AST in `parser.rs`) is the reference:
//! it defines the language and explains every syntax error. It costs a few microseconds
//! per statement, though, which is most of the time a 100 000-statement model takes to
//! load. This module is a byte scanner with a recursive-descent parser and a Pratt loop
//! that handle the common, valid files in a fraction of that, allocating only the AST.
//!
//! The invariant: whenever [`parse_fast`] returns `Some(stmts)`, pest parses the same text
//! without error and lowers it to exactly these statements (`==`, every byte span
//! included). Whenever this parser meets anything it is not sure about, a construct it
//! does not implement, a character it does not expect or a place where the PEG grammar
//! would backtrack in a way not replicated here, it returns `None`, and `parser::parse`
//! falls through to pest, which parses the file (or reports its errors) as always.
//! Returning `None` is always safe; returning a different tree would be a bug.
//!
//! Replicating pest exactly means replicating where its spans end. A non-atomic rule
//! skips whitespace and comments between its elements, and when its last element is an
//! optional or a repetition that matches nothing, the skip before that element stays in
//! the rule's span: `let a = 1  # c` gives the number the span `1  # c`, a path `n `
//! keeps its trailing space, `model m  ` ends after the spaces. The `*_end` comments
//! below say, rule by rule, where pest's span ends.
//!
//! The tests at the bottom compare this parser with pest on every model, example and test
//! fixture in the workspace, on a table of tricky snippets and on thousands of randomly
//! generated statements and token soups.

use crate::ast::*;
use crate::span::{FileId, Span, Spanned};

/// The file's statements, or `None` to let pest parse it (see the module comment).
pub(crate) fn parse_fast(source: &str, file: FileId) -> Option<Vec<Stmt>> {
    parse_fast_range(source, file, 0, source.len())
}

/// The statements of `source[start..end]` parsed as a file of its own, with spans in the
/// whole `source`; for a large file parsed in parts, cut between statements.
pub(crate) fn parse_fast_range(
    source: &str,
    file: FileId,
    start: usize,
    end: usize,
) -> Option<Vec<Stmt>> {
    // Spans are u32 byte offsets; leave anything near that size to pest.
    if source.len() >= u32::MAX as usize || !source.is_char_boundary(end) || start > end {
        return None;
    }
    let mut p = Parser {
        src: &source[..end],
        b: &source.as_bytes()[..end],
        pos: start,
        file,
        depth: 0,
        infixes: 0,
        refused: false,
    };
    let stmts = p.statements(None)?;
    (!p.refused).then_some(stmts)
}

/// Deeper recursion (nested parentheses, chains of `^` or signs) than this is left to
/// pest, so that the fast path can never overflow a small thread stack. Real models stay
/// far below it.
const MAX_DEPTH: u32 = 128;

struct Parser<'s> {
    src: &'s str,
    b: &'s [u8],
    /// The current byte offset: the end of the last rule parsed, as pest sees it.
    pos: usize,
    file: FileId,
    depth: u32,
    /// Infix operators consumed by the innermost `expr` rule being parsed (its span ends
    /// after trailing whitespace only when it has none).
    infixes: u32,
    /// Set where pest's lowering would misbehave on text the grammar accepts: the whole
    /// file is then left to pest.
    refused: bool,
}

fn is_ident_start(b: u8) -> bool {
    b.is_ascii_alphabetic() || b == b'_'
}

fn is_ident_char(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// Words that a number's unit may not be (`reserved` in the grammar).
fn is_reserved(word: &[u8]) -> bool {
    matches!(
        word,
        b"at" | b"points" | b"log" | b"lin" | b"in" | b"loss" | b"ratio" | b"mass"
    )
}

impl<'s> Parser<'s> {
    fn at(&self, i: usize) -> u8 {
        self.b.get(i).copied().unwrap_or(0)
    }

    fn span(&self, start: usize, end: usize) -> Span {
        Span::new(self.file, start, end)
    }

    /// pest's implicit skip from `i`: `(WHITESPACE | COMMENT)*`, where WHITESPACE is a
    /// space, a tab or `\` before a line break, and COMMENT is `#` up to the line break.
    fn skip_from(&self, mut i: usize) -> usize {
        loop {
            match self.at(i) {
                b' ' | b'\t' => i += 1,
                b'\\' => match (self.at(i + 1), self.at(i + 2)) {
                    (b'\n', _) => i += 2,
                    (b'\r', b'\n') => i += 3,
                    (b'\r', _) => i += 2,
                    _ => return i,
                },
                b'#' => {
                    while i < self.b.len() && !matches!(self.b[i], b'\n' | b'\r') {
                        i += 1;
                    }
                }
                _ => return i,
            }
        }
    }

    fn skip(&mut self) {
        self.pos = self.skip_from(self.pos);
    }

    /// Consumes the byte `c` at the current position.
    fn expect(&mut self, c: u8) -> Option<()> {
        (self.at(self.pos) == c).then(|| self.pos += 1)
    }

    /// The end of the identifier starting at `i`, if one does.
    fn ident_end(&self, i: usize) -> Option<usize> {
        if !is_ident_start(self.at(i)) {
            return None;
        }
        let mut j = i + 1;
        while is_ident_char(self.at(j)) {
            j += 1;
        }
        Some(j)
    }

    /// Whether the keyword `kw` (followed by no identifier character) starts at `i`.
    fn keyword_at(&self, i: usize, kw: &[u8]) -> bool {
        self.b[i.min(self.b.len())..].starts_with(kw) && !is_ident_char(self.at(i + kw.len()))
    }

    /// Consumes the keyword `kw` at the current position.
    fn keyword(&mut self, kw: &[u8]) -> Option<Span> {
        let start = self.pos;
        self.keyword_at(start, kw).then(|| {
            self.pos += kw.len();
            self.span(start, self.pos)
        })
    }

    /// `ident`: exact span.
    fn ident(&mut self) -> Option<Ident> {
        let start = self.pos;
        let end = self.ident_end(start)?;
        self.pos = end;
        Some(Ident {
            text: self.src[start..end].to_string(),
            span: self.span(start, end),
        })
    }

    /// The end of the statement separator (`sep`: a line break or `;`) at `i`, if any.
    fn sep_end(&self, i: usize) -> Option<usize> {
        match self.at(i) {
            b'\n' | b';' => Some(i + 1),
            b'\r' if self.at(i + 1) == b'\n' => Some(i + 2),
            b'\r' => Some(i + 1),
            _ => None,
        }
    }

    fn enter(&mut self) -> Option<()> {
        self.depth += 1;
        (self.depth <= MAX_DEPTH).then_some(())
    }

    fn leave(&mut self) {
        self.depth -= 1;
    }

    // ---- statements ---------------------------------------------------------------------

    /// `sep* ~ (stmt ~ (sep+ ~ stmt)*)? ~ sep*`, then end of input (`closing` is `None`,
    /// the file) or `}` (a block).
    fn statements(&mut self, closing: Option<u8>) -> Option<Vec<Stmt>> {
        let mut stmts = Vec::new();
        self.skip();
        loop {
            let mut separated = false;
            while let Some(end) = self.sep_end(self.pos) {
                self.pos = end;
                self.skip();
                separated = true;
            }
            match (closing, self.at(self.pos)) {
                (None, _) if self.pos == self.b.len() => return Some(stmts),
                (Some(_), _) if self.pos == self.b.len() => return None,
                (Some(c), b) if b == c => {
                    self.pos += 1;
                    return Some(stmts);
                }
                _ => {}
            }
            if !stmts.is_empty() && !separated {
                return None;
            }
            stmts.push(self.stmt()?);
            self.skip();
        }
    }

    fn stmt(&mut self) -> Option<Stmt> {
        self.enter()?;
        let start = self.pos;
        let word_end = self.ident_end(start)?;
        let word = &self.b[start..word_end];
        self.pos = word_end;
        self.skip();
        let kind = match word {
            b"model" => self.model_stmt()?,
            b"param" => {
                let (name, value) = self.name_equals_expr()?;
                StmtKind::Param { name, value }
            }
            b"let" => {
                let (name, value) = self.name_equals_expr()?;
                StmtKind::Let { name, value }
            }
            b"input" => StmtKind::Input {
                name: self.decl_name()?,
            },
            b"node" => StmtKind::Node {
                name: self.decl_name()?,
            },
            b"force" => {
                let name = self.decl_name()?;
                self.skip();
                self.keyword(b"at")?;
                self.skip();
                let at = self.expr()?;
                StmtKind::Force { name, at }
            }
            b"mass" => {
                let (name, value) = self.decl_equals_expr()?;
                // `(kw_at ~ expr)?`: without it the skip before it stays in the span.
                self.skip();
                let at = if self.keyword(b"at").is_some() {
                    self.skip();
                    Some(self.expr()?)
                } else {
                    None
                };
                StmtKind::Mass { name, value, at }
            }
            b"point" => {
                let (name, form) = self.decl_equals_expr()?;
                StmtKind::Point { name, form }
            }
            b"output" => {
                let (name, value) = self.decl_equals_expr()?;
                StmtKind::Output { name, value }
            }
            b"spring" => self.element_stmt(ElementKind::Spring, start, word_end)?,
            b"damper" => self.element_stmt(ElementKind::Damper, start, word_end)?,
            b"inerter" => self.element_stmt(ElementKind::Inerter, start, word_end)?,
            b"lever" => self.element_stmt(ElementKind::Lever, start, word_end)?,
            b"sweep" => self.sweep_stmt()?,
            b"case" => self.case_stmt()?,
            b"import" => StmtKind::Import {
                path: self.string()?,
            },
            b"component" => self.component_stmt()?,
            b"use" => self.use_stmt()?,
            b"for" => {
                let var = self.ident()?;
                self.skip();
                self.keyword(b"in")?;
                self.skip();
                let from = self.expr()?;
                self.skip();
                self.range_dots()?;
                self.skip();
                let to = self.expr()?;
                self.skip();
                let body = self.block()?;
                StmtKind::For {
                    var,
                    from,
                    to,
                    body,
                }
            }
            // Not a statement keyword: pest reports it.
            _ => return None,
        };
        self.leave();
        Some(Stmt {
            kind,
            span: self.span(start, self.pos),
        })
    }

    /// `kw_model ~ ident ~ string?`: without the string the span keeps the skip.
    fn model_stmt(&mut self) -> Option<StmtKind> {
        let name = self.ident()?;
        self.skip();
        let description = if self.at(self.pos) == b'"' {
            Some(self.string()?)
        } else {
            None
        };
        Some(StmtKind::Model { name, description })
    }

    /// `ident ~ "=" ~ expr`, as in `param`, `let` and arguments.
    fn name_equals_expr(&mut self) -> Option<(Ident, Expr)> {
        let name = self.ident()?;
        self.skip();
        self.expect(b'=')?;
        self.skip();
        Some((name, self.expr()?))
    }

    /// `decl_name ~ "=" ~ expr`.
    fn decl_equals_expr(&mut self) -> Option<(DeclName, Expr)> {
        let name = self.decl_name()?;
        self.skip();
        self.expect(b'=')?;
        self.skip();
        Some((name, self.expr()?))
    }

    /// `element_kind ~ decl_name ~ terminals ~ args?`, the keyword already consumed.
    fn element_stmt(
        &mut self,
        kind: ElementKind,
        kw_start: usize,
        kw_end: usize,
    ) -> Option<StmtKind> {
        let kind = Spanned::new(kind, self.span(kw_start, kw_end));
        let name = self.decl_name()?;
        self.skip();
        let terminals = self.parenthesised(Self::expr)?;
        if terminals.is_empty() {
            return None;
        }
        // `args?`: without arguments the skip after the terminals stays in the span.
        self.skip();
        let mut args = Vec::new();
        if is_ident_start(self.at(self.pos)) {
            // `arg ~ (","? ~ arg)*`: an iteration that does not reach a whole `arg` is
            // undone, leaving the span at the last argument's end.
            args.push(self.arg()?);
            loop {
                let next = self.skip_from(self.pos);
                if self.at(next) == b',' {
                    self.pos = next + 1;
                    self.skip();
                } else if is_ident_start(self.at(next)) {
                    self.pos = next;
                } else {
                    break;
                }
                args.push(self.arg()?);
            }
        }
        Some(StmtKind::Element {
            kind,
            name,
            terminals,
            args,
        })
    }

    /// `kw_sweep ~ expr ~ ".." ~ expr ~ "," ~ expr ~ kw_points ~ ("," ~ spacing)?`.
    fn sweep_stmt(&mut self) -> Option<StmtKind> {
        let from = self.expr()?;
        self.skip();
        self.range_dots()?;
        self.skip();
        let to = self.expr()?;
        self.skip();
        self.expect(b',')?;
        self.skip();
        let points = self.expr()?;
        self.skip();
        self.keyword(b"points")?;
        self.skip();
        let spacing = if self.expect(b',').is_some() {
            self.skip();
            let spacing = if self.keyword_at(self.pos, b"log") {
                Spacing::Log
            } else if self.keyword_at(self.pos, b"lin") {
                Spacing::Lin
            } else {
                return None;
            };
            let start = self.pos;
            self.pos += 3;
            Some(Spanned::new(spacing, self.span(start, self.pos)))
        } else {
            None
        };
        Some(StmtKind::Sweep {
            from,
            to,
            points,
            spacing,
        })
    }

    /// `".."` between a range's ends.
    fn range_dots(&mut self) -> Option<()> {
        self.expect(b'.')?;
        self.expect(b'.')
    }

    /// `kw_case ~ ident ~ "{" ~ block_sep* ~ (arg ~ (block_sep+ ~ arg)*)? ~ block_sep* ~ "}"`
    /// where `block_sep` is `,` or a line break.
    fn case_stmt(&mut self) -> Option<StmtKind> {
        let name = self.ident()?;
        self.skip();
        self.expect(b'{')?;
        self.skip();
        let mut overrides = Vec::new();
        loop {
            let mut separated = false;
            loop {
                let end = match self.at(self.pos) {
                    b',' => self.pos + 1,
                    b';' => break,
                    _ => match self.sep_end(self.pos) {
                        Some(end) => end,
                        None => break,
                    },
                };
                self.pos = end;
                self.skip();
                separated = true;
            }
            if self.expect(b'}').is_some() {
                break;
            }
            if !overrides.is_empty() && !separated {
                return None;
            }
            overrides.push(self.arg()?);
            self.skip();
        }
        Some(StmtKind::Case { name, overrides })
    }

    /// `kw_component ~ ident ~ comp_params ~ comp_ports ~ block`.
    fn component_stmt(&mut self) -> Option<StmtKind> {
        let name = self.ident()?;
        self.skip();
        let params = self.parenthesised(|p| {
            let name = p.ident()?;
            let next = p.skip_from(p.pos);
            let default = if p.at(next) == b'=' {
                p.pos = next + 1;
                p.skip();
                Some(p.expr()?)
            } else {
                None
            };
            Some(ComponentParam { name, default })
        })?;
        self.skip();
        let ports = self.parenthesised(Self::ident)?;
        self.skip();
        let body = self.block()?;
        Some(StmtKind::Component {
            name,
            params,
            ports,
            body,
        })
    }

    /// `kw_use ~ ident ~ decl_name ~ use_args ~ use_ports`.
    fn use_stmt(&mut self) -> Option<StmtKind> {
        let component = self.ident()?;
        self.skip();
        let name = self.decl_name()?;
        self.skip();
        let args = self.parenthesised(Self::arg)?;
        self.skip();
        let ports = self.parenthesised(Self::expr)?;
        Some(StmtKind::Use {
            component,
            name,
            args,
            ports,
        })
    }

    /// `"(" ~ (item ~ ("," ~ item)*)? ~ ")"`: exact span, ending at `)`.
    fn parenthesised<T>(&mut self, mut item: impl FnMut(&mut Self) -> Option<T>) -> Option<Vec<T>> {
        self.expect(b'(')?;
        self.skip();
        let mut items = Vec::new();
        if self.expect(b')').is_some() {
            return Some(items);
        }
        loop {
            items.push(item(self)?);
            self.skip();
            match self.at(self.pos) {
                b',' => {
                    self.pos += 1;
                    self.skip();
                }
                b')' => {
                    self.pos += 1;
                    return Some(items);
                }
                _ => return None,
            }
        }
    }

    /// `"{" ~ sep* ~ (stmt ~ (sep+ ~ stmt)*)? ~ sep* ~ "}"`.
    fn block(&mut self) -> Option<Vec<Stmt>> {
        self.expect(b'{')?;
        self.statements(Some(b'}'))
    }

    /// `arg = ident ~ "=" ~ expr`.
    fn arg(&mut self) -> Option<Arg> {
        let (name, value) = self.name_equals_expr()?;
        Some(Arg { name, value })
    }

    /// `ident ~ ("[" ~ expr ~ "]")?`: ends at `]`, or after the skip following the name.
    fn decl_name(&mut self) -> Option<DeclName> {
        let (ident, index) = self.name_and_index()?;
        Some(DeclName { ident, index })
    }

    /// The shape shared by `decl_name` and a path's `segment`.
    fn name_and_index(&mut self) -> Option<(Ident, Option<Box<Expr>>)> {
        let ident = self.ident()?;
        self.skip();
        let index = if self.expect(b'[').is_some() {
            self.skip();
            let index = self.expr()?;
            self.skip();
            self.expect(b']')?;
            Some(Box::new(index))
        } else {
            None
        };
        Some((ident, index))
    }

    /// `string = ${ "\"" ~ (!("\"" | NEWLINE) ~ ANY)* ~ "\"" }`: the span includes the
    /// quotes, the text does not. Only ASCII bytes end it, so byte scanning keeps UTF-8
    /// text whole.
    fn string(&mut self) -> Option<Spanned<String>> {
        let start = self.pos;
        self.expect(b'"')?;
        let body_start = self.pos;
        loop {
            match self.at(self.pos) {
                b'"' => break,
                b'\n' | b'\r' => return None,
                _ if self.pos >= self.b.len() => return None,
                _ => self.pos += 1,
            }
        }
        let body = self.src[body_start..self.pos].to_string();
        self.pos += 1;
        Some(Spanned::new(body, self.span(start, self.pos)))
    }

    // ---- expressions --------------------------------------------------------------------

    /// `expr = { prefix* ~ primary ~ (infix ~ prefix* ~ primary)* }`. Its span ends at its
    /// last primary when it has an operator, and after the skip following its only
    /// primary when it has none (the empty repetition keeps the skip before it).
    fn expr(&mut self) -> Option<Expr> {
        self.enter()?;
        let outer_infixes = std::mem::replace(&mut self.infixes, 0);
        let expr = self.pratt(0)?;
        if self.infixes == 0 {
            self.skip();
        }
        self.infixes = outer_infixes;
        self.leave();
        Some(expr)
    }

    /// pest's Pratt parser over the expression's operands and operators, as `Lower::expr`
    /// configures it: `+ -` 10 (left), `* /` 20 (left), prefix `- +` 30, `^` 40 (right).
    /// An operator not followed by an operand is left to pest (which fails on it).
    fn pratt(&mut self, rbp: u32) -> Option<Expr> {
        self.enter()?;
        let mut lhs = self.nud()?;
        loop {
            let at = self.skip_from(self.pos);
            let (op, prec) = match self.at(at) {
                b'+' => (BinaryOp::Add, 10),
                b'-' => (BinaryOp::Sub, 10),
                b'*' => (BinaryOp::Mul, 20),
                b'/' => (BinaryOp::Div, 20),
                b'^' => (BinaryOp::Pow, 40),
                _ => break,
            };
            if rbp >= prec {
                break;
            }
            self.pos = at + 1;
            self.infixes += 1;
            self.skip();
            let rhs = if op == BinaryOp::Pow {
                self.pratt(prec - 1)?
            } else {
                self.pratt(prec)?
            };
            lhs = Expr {
                span: lhs.span.to(rhs.span),
                kind: ExprKind::Binary {
                    op,
                    lhs: Box::new(lhs),
                    rhs: Box::new(rhs),
                },
            };
        }
        self.leave();
        Some(lhs)
    }

    /// A prefix sign and its operand (parsed at precedence 29), or a primary.
    fn nud(&mut self) -> Option<Expr> {
        let start = self.pos;
        let op = match self.at(start) {
            b'-' => UnaryOp::Neg,
            b'+' => UnaryOp::Plus,
            _ => return self.primary(),
        };
        self.pos += 1;
        self.skip();
        let operand = self.pratt(29)?;
        Some(Expr {
            span: self.span(start, start + 1).to(operand.span),
            kind: ExprKind::Unary {
                op,
                operand: Box::new(operand),
            },
        })
    }

    /// `primary = _{ quantity | call | path | "(" ~ expr ~ ")" }`.
    fn primary(&mut self) -> Option<Expr> {
        match self.at(self.pos) {
            b'0'..=b'9' | b'.' => self.quantity(),
            b'(' => {
                // The inner expression, with its own span (not the parentheses').
                self.pos += 1;
                self.skip();
                let inner = self.expr()?;
                self.skip();
                self.expect(b')')?;
                Some(inner)
            }
            b if is_ident_start(b) => self.call_or_path(),
            _ => None,
        }
    }

    /// `quantity = { number ~ unit? }`: ends at the unit, or after the skip following the
    /// number when it has none.
    fn quantity(&mut self) -> Option<Expr> {
        let start = self.pos;
        let number_end = self.number_end(start)?;
        let value: f64 = self.src[start..number_end].parse().ok()?;
        self.pos = self.skip_from(number_end);
        let unit = self.unit();
        Some(Expr {
            kind: ExprKind::Number { value, unit },
            span: self.span(start, self.pos),
        })
    }

    /// `number = @{ (digits ~ ("." ~ digits)? | "." ~ digits) ~ (("e"|"E") ~ ("+"|"-")? ~ digits)? }`
    fn number_end(&self, start: usize) -> Option<usize> {
        let digits_end = |mut i: usize| {
            while self.at(i).is_ascii_digit() {
                i += 1;
            }
            i
        };
        let mut i = digits_end(start);
        if i > start {
            // `1.` without digits after the dot is the number `1` (`1..n` is a range).
            if self.at(i) == b'.' && self.at(i + 1).is_ascii_digit() {
                i = digits_end(i + 1);
            }
        } else if self.at(i) == b'.' && self.at(i + 1).is_ascii_digit() {
            i = digits_end(i + 1);
        } else {
            return None;
        }
        if matches!(self.at(i), b'e' | b'E') {
            let sign = usize::from(matches!(self.at(i + 1), b'+' | b'-'));
            let exp_start = i + 1 + sign;
            let exp_end = digits_end(exp_start);
            if exp_end > exp_start {
                i = exp_end;
            }
        }
        Some(i)
    }

    /// `unit = ${ unit_factor ~ (unit_op ~ unit_factor)* }`, no whitespace inside; an
    /// operator not followed by a factor is left out (`2 kg*(x)` multiplies by `x`).
    fn unit(&mut self) -> Option<Spanned<Unit>> {
        let start = self.pos;
        let first = self.unit_factor(start, 1)?;
        let mut factors = vec![first.0];
        let mut end = first.1;
        loop {
            let sign = match self.at(end) {
                b'*' => 1,
                b'/' => -1,
                _ => break,
            };
            match self.unit_factor(end + 1, sign) {
                Some((factor, factor_end)) => {
                    factors.push(factor);
                    end = factor_end;
                }
                None => break,
            }
        }
        self.pos = end;
        Some(Spanned::new(Unit { factors }, self.span(start, end)))
    }

    /// `unit_factor = ${ !reserved ~ ident ~ ("^" ~ unit_power)? }` at `start`, with the
    /// power negated after `/`, and its end.
    fn unit_factor(&mut self, start: usize, sign: i32) -> Option<(UnitFactor, usize)> {
        let name_end = self.ident_end(start)?;
        if is_reserved(&self.b[start..name_end]) {
            return None;
        }
        let mut end = name_end;
        let mut power = 1;
        if self.at(end) == b'^' {
            // `unit_power = @{ "-"? ~ ASCII_DIGIT+ }`; without one, `^` is an operator.
            let digits_start = end + 1 + usize::from(self.at(end + 1) == b'-');
            let mut digits_end = digits_start;
            while self.at(digits_end).is_ascii_digit() {
                digits_end += 1;
            }
            if digits_end > digits_start {
                // As `Lower::unit` does: a power out of range counts as 1.
                power = self.src[end + 1..digits_end].parse().ok().unwrap_or(1);
                end = digits_end;
            }
        }
        // `Lower::unit` computes `sign * power`, which overflows for this one.
        if power == i32::MIN {
            self.refused = true;
        }
        let name = Ident {
            text: self.src[start..name_end].to_string(),
            span: self.span(start, name_end),
        };
        Some((
            UnitFactor {
                name,
                power: sign.wrapping_mul(power),
            },
            end,
        ))
    }

    /// `call = { ident ~ "(" ~ (expr ~ ("," ~ expr)*)? ~ ")" }`, tried before
    /// `path = ${ segment ~ ("." ~ segment)* }` with `segment = !{ ident ~ ("[" ~ expr ~ "]")? }`.
    fn call_or_path(&mut self) -> Option<Expr> {
        let start = self.pos;
        let name_end = self.ident_end(start)?;
        let after = self.skip_from(name_end);
        if self.at(after) == b'(' {
            // A call that fails here would make pest try a path, followed by a `(` that
            // no rule accepts after an expression: leave it to pest.
            let func = self.ident()?;
            self.pos = after;
            let args = self.parenthesised(Self::expr)?;
            return Some(Expr {
                kind: ExprKind::Call { func, args },
                span: self.span(start, self.pos),
            });
        }
        let mut segments = Vec::new();
        loop {
            let (name, index) = self.name_and_index()?;
            segments.push(Segment { name, index });
            // The path is compound-atomic: the dot follows the segment (which may have
            // kept trailing whitespace) directly, and so does the next name.
            if self.at(self.pos) == b'.' && is_ident_start(self.at(self.pos + 1)) {
                self.pos += 1;
            } else {
                break;
            }
        }
        Some(Expr {
            kind: ExprKind::Path(Path { segments }),
            span: self.span(start, self.pos),
        })
    }
}

#[cfg(test)]
mod tests;
