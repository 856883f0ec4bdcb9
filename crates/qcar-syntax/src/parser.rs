//! `&str -> SourceFile`: the pest grammar in `qcar.pest`, and the lowering of its parse
//! tree into the AST. A syntax error comes back as a [`Diagnostic`] with the span and
//! the expected tokens in words.

use crate::ast::*;
use crate::diagnostic::Diagnostic;
use crate::span::{FileId, Span, Spanned};
use pest::Parser as _;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::OnceLock;

#[derive(pest_derive::Parser)]
#[grammar = "qcar.pest"]
struct QcarParser;

/// Nesting deeper than this (parentheses, brackets, braces, unary signs) is refused before
/// parsing, so that no input can overflow the parser's stack.
pub const MAX_NESTING: usize = 256;

/// More operators than this on one line are refused (each deepens the expression tree).
pub const MAX_OPERATORS: usize = 4096;

/// Parses a whole `.qcar` file.
///
/// On a syntax error the file is parsed again statement by statement, so that every
/// statement with a syntax error gets its own diagnostic, not just the first one.
pub fn parse(source: &str, file: FileId) -> Result<SourceFile, Vec<Diagnostic>> {
    check_nesting(source, file).map_err(|d| vec![d])?;
    // The hand-written parser handles the common valid files, exactly as pest would
    // (a large one in parts, on several threads); anything else (and every syntax error)
    // goes on to pest.
    let fast_part = |start, end| crate::fast::parse_fast_range(source, file, start, end);
    if let Some(stmts) = parse_in_parts(source, PARALLEL_PARSE_BYTES, fast_part)
        .or_else(|| crate::fast::parse_fast(source, file))
    {
        return Ok(SourceFile { stmts });
    }
    // pest's detailed error tracking (the expected tokens at the farthest position) costs
    // about half the parse, so a file is parsed without it, and parsed again with it only
    // when there is a syntax error to explain.
    pest::set_error_detail(false);
    let pest = |start, end| pest_part(source, file, start, end);
    if let Some(stmts) = parse_in_parts(source, PARALLEL_PARSE_BYTES, pest) {
        return Ok(SourceFile { stmts });
    }
    parse_whole(source, file)
}

/// Parses the file in one piece (and explains its syntax errors).
pub(crate) fn parse_whole(source: &str, file: FileId) -> Result<SourceFile, Vec<Diagnostic>> {
    let mut pairs = match QcarParser::parse(Rule::file, source) {
        Ok(pairs) => pairs,
        Err(_) => {
            pest::set_error_detail(true);
            let e = QcarParser::parse(Rule::file, source)
                .expect_err("the same text fails the same way");
            let first = syntax_error(e, source, file);
            return Err(recover_errors(source, file).unwrap_or_else(|| vec![first]));
        }
    };
    let file_pair = pairs.next().expect("the file rule always yields one pair");
    let lower = Lower { file, offset: 0 };
    let stmts = file_pair
        .into_inner()
        .filter(|p| p.as_rule() != Rule::EOI)
        .map(|p| lower.stmt(p))
        .collect::<Result<_, _>>()
        .map_err(|d| vec![d])?;
    Ok(SourceFile { stmts })
}

/// The statements as pest parses and lowers them, or `None` on a syntax error (not
/// explained): the reference that the fast path's tests compare it with.
#[cfg(test)]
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

/// Files at least this long are parsed in parts, one thread each.
const PARALLEL_PARSE_BYTES: usize = 1 << 20;

/// A file of at least `min_bytes` parsed as consecutive runs of whole statements on
/// several threads by `part(start, end)` (a run of statements is itself a file, and the
/// file is their concatenation at line breaks), with spans in the whole file. `None` for
/// a small file, and whenever any part fails: the caller then parses the whole file.
fn parse_in_parts(
    source: &str,
    min_bytes: usize,
    part: impl Fn(usize, usize) -> Option<Vec<Stmt>> + Sync,
) -> Option<Vec<Stmt>> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(8);
    if source.len() < min_bytes || threads < 2 {
        return None;
    }
    // Cut after a statement's line break near each multiple of len / threads.
    let chunks = statement_chunks(source);
    let target = source.len().div_ceil(threads);
    let mut cuts = vec![0];
    for &(_, end) in &chunks {
        if end < source.len() && end + 1 - cuts[cuts.len() - 1] >= target {
            cuts.push(end + 1);
        }
    }
    cuts.push(source.len());
    let parts: Vec<(usize, usize)> = cuts.windows(2).map(|w| (w[0], w[1])).collect();
    let part = &part;
    let results: Vec<Option<Vec<Stmt>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = parts
            .iter()
            .map(|&(start, end)| scope.spawn(move || part(start, end)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().ok().flatten())
            .collect()
    });
    let mut stmts = Vec::with_capacity(results.iter().flatten().map(Vec::len).sum());
    for part in results {
        stmts.extend(part?);
    }
    Some(stmts)
}

/// A part of a file parsed by pest, its spans shifted to the whole file.
fn pest_part(source: &str, file: FileId, start: usize, end: usize) -> Option<Vec<Stmt>> {
    let text = &source[start..end];
    let mut pairs = QcarParser::parse(Rule::file, text).ok()?;
    let lower = Lower {
        file,
        offset: start,
    };
    pairs
        .next()?
        .into_inner()
        .filter(|p| p.as_rule() != Rule::EOI)
        .map(|p| lower.stmt(p).ok())
        .collect::<Option<Vec<_>>>()
}

/// At most this many syntax errors are reported for one file.
const MAX_SYNTAX_ERRORS: usize = 50;

/// Parses each statement on its own and collects the syntax errors, with spans in the
/// whole file. `None` if every statement parses alone (the error is between them).
fn recover_errors(source: &str, file: FileId) -> Option<Vec<Diagnostic>> {
    let mut errors = Vec::new();
    for (start, end) in statement_chunks(source) {
        let chunk = &source[start..end];
        if let Err(e) = QcarParser::parse(Rule::file, chunk) {
            let mut d = syntax_error(e, chunk, file);
            if let Some(span) = &mut d.span {
                span.start += start as u32;
                span.end += start as u32;
            }
            errors.push(d);
            if errors.len() == MAX_SYNTAX_ERRORS {
                break;
            }
        }
    }
    (!errors.is_empty()).then_some(errors)
}

/// Byte ranges of the statements: lines, joined where a `\` continues them or a
/// bracket or brace is still open (a `case` block spans lines).
fn statement_chunks(source: &str) -> Vec<(usize, usize)> {
    let bytes = source.as_bytes();
    let mut chunks = Vec::new();
    let (mut start, mut depth, mut in_comment, mut in_string) = (0, 0i64, false, false);
    for (i, &b) in bytes.iter().enumerate() {
        match b {
            b'\n' => {
                in_comment = false;
                in_string = false;
                let continued = i > 0 && bytes[i - 1] == b'\\'
                    || (i > 1 && bytes[i - 1] == b'\r' && bytes[i - 2] == b'\\');
                if depth <= 0 && !continued {
                    chunks.push((start, i));
                    start = i + 1;
                    depth = 0;
                }
            }
            _ if in_comment => {}
            b'"' => in_string = !in_string,
            _ if in_string => {}
            b'#' => in_comment = true,
            b'{' => depth += 1,
            b'}' => depth -= 1,
            _ => {}
        }
    }
    chunks.push((start, source.len()));
    chunks
}

/// Parses a lone expression, as given to `--set NAME=EXPR` on the command line.
pub fn parse_expr(source: &str, file: FileId) -> Result<Expr, Diagnostic> {
    check_nesting(source, file)?;
    pest::set_error_detail(true);
    // Parse `param _ = EXPR` so the expression grammar is exactly the file's.
    let wrapped = format!("param _ = {source}");
    let offset = "param _ = ".len();
    let shift = |d: Diagnostic| shift_diagnostic(d, offset);
    let mut pairs = QcarParser::parse(Rule::file, &wrapped)
        .map_err(|e| shift(syntax_error(e, &wrapped, file)))?;
    let file_pair = pairs.next().expect("the file rule always yields one pair");
    let stmts: Vec<_> = file_pair
        .into_inner()
        .filter(|p| p.as_rule() != Rule::EOI)
        .collect();
    if stmts.len() != 1 {
        return Err(Diagnostic::error(
            Span::new(file, 0, source.len()),
            "expected one expression",
        ));
    }
    let lower = Lower { file, offset: 0 };
    let stmt = lower
        .stmt(stmts.into_iter().next().unwrap())
        .map_err(shift)?;
    match stmt.kind {
        StmtKind::Param { mut value, .. } => {
            shift_expr(&mut value, offset);
            Ok(value)
        }
        _ => unreachable!("a param statement was parsed"),
    }
}

fn shift_diagnostic(mut d: Diagnostic, offset: usize) -> Diagnostic {
    if let Some(span) = &mut d.span {
        span.start = span.start.saturating_sub(offset as u32);
        span.end = span.end.saturating_sub(offset as u32);
    }
    d
}

fn shift_span(span: &mut Span, offset: usize) {
    span.start -= offset as u32;
    span.end -= offset as u32;
}

fn shift_expr(expr: &mut Expr, offset: usize) {
    shift_span(&mut expr.span, offset);
    match &mut expr.kind {
        ExprKind::Number { unit, .. } => {
            if let Some(unit) = unit {
                shift_span(&mut unit.span, offset);
                for f in &mut unit.node.factors {
                    shift_span(&mut f.name.span, offset);
                }
            }
        }
        ExprKind::Path(path) => {
            for seg in &mut path.segments {
                shift_span(&mut seg.name.span, offset);
                if let Some(index) = &mut seg.index {
                    shift_expr(index, offset);
                }
            }
        }
        ExprKind::Call { func, args } => {
            shift_span(&mut func.span, offset);
            args.iter_mut().for_each(|a| shift_expr(a, offset));
        }
        ExprKind::Unary { operand, .. } => shift_expr(operand, offset),
        ExprKind::Binary { lhs, rhs, .. } => {
            shift_expr(lhs, offset);
            shift_expr(rhs, offset);
        }
    }
}

/// Refuses inputs nested deeper than [`MAX_NESTING`], with the span of the first opener
/// past the limit.
pub(crate) fn check_nesting(source: &str, file: FileId) -> Result<(), Diagnostic> {
    let mut depth = 0usize;
    let mut signs = 0usize;
    // Operators on one line: a chain `1 + 1 + ...` is as deep a tree as its length.
    let mut operators = 0usize;
    let mut in_comment = false;
    let bytes = source.as_bytes();
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'\n' && !(i > 0 && bytes[i - 1] == b'\\') {
            operators = 0;
        }
        if in_comment {
            in_comment = b != b'\n';
            continue;
        }
        if matches!(b, b'+' | b'-' | b'*' | b'/' | b'^') {
            operators += 1;
            if operators > MAX_OPERATORS {
                return Err(Diagnostic::error(
                    Span::new(file, i, i + 1),
                    format!("more than {MAX_OPERATORS} operators on one line"),
                )
                .with_hint("split the expression with `let` statements"));
            }
        }
        match b {
            b'#' => in_comment = true,
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        signs = match b {
            b'-' | b'+' => signs + 1,
            b' ' | b'\t' => signs,
            _ => 0,
        };
        if depth > MAX_NESTING || signs > MAX_NESTING {
            return Err(Diagnostic::error(
                Span::new(file, i, i + 1),
                format!("expression nested more than {MAX_NESTING} levels deep"),
            )
            .with_hint("split the expression with `let` statements"));
        }
    }
    Ok(())
}

/// The statement keywords, for "unknown statement" suggestions.
const STATEMENTS: &[&str] = &[
    "model",
    "param",
    "let",
    "input",
    "force",
    "node",
    "mass",
    "point",
    "spring",
    "damper",
    "inerter",
    "lever",
    "output",
    "sweep",
    "case",
    "import",
    "component",
    "use",
    "for",
];

fn syntax_error(error: pest::error::Error<Rule>, source: &str, file: FileId) -> Diagnostic {
    use pest::error::{ErrorVariant, InputLocation};
    let (start, end) = match error.location {
        InputLocation::Pos(p) => (p, p),
        InputLocation::Span((s, e)) => (s, e),
    };
    // An opening quote with no closing one on its line.
    let line_start = source[..start.min(source.len())]
        .rfind('\n')
        .map_or(0, |i| i + 1);
    let line_end = source[line_start..]
        .find('\n')
        .map_or(source.len(), |i| line_start + i);
    let line = &source[line_start..line_end];
    let code = line.split('#').next().unwrap_or("");
    if code.matches('"').count() % 2 == 1 {
        let quote = line_start + code.rfind('"').unwrap_or(0);
        return Diagnostic::error(Span::new(file, quote, line_end), "unterminated string")
            .with_hint("close the string with `\"` on the same line");
    }
    // A line that starts with a word that is no statement keyword.
    let rest = &source[start.min(source.len())..];
    let word_len = rest
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(rest.len());
    let at_line_start = source[..start.min(source.len())]
        .trim_end_matches([' ', '\t'])
        .ends_with('\n')
        || source[..start.min(source.len())].trim().is_empty();
    if word_len > 0
        && at_line_start
        && rest.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
    {
        let word = &rest[..word_len];
        if !STATEMENTS.contains(&word) {
            let d = Diagnostic::error(
                Span::new(file, start, start + word_len),
                format!("unknown statement `{word}`"),
            );
            return match crate::suggest(word, STATEMENTS.iter().copied()) {
                Some(s) => d.with_hint(format!("did you mean `{s}`?")),
                None => d.with_hint(format!(
                    "a statement starts with one of: {}",
                    STATEMENTS.join(", ")
                )),
            };
        }
    }
    // pest's detailed attempts know the farthest position reached and the literal tokens
    // expected there (`=`, `)`, `..`), which its rule-level error does not.
    if let Some(attempts) = error.parse_attempts()
        && attempts.max_position >= start
    {
        let mut words: Vec<String> = attempts
            .expected_tokens()
            .iter()
            .map(|t| t.to_string())
            .filter(|t| !t.trim().is_empty() && !t.starts_with('[') && !t.starts_with('^'))
            .map(|t| format!("`{t}`"))
            .collect();
        for stack in &attempts.call_stacks {
            let rule = stack.deepest.get_rule().copied().or(stack.parent);
            if let Some(w) = rule.and_then(rule_words) {
                words.push(w.to_string());
            }
        }
        words.sort_unstable();
        words.dedup();
        // The words a newline or a comment could continue with are noise here.
        words.retain(|w| {
            !matches!(
                w.as_str(),
                "`\\n`" | "`\\r\\n`" | "`\r`" | "`#`" | "`\\`" | "`;`"
            )
        });
        // Character ranges are the insides of names and numbers; signs, `(` and `.` the
        // start of an expression; arithmetic symbols are "an operator".
        words.retain(|w| !(w.len() == 6 && w[1..].contains("..")));
        let has_expression = words.iter().any(|w| w == "an expression");
        for w in &mut words {
            if matches!(w.as_str(), "`*`" | "`/`" | "`^`")
                || (!has_expression && matches!(w.as_str(), "`+`" | "`-`"))
            {
                *w = "an operator".into();
            }
        }
        if has_expression {
            words.retain(|w| !matches!(w.as_str(), "`(`" | "`+`" | "`-`" | "`.`"));
        }
        words.retain(|w| w != "`.`" && w != "`_`");
        words.sort_unstable();
        words.dedup();
        if words.len() > 1 {
            words.retain(|w| w != "a statement" && w != "end of file");
        }
        if !words.is_empty() {
            let at = attempts.max_position;
            return Diagnostic::error(Span::new(file, at, at), expected(&words));
        }
    }
    let message = match &error.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            let mut words: Vec<String> = positives
                .iter()
                .filter_map(|r| rule_words(*r))
                .map(str::to_string)
                .collect();
            words.sort_unstable();
            words.dedup();
            expected(&words)
        }
        ErrorVariant::CustomError { message } => message.clone(),
    };
    Diagnostic::error(Span::new(file, start, end.max(start)), message)
}

fn expected(words: &[String]) -> String {
    match words {
        [] => "syntax error".to_string(),
        [one] => format!("expected {one}"),
        many => {
            let (last, rest) = many.split_last().unwrap();
            format!("expected {} or {}", rest.join(", "), last)
        }
    }
}

/// Pest rule names in words, for "expected ..." messages.
fn rule_words(rule: Rule) -> Option<&'static str> {
    Some(match rule {
        Rule::EOI => "end of file",
        Rule::ident | Rule::path | Rule::segment => "a name",
        Rule::string | Rule::string_body => "a string",
        Rule::expr | Rule::quantity | Rule::number | Rule::call | Rule::neg | Rule::pos => {
            "an expression"
        }
        Rule::unit | Rule::unit_factor => "a unit",
        Rule::unit_op => "`*` or `/`",
        Rule::unit_power => "a power",
        Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow => "an operator",
        Rule::element_kind | Rule::spring | Rule::damper | Rule::inerter | Rule::lever => {
            "a statement"
        }
        Rule::model_stmt
        | Rule::param_stmt
        | Rule::let_stmt
        | Rule::input_stmt
        | Rule::force_stmt
        | Rule::node_stmt
        | Rule::mass_stmt
        | Rule::point_stmt
        | Rule::element_stmt
        | Rule::output_stmt
        | Rule::sweep_stmt
        | Rule::case_stmt
        | Rule::kw_model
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
        | Rule::import_stmt
        | Rule::component_stmt
        | Rule::use_stmt
        | Rule::for_stmt
        | Rule::kw_import
        | Rule::kw_component
        | Rule::kw_use
        | Rule::kw_for => "a statement",
        Rule::kw_in => "`in`",
        Rule::decl_name => "a name",
        Rule::block => "`{`",
        Rule::kw_at => "`at`",
        Rule::kw_points => "`points`",
        Rule::spacing | Rule::log | Rule::lin => "`log` or `lin`",
        Rule::terminals => "`(` and the element's terminals",
        Rule::args | Rule::arg => "an argument `name = value`",
        _ => return None,
    })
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
        Ident {
            text: pair.as_str().to_string(),
            span: self.span(&pair),
        }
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
                StmtKind::Mass { name, value, at }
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
                    from,
                    to,
                    points,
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
                    from,
                    to,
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
                let unit = inner.next().map(|u| self.unit(u));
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
        let mut sign = 1;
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
                        power: sign * power,
                    });
                }
                _ => {}
            }
        }
        Spanned::new(Unit { factors }, span)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_large_file_parsed_in_parts_is_the_file_parsed_whole() {
        let mut text = String::from("model big \"in parts\"\ninput road # the base\n");
        let mut k = 0;
        while text.len() < 20_000 {
            text.push_str(&format!(
                "mass m{k} = 0.01 kg; spring s{k} (road, m{k}) k = 2 kN/m, \\\n  loss = 0.1\n\
                 case c{k} {{\n  k0 = 1\n}}\n"
            ));
            k += 1;
        }
        pest::set_error_detail(false);
        let whole = parse_whole(&text, FileId::MAIN).unwrap();
        let (file, text_ref) = (FileId::MAIN, &text);
        let pest = |start, end| pest_part(text_ref, file, start, end);
        let fast = |start, end| crate::fast::parse_fast_range(text_ref, file, start, end);
        let Some(by_pest) = parse_in_parts(&text, 0, pest) else {
            // One core: nothing to compare.
            return;
        };
        let by_fast = parse_in_parts(&text, 0, fast).expect("the fast path takes every part");
        assert_eq!(by_pest, whole.stmts);
        assert_eq!(by_fast, whole.stmts);
        // A syntax error in a part sends the caller to the whole-file parse.
        text.push_str("spring broken (road m0) k = 1\n");
        let text_ref = &text;
        let pest = |start, end| pest_part(text_ref, file, start, end);
        let fast = |start, end| crate::fast::parse_fast_range(text_ref, file, start, end);
        assert!(parse_in_parts(&text, 0, pest).is_none());
        assert!(parse_in_parts(&text, 0, fast).is_none());
    }

    fn parse_ok(src: &str) -> SourceFile {
        parse(src, FileId::MAIN).unwrap_or_else(|d| panic!("{src}: {d:?}"))
    }

    #[test]
    fn units_bind_to_numbers_without_spaces_inside() {
        let file = parse_ok("let x = 2.2 kN*s/m\nlet y = 1.2 m * z\nlet w = 2100 kg*m^2");
        let unit = |i: usize| match &file.stmts[i].kind {
            StmtKind::Let { value, .. } => value.clone(),
            _ => unreachable!(),
        };
        let ExprKind::Number {
            value,
            unit: Some(u),
        } = unit(0).kind
        else {
            panic!()
        };
        assert_eq!(value, 2.2);
        let factors: Vec<(&str, i32)> = u
            .node
            .factors
            .iter()
            .map(|f| (f.name.text.as_str(), f.power))
            .collect();
        assert_eq!(factors, [("kN", 1), ("s", 1), ("m", -1)]);
        // `1.2 m * z` is (1.2 m) * z.
        let ExprKind::Binary {
            op: BinaryOp::Mul,
            lhs,
            ..
        } = unit(1).kind
        else {
            panic!()
        };
        assert!(matches!(lhs.kind, ExprKind::Number { unit: Some(_), .. }));
        let ExprKind::Number { unit: Some(u), .. } = unit(2).kind else {
            panic!()
        };
        assert_eq!(u.node.factors[1].power, 2);
    }

    #[test]
    fn the_languages_statement_forms_parse() {
        let src = "model m \"desc\"\nparam a = 1\nlet b = -a^2 + 3*(a - 1)\ninput y\nforce F at x\nnode n\n\
                   mass x = 2 kg\nmass e = 1 kg at 2*x - n\npoint p = x - y\nspring s (x, y) k = 1, loss = 0.1\n\
                   damper d (x) c = 1\ninerter i (x, ground) b = 1\nlever l (y, x) ratio = 3, mass = 1 g\n\
                   output o = vel(x)\nsweep 0.1 Hz .. 1 kHz, 200 points, lin\ncase c { a = 2,\n  b = 3 }\n";
        let file = parse_ok(src);
        assert_eq!(file.stmts.len(), 16);
        let StmtKind::Sweep { spacing, .. } = &file.stmts[14].kind else {
            panic!()
        };
        assert_eq!(spacing.as_ref().unwrap().node, Spacing::Lin);
        let StmtKind::Case { overrides, .. } = &file.stmts[15].kind else {
            panic!()
        };
        assert_eq!(overrides.len(), 2);
    }

    #[test]
    fn power_binds_tighter_than_unary_minus() {
        let file = parse_ok("let b = -a^2");
        let StmtKind::Let { value, .. } = &file.stmts[0].kind else {
            panic!()
        };
        assert!(matches!(
            value.kind,
            ExprKind::Unary {
                op: UnaryOp::Neg,
                ..
            }
        ));
    }

    #[test]
    fn syntax_errors_say_what_was_expected_and_where() {
        let err = &parse("param a 1", FileId::MAIN).unwrap_err()[0];
        assert_eq!(err.span.unwrap().start, 8);
        assert!(err.message.contains("expected"), "{}", err.message);
        let err = &parse("model m \"unterminated\n", FileId::MAIN).unwrap_err()[0];
        assert_eq!(err.message, "unterminated string");
        assert_eq!(err.span.unwrap().start, 8);
    }

    #[test]
    fn every_statement_with_a_syntax_error_is_reported() {
        let src =
            "param a 1\nmass x = 2 kg\nspring s (x k = 1\ncase c {\n  a = 2,\n  b = \n}\nfoo bar\n";
        let errors = parse(src, FileId::MAIN).unwrap_err();
        let lines: Vec<usize> = errors
            .iter()
            .map(|d| crate::line_col(src, d.span.unwrap().start as usize).0)
            .collect();
        assert_eq!(lines, [1, 3, 6, 8], "{errors:?}");
    }

    #[test]
    fn deep_nesting_is_refused_not_overflowed() {
        let src = format!("let a = {}1{}", "(".repeat(100_000), ")".repeat(100_000));
        let err = &parse(&src, FileId::MAIN).unwrap_err()[0];
        assert!(err.message.contains("nested"), "{}", err.message);
        let src = format!("let a = {}1", "-".repeat(100_000));
        assert!(parse(&src, FileId::MAIN).is_err());
    }

    #[test]
    fn command_line_expressions_keep_their_own_offsets() {
        let e = parse_expr("0.5 kg", FileId::COMMAND_LINE).unwrap();
        assert_eq!((e.span.start, e.span.end), (0, 6));
        assert!(parse_expr("1 +", FileId::COMMAND_LINE).is_err());
        assert!(parse_expr("1\nmass x = 1", FileId::COMMAND_LINE).is_err());
    }
}
