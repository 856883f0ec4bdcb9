//! `&str -> Parsed`: a recursive-descent parser for statements and a Pratt loop for
//! expressions, over the [`Lexer`]. It never fails: it returns the statements that parsed
//! and every syntax error, recovering at statement boundaries.
//!
//! Hand-written (no parser generator) for three things a generator did not give us: an
//! exact message at the exact place for each mistake, recovery that keeps parsing after
//! one, and speed on generated files of a million statements.
//!
//! Spans are exact: a node's span runs from its first token to the end of its last one,
//! never over the trivia (spaces, comments, continuations) after it.
//!
//! Recovery: a statement that fails is dropped and reported; the parser skips to the next
//! statement boundary (a line break or `;` outside braces; a `}` that closes the enclosing
//! block; a `case` block it had opened is skipped whole) and goes on. Deep nesting is a
//! located error, never a deep recursion: expressions deeper than [`MAX_NESTING`] and
//! blocks deeper than [`MAX_BLOCK_DEPTH`] are refused where they pass the limit, and the
//! skipping that follows is a loop.

use crate::ast::*;
use crate::diagnostic::Diagnostic;
use crate::errors::{Expected, SyntaxError};
use crate::keywords::{StmtKeyword, is_reserved_after_number, statement_keyword};
use crate::lexer::{Lexer, Tok, Token, is_ident_start};
use crate::span::{FileId, Span, Spanned};

/// Parentheses, brackets, calls, signs and `^` nested deeper than this in one expression
/// are refused (the parser's recursion stays bounded).
pub const MAX_NESTING: usize = 256;

/// An expression with more binary operators than this is refused: its tree would be as
/// deep as its length for the phases that walk it.
pub const MAX_OPERATORS: usize = 4096;

/// `for`, `case` and `component` blocks nested deeper than this are refused.
pub const MAX_BLOCK_DEPTH: usize = 64;

/// At most this many syntax errors are reported for one file.
pub const MAX_SYNTAX_ERRORS: usize = 50;

/// What [`parse`] returns: the statements that parsed, and the syntax errors.
#[derive(Clone, Debug, PartialEq)]
pub struct Parsed {
    pub file: SourceFile,
    pub errors: Vec<Diagnostic>,
}

impl Parsed {
    /// The tree if the file has no syntax error, or every syntax error.
    pub fn into_result(self) -> Result<SourceFile, Vec<Diagnostic>> {
        if self.errors.is_empty() {
            Ok(self.file)
        } else {
            Err(self.errors)
        }
    }
}

/// Parses a whole `.qcar` file (a leading UTF-8 byte order mark is skipped; spans stay
/// offsets into `source`).
///
/// A file of [`PARALLEL_PARSE_BYTES`] or more is cut at top-level statement boundaries
/// and its parts parsed on several threads; the result is exactly the one-thread parse
/// (see [`parse_in_parts`]).
pub fn parse(source: &str, file: FileId) -> Parsed {
    parse_with(source, file, false)
}

/// [`parse`] for a compiler that reads each element statement once, in less memory: the
/// tree of a top-level `spring`, `damper`, `inerter` or `lever` statement whose name has
/// no index is not kept. It stands in the list as a *stub* ([`Stmt::is_stub`]): its kind,
/// name and span, no terminals and no arguments; [`reparse_statement`] gives it back
/// whole from the source when it is lowered. The errors are exactly [`parse`]'s, and so
/// is every other statement. (A generated flat file is two thirds element statements,
/// and their trees were most of its memory.)
pub fn parse_stubbed(source: &str, file: FileId) -> Parsed {
    parse_with(source, file, true)
}

/// The statement at `span` of `source` (a stub's span from [`parse_stubbed`]), parsed
/// again whole: exactly the tree [`parse`] gives it, as the parser is in the same state
/// at the start of every top-level statement. `None` if `span` is not one statement
/// that parses without error.
pub fn reparse_statement(source: &str, span: Span) -> Option<Stmt> {
    let text = source.get(..span.end as usize)?;
    let mut p = Parser::new(text, span.file);
    p.pos = span.start as usize;
    match p.stmt() {
        Ok(stmt) if stmt.span == span && p.errors.is_empty() => Some(stmt),
        _ => None,
    }
}

fn parse_with(source: &str, file: FileId, stub: bool) -> Parsed {
    if source.len() >= PARALLEL_PARSE_BYTES
        && let Some(parsed) = parse_in_parts(source, file, stub)
    {
        return parsed;
    }
    parse_serial(source, file, stub)
}

/// [`parse`] (or [`parse_stubbed`]) on one thread.
pub(crate) fn parse_serial(source: &str, file: FileId, stub: bool) -> Parsed {
    let mut p = Parser::new(source, file);
    p.stub_elements = stub;
    p.pos = bom_len(source);
    let stmts = p.statements(None);
    Parsed {
        file: SourceFile { stmts },
        errors: p.errors,
    }
}

fn bom_len(source: &str) -> usize {
    if source.starts_with('\u{feff}') {
        '\u{feff}'.len_utf8()
    } else {
        0
    }
}

/// Files at least this large are parsed in parts on several threads. A generated flat
/// file of 300,000 statements (10 MB) takes about 0.2 s on one thread, a third of the
/// whole `qcar` process.
pub const PARALLEL_PARSE_BYTES: usize = 1 << 20;

/// Parses `source` in parts on the machine's cores, or `None` when it cannot promise the
/// one-thread result, for the caller to parse it on one thread.
///
/// The cuts are line breaks before a line that starts with a statement keyword, not
/// after a `\` continuation. At such a cut inside no block, parentheses or string, the
/// parser is in the same state as at the start of a file, so the parts' statements,
/// concatenated, are the whole file's. A cut anywhere else leaves an error in a part
/// (a block, a parenthesis or a string that does not close; a stray `}`), and any
/// error in any part sends the file to the one-thread parse, which reports exactly its
/// own errors.
pub(crate) fn parse_in_parts(source: &str, file: FileId, stub: bool) -> Option<Parsed> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(8));
    let cuts = cut_points(source, threads);
    if cuts.len() < 3 {
        return None;
    }
    let part = |start: usize, end: usize| -> Option<Vec<Stmt>> {
        let mut p = Parser::new(&source[..end], file);
        p.stub_elements = stub;
        p.pos = start.max(bom_len(source));
        let stmts = p.statements(None);
        p.errors.is_empty().then_some(stmts)
    };
    let (first, rest) = std::thread::scope(|scope| {
        let handles: Vec<_> = cuts[1..]
            .windows(2)
            .map(|w| {
                let (start, end) = (w[0], w[1]);
                scope.spawn(move || part(start, end))
            })
            .collect();
        // The first part is parsed with the whole file's end in view for its list's
        // capacity (one statement a line at most), so that it becomes the file's list
        // and the others are moved onto its end: no second copy of every statement.
        let mut p = Parser::new(&source[..cuts[1]], file);
        p.stub_elements = stub;
        p.pos = bom_len(source);
        p.reserve_hint = Some(source.bytes().filter(|&b| b == b'\n').count() + 1);
        let stmts = p.statements(None);
        let first = p.errors.is_empty().then_some(stmts);
        let rest: Vec<Option<Vec<Stmt>>> = handles
            .into_iter()
            .map(|h| h.join().ok().flatten())
            .collect();
        (first, rest)
    });
    let mut stmts = first?;
    for part in rest {
        stmts.extend(part?);
    }
    Some(Parsed {
        file: SourceFile { stmts },
        errors: Vec::new(),
    })
}

/// `0`, the cuts, and `source.len()`: up to `parts - 1` cuts near equal shares of the
/// text (see [`parse_in_parts`] for what a cut is).
fn cut_points(source: &str, parts: usize) -> Vec<usize> {
    let b = source.as_bytes();
    let mut cuts = vec![0];
    for k in 1..parts {
        let target = (b.len() / parts * k).max(cuts[cuts.len() - 1]);
        let next_target = b.len() / parts * (k + 1);
        let mut i = target;
        while let Some(offset) = b[i..].iter().position(|&c| c == b'\n') {
            let nl = i + offset;
            if nl >= next_target {
                break;
            }
            let before = if nl > 0 && b[nl - 1] == b'\r' {
                nl - 1
            } else {
                nl
            };
            let continued = before > 0 && b[before - 1] == b'\\';
            let line = &b[nl + 1..];
            let word = line
                .iter()
                .position(|c| !c.is_ascii_lowercase())
                .unwrap_or(line.len());
            let keyword = std::str::from_utf8(&line[..word])
                .ok()
                .and_then(statement_keyword)
                .is_some()
                && matches!(line.get(word), Some(b' ' | b'\t'));
            if !continued && keyword {
                cuts.push(nl + 1);
                break;
            }
            i = nl + 1;
        }
    }
    cuts.push(b.len());
    cuts.dedup();
    cuts
}

/// Parses a lone expression, as given to `--set NAME=EXPR` on the command line, with the
/// file's expression grammar; spans are offsets into `source`.
pub fn parse_expr(source: &str, file: FileId) -> Result<Expr, Diagnostic> {
    let mut p = Parser::new(source, file);
    let expr = p.expr().map_err(|f| f.diagnostic())?;
    let mut i = p.lx.skip_trivia(p.pos);
    while let Some(end) = p.lx.newline_end(i) {
        i = p.lx.skip_trivia(end);
    }
    let t = p.lx.token(i);
    if t.kind != Tok::Eof {
        return Err(p.fail_at(t, Expected::EndOfStatement).diagnostic());
    }
    Ok(expr)
}

/// A syntax error on its way out of a statement.
struct Fail {
    error: SyntaxError,
    span: Span,
    label: Option<(Span, &'static str)>,
}

impl Fail {
    fn diagnostic(self) -> Diagnostic {
        let d = self.error.diagnostic(self.span);
        match self.label {
            Some((span, text)) => d.with_label(span, text),
            None => d,
        }
    }
}

type PResult<T> = Result<T, Fail>;

struct Parser<'s> {
    lx: Lexer<'s>,
    /// The end of the last token consumed (trivia after it is not consumed, so a node's
    /// span ends at `pos`).
    pos: usize,
    file: FileId,
    /// Expression nesting levels entered.
    depth: usize,
    /// Binary operators in the top-level expression being parsed.
    operators: usize,
    /// Blocks entered.
    blocks: usize,
    /// Braces opened and not closed (blocks and `case` bodies), for recovery.
    braces: usize,
    errors: Vec<Diagnostic>,
    /// The error limit was reached: the rest of the file is not parsed.
    stopped: bool,
    /// The file ended inside a block, and that was reported.
    eof_in_block_reported: bool,
    /// How many statements the top-level list is to have room for, when that is more
    /// than this parser's text has lines (the first part of a file parsed in parts).
    reserve_hint: Option<usize>,
    /// Top-level element statements are kept as stubs ([`parse_stubbed`]).
    stub_elements: bool,
}

impl<'s> Parser<'s> {
    fn new(source: &'s str, file: FileId) -> Self {
        Parser {
            lx: Lexer::new(source),
            pos: 0,
            file,
            depth: 0,
            operators: 0,
            blocks: 0,
            braces: 0,
            errors: Vec::new(),
            stopped: false,
            eof_in_block_reported: false,
            reserve_hint: None,
            stub_elements: false,
        }
    }

    fn span(&self, start: usize, end: usize) -> Span {
        Span::new(self.file, start, end)
    }

    /// The next token, after trivia; nothing is consumed.
    fn peek(&self) -> Token {
        self.lx.token(self.lx.skip_trivia(self.pos))
    }

    fn is_punct(&self, t: Token, p: &str) -> bool {
        t.kind == Tok::Punct && &self.lx.src[t.start..t.end] == p
    }

    fn is_word(&self, t: Token, w: &str) -> bool {
        t.kind == Tok::Ident && &self.lx.src[t.start..t.end] == w
    }

    /// Consumes the punctuation `p` if it comes next.
    fn eat(&mut self, p: &str) -> Option<Token> {
        let t = self.peek();
        self.is_punct(t, p).then(|| {
            self.pos = t.end;
            t
        })
    }

    fn expect(&mut self, p: &str, expected: Expected) -> PResult<Token> {
        let t = self.peek();
        if self.is_punct(t, p) {
            self.pos = t.end;
            Ok(t)
        } else {
            Err(self.fail_at(t, expected))
        }
    }

    fn expect_word(&mut self, w: &str, expected: Expected) -> PResult<Token> {
        let t = self.peek();
        if self.is_word(t, w) {
            self.pos = t.end;
            Ok(t)
        } else {
            Err(self.fail_at(t, expected))
        }
    }

    /// The error for finding `t` where `expected` should be. A token that is itself a
    /// mistake (a non-ASCII name, an unterminated string, a stray character) is reported
    /// as that mistake.
    fn fail_at(&self, t: Token, expected: Expected) -> Fail {
        let (error, span) = match t.kind {
            Tok::BadName { ch, at } => (
                SyntaxError::NonAsciiName { ch },
                self.span(at, at + ch.len_utf8()),
            ),
            Tok::OpenString => (SyntaxError::UnterminatedString, self.span(t.start, t.end)),
            Tok::Unknown('\u{feff}') => (
                SyntaxError::MisplacedByteOrderMark,
                self.span(t.start, t.end),
            ),
            Tok::Unknown(ch) => (
                SyntaxError::UnexpectedCharacter { ch },
                self.span(t.start, t.end),
            ),
            Tok::Newline | Tok::Eof => (
                SyntaxError::Expected {
                    expected,
                    found: Some(self.lx.describe(t)),
                },
                self.span(t.start, t.start),
            ),
            _ => (
                SyntaxError::Expected {
                    expected,
                    found: Some(self.lx.describe(t)),
                },
                self.span(t.start, t.end),
            ),
        };
        Fail {
            error,
            span,
            label: None,
        }
    }

    fn fail(&self, error: SyntaxError, start: usize, end: usize) -> Fail {
        Fail {
            error,
            span: self.span(start, end),
            label: None,
        }
    }

    fn report(&mut self, fail: Fail) {
        if self.errors.len() == MAX_SYNTAX_ERRORS {
            self.errors
                .push(SyntaxError::TooManyErrors.diagnostic(fail.span));
            self.stopped = true;
        } else {
            self.errors.push(fail.diagnostic());
        }
    }

    fn ident(&mut self) -> PResult<Ident> {
        let t = self.peek();
        if t.kind != Tok::Ident {
            return Err(self.fail_at(t, Expected::Name));
        }
        self.pos = t.end;
        Ok(Ident::new(
            &self.lx.src[t.start..t.end],
            self.span(t.start, t.end),
        ))
    }

    // ---- statements ---------------------------------------------------------------------

    /// Statements up to the end of the file (`open` is `None`) or up to the `}` closing
    /// the block opened by `open`.
    fn statements(&mut self, open: Option<Token>) -> Vec<Stmt> {
        // A file has at most one statement per line (or per `;`), and most have one a
        // line: reserving that many up front spares a large file the copies (and twice
        // the memory) of growing its statement list. Blocks are small and grow.
        let mut stmts = match open {
            None => Vec::with_capacity(self.reserve_hint.take().unwrap_or_else(|| {
                self.lx.b[self.pos..]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count()
                    + 1
            })),
            Some(_) => Vec::new(),
        };
        loop {
            let mut i = self.lx.skip_trivia(self.pos);
            while let Some(end) = self.lx.sep_end(i) {
                i = self.lx.skip_trivia(end);
            }
            self.pos = i;
            let t = self.lx.token(i);
            if t.kind == Tok::Eof || self.stopped {
                if let Some(open) = open
                    && !self.eof_in_block_reported
                    && !self.stopped
                {
                    self.eof_in_block_reported = true;
                    let mut fail = self.fail_at(t, Expected::CloseBrace);
                    fail.label = Some((self.span(open.start, open.end), "the block opened here"));
                    self.report(fail);
                }
                self.pos = self.lx.b.len();
                return stmts;
            }
            if open.is_some() && self.is_punct(t, "}") {
                self.pos = t.end;
                self.braces -= 1;
                return stmts;
            }
            let braces = self.braces;
            match self.stmt() {
                Ok(mut stmt) => {
                    if open.is_none() && self.stub_elements {
                        stmt.stub();
                    }
                    stmts.push(stmt);
                    let t = self.peek();
                    let ends = matches!(t.kind, Tok::Newline | Tok::Eof)
                        || self.is_punct(t, ";")
                        || (open.is_some() && self.is_punct(t, "}"));
                    if !ends {
                        let fail = self.fail_at(t, Expected::EndOfStatement);
                        self.report(fail);
                        self.recover(braces, open.is_some());
                    }
                }
                Err(fail) => {
                    self.report(fail);
                    self.recover(braces, open.is_some());
                    // A stray `}` at the top level: step over it, so the loop moves on.
                    if self.pos <= t.start {
                        self.pos = t.end;
                    }
                }
            }
        }
    }

    /// Skips to the next statement boundary after an error: a line break or `;` outside
    /// braces, or a `}` that closes the enclosing block (not consumed). Braces the failed
    /// statement opened (a `case` body) are skipped to their `}`. Outside blocks, a `}` is
    /// skipped like any other token.
    fn recover(&mut self, braces: usize, in_block: bool) {
        let mut depth = self.braces - braces;
        self.braces = braces;
        loop {
            let i = self.lx.skip_trivia(self.pos);
            let t = self.lx.token(i);
            match t.kind {
                Tok::Eof => {
                    self.pos = i;
                    return;
                }
                Tok::Newline if depth == 0 => {
                    self.pos = i;
                    return;
                }
                Tok::Punct => match &self.lx.src[t.start..t.end] {
                    ";" if depth == 0 => {
                        self.pos = i;
                        return;
                    }
                    "{" => depth += 1,
                    "}" if depth == 0 && in_block => {
                        self.pos = i;
                        return;
                    }
                    "}" if depth == 0 => {}
                    "}" => depth -= 1,
                    _ => {}
                },
                _ => {}
            }
            self.pos = t.end;
        }
    }

    fn stmt(&mut self) -> PResult<Stmt> {
        let t = self.peek();
        let start = t.start;
        if t.kind != Tok::Ident {
            return Err(match t.kind {
                Tok::BadName { .. } | Tok::OpenString | Tok::Unknown(_) => {
                    self.fail_at(t, Expected::Name)
                }
                _ => self.fail(SyntaxError::ExpectedStatement, t.start, t.end),
            });
        }
        let word = &self.lx.src[t.start..t.end];
        let Some(keyword) = statement_keyword(word) else {
            return Err(self.fail(
                SyntaxError::UnknownStatement {
                    word: word.to_string(),
                },
                t.start,
                t.end,
            ));
        };
        self.pos = t.end;
        let kind = match keyword {
            StmtKeyword::Model => {
                let name = self.ident()?;
                let next = self.peek();
                let description = match next.kind {
                    Tok::String => {
                        self.pos = next.end;
                        Some(self.string_body(next))
                    }
                    Tok::OpenString => return Err(self.fail_at(next, Expected::String)),
                    _ => None,
                };
                StmtKind::Model { name, description }
            }
            StmtKeyword::Param => {
                let (name, value) = self.name_equals_expr()?;
                StmtKind::Param { name, value }
            }
            StmtKeyword::Let => {
                let (name, value) = self.name_equals_expr()?;
                StmtKind::Let { name, value }
            }
            StmtKeyword::Input => {
                let name = self.decl_name()?;
                // `input NAME = delay(SOURCE, TIME)`: the model judges the expression.
                let value = match self.eat("=") {
                    Some(_) => Some(self.expr()?),
                    None => None,
                };
                StmtKind::Input { name, value }
            }
            StmtKeyword::Node => StmtKind::Node {
                name: self.decl_name()?,
            },
            StmtKeyword::Force => {
                let name = self.decl_name()?;
                self.expect_word("at", Expected::At)?;
                let at = self.expr()?;
                StmtKind::Force { name, at }
            }
            StmtKeyword::Mass => {
                let name = self.decl_name()?;
                self.expect("=", Expected::Equals)?;
                let value = self.expr()?;
                let at = if self.is_word(self.peek(), "at") {
                    self.pos = self.peek().end;
                    Some(self.expr()?)
                } else {
                    None
                };
                StmtKind::Mass {
                    name,
                    value,
                    at: at.map(Box::new),
                }
            }
            StmtKeyword::Point => {
                let name = self.decl_name()?;
                self.expect("=", Expected::Equals)?;
                StmtKind::Point {
                    name,
                    form: self.expr()?,
                }
            }
            StmtKeyword::Output => {
                let name = self.decl_name()?;
                self.expect("=", Expected::Equals)?;
                StmtKind::Output {
                    name,
                    value: self.expr()?,
                }
            }
            StmtKeyword::Element(kind) => {
                let kind = Spanned::new(kind, self.span(t.start, t.end));
                let name = self.decl_name()?;
                let terminals = self.list(false, Self::expr)?;
                let mut args = Vec::new();
                if self.peek().kind == Tok::Ident {
                    // Room for one: most elements have one argument, so most lists are
                    // allocated once and need no shrinking.
                    args.reserve_exact(1);
                    args.push(self.arg()?);
                    // The comma between arguments is optional (`k = 1 loss = 0.1`).
                    while self.eat(",").is_some() || self.peek().kind == Tok::Ident {
                        args.push(self.arg()?);
                    }
                    args.shrink_to_fit();
                }
                StmtKind::Element {
                    kind,
                    name,
                    terminals,
                    args,
                }
            }
            StmtKeyword::Sweep => {
                let from = self.expr()?;
                self.expect("..", Expected::Range)?;
                let to = self.expr()?;
                self.expect(",", Expected::Comma)?;
                let points = self.expr()?;
                self.expect_word("points", Expected::Points)?;
                let spacing = if self.eat(",").is_some() {
                    let t = self.peek();
                    let spacing = if self.is_word(t, "log") {
                        Spacing::Log
                    } else if self.is_word(t, "lin") {
                        Spacing::Lin
                    } else {
                        return Err(self.fail_at(t, Expected::Spacing));
                    };
                    self.pos = t.end;
                    Some(Spanned::new(spacing, self.span(t.start, t.end)))
                } else {
                    None
                };
                StmtKind::Sweep {
                    from: Box::new(from),
                    to: Box::new(to),
                    points: Box::new(points),
                    spacing,
                }
            }
            StmtKeyword::Case => {
                let name = self.ident()?;
                let overrides = self.case_body()?;
                StmtKind::Case { name, overrides }
            }
            StmtKeyword::Import => {
                let t = self.peek();
                if t.kind != Tok::String {
                    return Err(self.fail_at(t, Expected::String));
                }
                self.pos = t.end;
                StmtKind::Import {
                    path: self.string_body(t),
                }
            }
            StmtKeyword::Component => {
                let name = self.ident()?;
                let params = self.list(true, |p| {
                    let name = p.ident()?;
                    let default = match p.eat("=") {
                        Some(_) => Some(p.expr()?),
                        None => None,
                    };
                    Ok(ComponentParam { name, default })
                })?;
                let ports = self.list(true, Self::ident)?;
                let body = self.block()?;
                StmtKind::Component {
                    name,
                    params,
                    ports,
                    body,
                }
            }
            StmtKeyword::Use => {
                let component = self.ident()?;
                let name = self.decl_name()?;
                let args = self.list(true, Self::arg)?;
                let ports = self.list(true, Self::expr)?;
                StmtKind::Use {
                    component,
                    name,
                    args,
                    ports,
                }
            }
            StmtKeyword::For => {
                let var = self.ident()?;
                self.expect_word("in", Expected::In)?;
                let from = self.expr()?;
                self.expect("..", Expected::Range)?;
                let to = self.expr()?;
                let body = self.block()?;
                StmtKind::For {
                    var,
                    from: Box::new(from),
                    to: Box::new(to),
                    body,
                }
            }
        };
        Ok(Stmt {
            kind,
            span: self.span(start, self.pos),
        })
    }

    fn name_equals_expr(&mut self) -> PResult<(Ident, Expr)> {
        let name = self.ident()?;
        self.expect("=", Expected::Equals)?;
        Ok((name, self.expr()?))
    }

    /// `name = value`.
    fn arg(&mut self) -> PResult<Arg> {
        let (name, value) = self.name_equals_expr()?;
        Ok(Arg { name, value })
    }

    /// A string token's text without its quotes, spanned with them.
    fn string_body(&self, t: Token) -> Spanned<String> {
        Spanned::new(
            self.lx.src[t.start + 1..t.end - 1].to_string(),
            self.span(t.start, t.end),
        )
    }

    /// `{ ARG (SEP+ ARG)* }` where a separator is `,` or a line break.
    fn case_body(&mut self) -> PResult<Vec<Arg>> {
        let open = self.expect("{", Expected::OpenBrace)?;
        self.braces += 1;
        let mut overrides = Vec::new();
        loop {
            let mut separated = false;
            loop {
                let t = self.peek();
                if t.kind == Tok::Newline || self.is_punct(t, ",") {
                    self.pos = t.end;
                    separated = true;
                } else {
                    break;
                }
            }
            let t = self.peek();
            if self.is_punct(t, "}") {
                self.pos = t.end;
                self.braces -= 1;
                overrides.shrink_to_fit();
                return Ok(overrides);
            }
            if t.kind == Tok::Eof {
                let mut fail = self.fail_at(t, Expected::CloseBrace);
                fail.label = Some((self.span(open.start, open.end), "the block opened here"));
                return Err(fail);
            }
            if !overrides.is_empty() && !separated {
                return Err(self.fail_at(t, Expected::CaseSeparator));
            }
            if t.kind != Tok::Ident {
                return Err(self.fail_at(t, Expected::Argument));
            }
            overrides.push(self.arg()?);
        }
    }

    /// `{ STMTS }`: a `for` or `component` body.
    fn block(&mut self) -> PResult<Vec<Stmt>> {
        let t = self.peek();
        if !self.is_punct(t, "{") {
            return Err(self.fail_at(t, Expected::OpenBrace));
        }
        if self.blocks >= MAX_BLOCK_DEPTH {
            return Err(self.fail(SyntaxError::BlocksTooDeep, t.start, t.end));
        }
        self.pos = t.end;
        self.blocks += 1;
        self.braces += 1;
        let body = self.statements(Some(t));
        self.blocks -= 1;
        Ok(body)
    }

    /// `( ITEM (, ITEM)* )`, empty only if `allow_empty`.
    fn list<T>(
        &mut self,
        allow_empty: bool,
        mut item: impl FnMut(&mut Self) -> PResult<T>,
    ) -> PResult<Vec<T>> {
        self.expect("(", Expected::OpenParen)?;
        let mut items = Vec::new();
        if allow_empty && self.eat(")").is_some() {
            return Ok(items);
        }
        // Room for two, an element's usual terminals, so that most lists are allocated
        // once (the shrinking below then does nothing).
        items.reserve_exact(2);
        loop {
            items.push(item(self)?);
            let t = self.peek();
            if self.is_punct(t, ",") {
                self.pos = t.end;
            } else if self.is_punct(t, ")") {
                self.pos = t.end;
                // Lists are short and a flat file has a million of them: no spare room.
                items.shrink_to_fit();
                return Ok(items);
            } else {
                return Err(self.fail_at(t, Expected::CommaOrClose));
            }
        }
    }

    /// `NAME` or `NAME[EXPR]`.
    fn decl_name(&mut self) -> PResult<DeclName> {
        let ident = self.ident()?;
        let index = self.index()?;
        Ok(DeclName { ident, index })
    }

    /// An optional `[EXPR]` after a name.
    fn index(&mut self) -> PResult<Option<Box<Expr>>> {
        let t = self.peek();
        if !self.is_punct(t, "[") {
            return Ok(None);
        }
        self.nested(t, |p| {
            p.pos = t.end;
            let index = p.pratt(0)?;
            p.expect("]", Expected::CloseBracket)?;
            Ok(Some(Box::new(index)))
        })
    }

    // ---- expressions --------------------------------------------------------------------

    /// A whole expression (its operators are counted against [`MAX_OPERATORS`]).
    fn expr(&mut self) -> PResult<Expr> {
        if self.depth == 0 {
            self.operators = 0;
        }
        self.pratt(0)
    }

    /// One nesting level (opened by the token `opener`), refused past [`MAX_NESTING`].
    fn nested<T>(&mut self, opener: Token, f: impl FnOnce(&mut Self) -> PResult<T>) -> PResult<T> {
        if self.depth >= MAX_NESTING {
            return Err(self.fail(SyntaxError::ExpressionTooDeep, opener.start, opener.end));
        }
        self.depth += 1;
        let result = f(self);
        self.depth -= 1;
        result
    }

    /// Operators and their binding powers: `+ -` 10 (left), `* /` 20 (left), prefix
    /// `- +` 30, `^` 40 (right), so `-a^2` is `-(a^2)` and `2^-1` is `2^(-1)`.
    fn pratt(&mut self, min: u32) -> PResult<Expr> {
        let mut lhs = self.prefix()?;
        loop {
            let t = self.peek();
            if t.kind != Tok::Punct {
                break;
            }
            let (op, power) = match self.lx.b[t.start] {
                b'+' => (BinaryOp::Add, 10),
                b'-' => (BinaryOp::Sub, 10),
                b'*' => (BinaryOp::Mul, 20),
                b'/' => (BinaryOp::Div, 20),
                b'^' => (BinaryOp::Pow, 40),
                _ => break,
            };
            if min >= power {
                break;
            }
            self.operators += 1;
            if self.operators > MAX_OPERATORS {
                return Err(self.fail(SyntaxError::TooManyOperators, t.start, t.end));
            }
            self.pos = t.end;
            let rhs = if op == BinaryOp::Pow {
                self.nested(t, |p| p.pratt(power - 1))?
            } else {
                self.pratt(power)?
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
        Ok(lhs)
    }

    /// A prefix sign and its operand, or a primary.
    fn prefix(&mut self) -> PResult<Expr> {
        let t = self.peek();
        let op = if self.is_punct(t, "-") {
            UnaryOp::Neg
        } else if self.is_punct(t, "+") {
            UnaryOp::Plus
        } else {
            return self.primary();
        };
        self.nested(t, |p| {
            p.pos = t.end;
            let operand = p.pratt(29)?;
            Ok(Expr {
                span: p.span(t.start, t.end).to(operand.span),
                kind: ExprKind::Unary {
                    op,
                    operand: Box::new(operand),
                },
            })
        })
    }

    /// A number (with its unit), a call, a path or a parenthesised expression (whose span
    /// is its content's).
    fn primary(&mut self) -> PResult<Expr> {
        let t = self.peek();
        match t.kind {
            Tok::Number => self.quantity(t),
            Tok::Ident => self.call_or_path(t),
            Tok::Punct if self.is_punct(t, "(") => self.nested(t, |p| {
                p.pos = t.end;
                let inner = p.pratt(0)?;
                p.expect(")", Expected::CloseParen)?;
                Ok(inner)
            }),
            _ => Err(self.fail_at(t, Expected::Expression)),
        }
    }

    /// `NUMBER [UNIT]`, the unit after optional trivia and without spaces inside.
    fn quantity(&mut self, t: Token) -> PResult<Expr> {
        let value: f64 = self.lx.src[t.start..t.end]
            .parse()
            .map_err(|_| self.fail(SyntaxError::NumberOutOfRange, t.start, t.end))?;
        if !value.is_finite() {
            return Err(self.fail(SyntaxError::NumberOutOfRange, t.start, t.end));
        }
        self.pos = t.end;
        let unit = self.unit(self.lx.skip_trivia(t.end))?;
        if let Some(unit) = &unit {
            self.pos = unit.span.end as usize;
        }
        Ok(Expr {
            kind: ExprKind::Number { value, unit },
            span: self.span(t.start, self.pos),
        })
    }

    /// `FACTOR ((* | /) FACTOR)*` at `start`, no trivia inside; an operator not followed by
    /// a factor is left out (`2 kg*(x)` multiplies by `x`).
    fn unit(&mut self, start: usize) -> PResult<Option<Box<Spanned<Unit>>>> {
        let Some((first, mut end)) = self.unit_factor(start, 1)? else {
            return Ok(None);
        };
        let mut factors = vec![first];
        loop {
            let sign = match self.lx.at(end) {
                b'*' => 1,
                b'/' => -1,
                _ => break,
            };
            match self.unit_factor(end + 1, sign)? {
                Some((factor, factor_end)) => {
                    factors.push(factor);
                    end = factor_end;
                }
                None => break,
            }
        }
        Ok(Some(Box::new(Spanned::new(
            Unit { factors },
            self.span(start, end),
        ))))
    }

    /// `NAME [^ [-]DIGITS]` at `start` (not a word reserved after numbers), its power
    /// negated after `/`, and its end.
    fn unit_factor(&mut self, start: usize, sign: i32) -> PResult<Option<(UnitFactor, usize)>> {
        let Some(name_end) = self.lx.ident_end(start) else {
            return Ok(None);
        };
        if is_reserved_after_number(&self.lx.src[start..name_end]) {
            return Ok(None);
        }
        let mut end = name_end;
        let mut power = 1;
        if self.lx.at(end) == b'^' {
            // Without digits, `^` is an operator (`1 m^x`).
            let digits_start = end + 1 + usize::from(self.lx.at(end + 1) == b'-');
            let mut digits_end = digits_start;
            while self.lx.at(digits_end).is_ascii_digit() {
                digits_end += 1;
            }
            if digits_end > digits_start {
                // The power as written, saturated to `i32`: whether it is in range is
                // the model's one rule on unit powers (`qcar_model::units`), not syntax.
                power = self.lx.src[digits_start..digits_end]
                    .parse::<i64>()
                    .map_or(i32::MAX, |p| p.min(i64::from(i32::MAX)) as i32);
                if digits_start > end + 1 {
                    power = -power;
                }
                end = digits_end;
            }
        }
        let name = Ident::new(&self.lx.src[start..name_end], self.span(start, name_end));
        Ok(Some((
            UnitFactor {
                name,
                power: sign * power,
            },
            end,
        )))
    }

    /// `NAME(ARGS)`, or a path `a`, `car.z`, `tire.m[1]`. A segment without an index may
    /// be followed by trivia before its `.` (the grammar always allowed `m .n`); after a
    /// `.` the next name follows at once.
    fn call_or_path(&mut self, t: Token) -> PResult<Expr> {
        let start = t.start;
        let after = self.lx.skip_trivia(t.end);
        let next = self.lx.token(after);
        if self.is_punct(next, "(") {
            let func = self.ident()?;
            let args = self.nested(next, |p| p.list(true, Self::expr))?;
            return Ok(Expr {
                kind: ExprKind::Call {
                    func,
                    args: args.into_boxed_slice(),
                },
                span: self.span(start, self.pos),
            });
        }
        let mut segments = smallvec::SmallVec::new();
        loop {
            let name = self.ident()?;
            let index = self.index()?;
            let dot = if index.is_some() {
                self.pos
            } else {
                self.lx.skip_trivia(self.pos)
            };
            segments.push(Segment { name, index });
            if self.lx.at(dot) == b'.' && is_ident_start(self.lx.at(dot + 1)) {
                self.pos = dot + 1;
            } else {
                break;
            }
        }
        Ok(Expr {
            kind: ExprKind::Path(Path { segments }),
            span: self.span(start, self.pos),
        })
    }
}

#[cfg(test)]
mod tests;
