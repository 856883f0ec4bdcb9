//! The parser against the pest grammar (the oracle, `src/oracle`) on every model, every
//! documentation block and inline test model of the workspace, on tricky snippets and on
//! thousands of random statements and token soups; then its errors, its recovery and its
//! limits.
//!
//! The property: where pest accepts a text, `parse` reports no error and gives exactly
//! pest's tree, once pest's spans are trimmed of the trailing trivia pest keeps in them
//! (pest's span of `1  # c` is the whole text; ours is `1`). The only texts pest accepts
//! and we refuse are numbers that cannot be represented (`1e999`), which pest's lowering
//! silently made infinite; a unit power pest made 1 (`N/m^99999999999`) we keep, saturated. Where pest rejects a text, `parse` reports an error
//! (except for a leading byte order mark, which we accept). `parse` never panics.

use super::{
    MAX_NESTING, PARALLEL_PARSE_BYTES, parse, parse_expr, parse_in_parts, parse_serial,
    parse_stubbed, reparse_statement,
};
use crate::ast::*;
use crate::lexer::Lexer;
use crate::oracle::parse_with_pest;
use crate::span::{FileId, Span};
use std::path::{Path, PathBuf};

/// Not `FileId::MAIN`, so that a span built with the wrong file would show.
const FILE: FileId = FileId(7);

/// Errors the parser reports on text pest accepts: values pest's lowering changed.
fn is_value_error(message: &str) -> bool {
    message == "number too large"
}

/// Errors that mean our limits refused the text: pest is not asked (it would recurse).
fn is_limit_error(message: &str) -> bool {
    message.contains("nested more than") || message.contains("operators in one expression")
}

/// pest's tree with every span trimmed to the end of its last token.
fn pest(source: &str) -> Option<Vec<Stmt>> {
    let mut stmts = parse_with_pest(source, FILE)?;
    let lx = Lexer::new(source);
    for s in &mut stmts {
        trim_stmt(s, &lx);
    }
    Some(stmts)
}

fn trim(span: &mut Span, lx: &Lexer<'_>) {
    let (mut pos, end) = (span.start as usize, span.end as usize);
    let mut last = pos;
    loop {
        let i = lx.skip_trivia(pos);
        if i >= end {
            break;
        }
        let t = lx.token(i);
        if t.end > end {
            break;
        }
        last = t.end;
        pos = t.end;
    }
    span.end = last as u32;
}

fn trim_ident(i: &mut Ident, lx: &Lexer<'_>) {
    trim(&mut i.span, lx);
}

fn trim_decl(d: &mut DeclName, lx: &Lexer<'_>) {
    trim_ident(&mut d.ident, lx);
    if let Some(e) = &mut d.index {
        trim_expr(e, lx);
    }
}

fn trim_args(args: &mut [Arg], lx: &Lexer<'_>) {
    for a in args {
        trim_ident(&mut a.name, lx);
        trim_expr(&mut a.value, lx);
    }
}

fn trim_expr(e: &mut Expr, lx: &Lexer<'_>) {
    trim(&mut e.span, lx);
    match &mut e.kind {
        ExprKind::Number { unit, .. } => {
            if let Some(u) = unit {
                trim(&mut u.span, lx);
                for f in &mut u.node.factors {
                    trim_ident(&mut f.name, lx);
                }
            }
        }
        ExprKind::Path(p) => {
            for s in &mut p.segments {
                trim_ident(&mut s.name, lx);
                if let Some(i) = &mut s.index {
                    trim_expr(i, lx);
                }
            }
        }
        ExprKind::Call { func, args } => {
            trim_ident(func, lx);
            args.iter_mut().for_each(|a| trim_expr(a, lx));
        }
        ExprKind::Unary { operand, .. } => trim_expr(operand, lx),
        ExprKind::Binary { lhs, rhs, .. } => {
            trim_expr(lhs, lx);
            trim_expr(rhs, lx);
        }
    }
}

fn trim_stmt(s: &mut Stmt, lx: &Lexer<'_>) {
    trim(&mut s.span, lx);
    match &mut s.kind {
        StmtKind::Model { name, description } => {
            trim_ident(name, lx);
            if let Some(d) = description {
                trim(&mut d.span, lx);
            }
        }
        StmtKind::Param { name, value } | StmtKind::Let { name, value } => {
            trim_ident(name, lx);
            trim_expr(value, lx);
        }
        StmtKind::Input { name, value } => {
            trim_decl(name, lx);
            if let Some(v) = value {
                trim_expr(v, lx);
            }
        }
        StmtKind::Node { name } => trim_decl(name, lx),
        StmtKind::Force { name, at } => {
            trim_decl(name, lx);
            trim_expr(at, lx);
        }
        StmtKind::Mass { name, value, at } => {
            trim_decl(name, lx);
            trim_expr(value, lx);
            if let Some(at) = at {
                trim_expr(at, lx);
            }
        }
        StmtKind::Point { name, form: value } | StmtKind::Output { name, value } => {
            trim_decl(name, lx);
            trim_expr(value, lx);
        }
        StmtKind::Element {
            kind,
            name,
            terminals,
            args,
        } => {
            trim(&mut kind.span, lx);
            trim_decl(name, lx);
            terminals.iter_mut().for_each(|e| trim_expr(e, lx));
            trim_args(args, lx);
        }
        StmtKind::Sweep {
            from,
            to,
            points,
            spacing,
        } => {
            trim_expr(from, lx);
            trim_expr(to, lx);
            trim_expr(points, lx);
            if let Some(s) = spacing {
                trim(&mut s.span, lx);
            }
        }
        StmtKind::Case { name, overrides } => {
            trim_ident(name, lx);
            trim_args(overrides, lx);
        }
        StmtKind::Import { path } => trim(&mut path.span, lx),
        StmtKind::Component {
            name,
            params,
            ports,
            body,
        } => {
            trim_ident(name, lx);
            for p in params {
                trim_ident(&mut p.name, lx);
                if let Some(d) = &mut p.default {
                    trim_expr(d, lx);
                }
            }
            ports.iter_mut().for_each(|p| trim_ident(p, lx));
            body.iter_mut().for_each(|s| trim_stmt(s, lx));
        }
        StmtKind::Use {
            component,
            name,
            args,
            ports,
        } => {
            trim_ident(component, lx);
            trim_decl(name, lx);
            trim_args(args, lx);
            ports.iter_mut().for_each(|e| trim_expr(e, lx));
        }
        StmtKind::For {
            var,
            from,
            to,
            body,
        } => {
            trim_ident(var, lx);
            trim_expr(from, lx);
            trim_expr(to, lx);
            body.iter_mut().for_each(|s| trim_stmt(s, lx));
        }
    }
}

/// Whether the text has a `^` followed by more digits than an `i32` holds.
fn has_power_beyond_i32(source: &str) -> bool {
    source.match_indices('^').any(|(i, _)| {
        let rest = source[i + 1..].trim_start_matches('-');
        rest.bytes().take_while(u8::is_ascii_digit).count() >= 10
    })
}

/// Checks the property on one text and says whether pest (and so the parser) accepts it.
fn agrees(source: &str) -> bool {
    let ours = parse(source, FILE);
    if ours.errors.iter().any(|d| is_limit_error(&d.message)) {
        return false;
    }
    match pest(source) {
        Some(pest) => {
            if ours.errors.is_empty() && has_power_beyond_i32(source) {
                // pest's lowering made such a power 1; ours keeps it (saturated) for the
                // model to refuse. The trees differ there by design.
                true
            } else if ours.errors.is_empty() {
                assert_eq!(
                    ours.file.stmts, pest,
                    "the parser and pest differ on {source:?}"
                );
                true
            } else {
                assert!(
                    ours.errors.iter().all(|d| is_value_error(&d.message)),
                    "the parser refuses what pest accepts: {source:?}\n{:?}",
                    ours.errors
                );
                false
            }
        }
        None => {
            if source.starts_with('\u{feff}') {
                return false;
            }
            assert!(
                !ours.errors.is_empty(),
                "the parser accepts what pest rejects: {source:?}\n{:?}",
                ours.file
            );
            false
        }
    }
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn files_under(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            if path.file_name().is_some_and(|n| n == "target") {
                continue;
            }
            files_under(&path, ext, out);
        } else if path.extension().is_some_and(|e| e == ext) {
            out.push(path);
        }
    }
}

/// The contents of the fenced code blocks of a Markdown file.
fn fenced_blocks(markdown: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            match current.take() {
                Some(block) => blocks.push(block),
                None => current = Some(String::new()),
            }
        } else if let Some(block) = &mut current {
            block.push_str(line.trim_start());
            block.push('\n');
        }
    }
    blocks
}

/// The string literals of a Rust file (roughly: the point is to find the models written
/// inline in tests, and any text at all is a fair test of the invariant).
fn string_literals(rust: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut chars = rust.chars().peekable();
    let mut prev = ' ';
    while let Some(c) = chars.next() {
        if c == '"' && prev != '\'' {
            let mut s = String::new();
            while let Some(c) = chars.next() {
                match c {
                    '"' => break,
                    '\\' => match chars.next() {
                        Some('n') => s.push('\n'),
                        Some('t') => s.push('\t'),
                        Some('r') => s.push('\r'),
                        Some('\n') => {
                            while chars.peek().is_some_and(|c| c.is_whitespace()) {
                                chars.next();
                            }
                        }
                        Some(other) => s.push(other),
                        None => break,
                    },
                    c => s.push(c),
                }
            }
            out.push(s);
            prev = '"';
        } else {
            prev = c;
        }
    }
    out
}

#[test]
fn every_model_in_the_workspace_parses_as_pest_parses_it() {
    let root = workspace();
    let mut qcar = Vec::new();
    for dir in ["models", "examples", "tests", "docs", "fuzz"] {
        files_under(&root.join(dir), "qcar", &mut qcar);
    }
    let (mut taken, mut valid) = (0, 0);
    for path in &qcar {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue; // not UTF-8: refused before parsing
        };
        // Past our nesting limits (tests/data/err/deep_nesting.qcar) pest is not asked;
        // a value pest's lowering changed (unit_power_out_of_range.qcar) is our error.
        let refused = parse(&text, FILE)
            .errors
            .iter()
            .any(|d| is_limit_error(&d.message) || is_value_error(&d.message));
        let pest_ok = !refused && pest(&text).is_some();
        let ours_ok = agrees(&text);
        valid += usize::from(pest_ok);
        taken += usize::from(ours_ok);
        assert_eq!(
            ours_ok,
            pest_ok,
            "the parser does not accept {}",
            path.display()
        );
    }
    assert!(
        valid >= 30,
        "only {valid} valid .qcar files found under {}",
        root.display()
    );
    assert_eq!(taken, valid);

    // Code blocks in the documentation and inline models in Rust sources: whatever pest
    // accepts there, the parser must accept with the same tree.
    let mut texts = Vec::new();
    let mut markdown = vec![root.join("README.md")];
    files_under(&root.join("docs"), "md", &mut markdown);
    for path in &markdown {
        texts.extend(fenced_blocks(
            &std::fs::read_to_string(path).unwrap_or_default(),
        ));
    }
    let doc_blocks = texts.len();
    let mut rust = Vec::new();
    for dir in ["tests", "crates", "examples", "fuzz"] {
        files_under(&root.join(dir), "rs", &mut rust);
    }
    for path in &rust {
        texts.extend(string_literals(
            &std::fs::read_to_string(path).unwrap_or_default(),
        ));
    }
    let mut inline_valid = 0;
    for text in &texts {
        let ours_ok = agrees(text);
        inline_valid += usize::from(ours_ok && text.trim().contains(' '));
    }
    assert!(
        doc_blocks > 10 && inline_valid > 50,
        "{doc_blocks} blocks, {inline_valid} inline models"
    );
}

/// Texts pest accepts, each with a detail where a careless parser would differ.
const VALID: &[&str] = &[
    "",
    "\n\n;;\n",
    "model m",
    "model m   ",
    "model m \"a description, with UTF-8: µ ±ω\"  # trailing",
    "model m\"x\"",
    "param a = 1",
    "param a = 1   ",
    "let a = 1 # a comment right after a number",
    "let a = 1 kg  # c",
    "let x = 2.2 kN*s/m\nlet y = 1.2 m * z\nlet w = 2100 kg*m^2",
    "let a = 2 kg*(x)",
    "let a = 2 kg*-x",
    "let a = 2 kg* x",
    "let a = 2kg",
    "let a = 454 kg",
    "let a = 1 m^x",
    "let a = m^x",
    "let a = 1 m^-2/s^3*kg",
    "let a = 1 m^ 2",
    "let a = 1e5 + 1E-3 + .5 + 0.25e+2 + 1e",
    "let a = 1e+x",
    "let a = 0x10",
    "let a = 2 massive",
    "mass x = 2 at y",
    "let a = 2 ratio_",
    "let a = -x^2",
    "let a = a^-b^c",
    "let a = 2^-1",
    "let a = - - + 3",
    "let a = -2 * -3 ^ -4 / +5 - -6",
    "let a = 1 - 2 - 3 + 4 * 5 / 6 / 7 ^ 8 ^ 9",
    "let a = ((1 + 2)) * (3)",
    "let a = ( 1 + 2 )",
    "let a = f(1, 2)",
    "let a = f (1 , 2 )  ",
    "let a = f()",
    "let a = sqrt(f(g(1), h ( x.y[2] )))",
    "let a = m [1]",
    "let a = m [ 1 + i ]  ",
    "let a = m.n[ 1 ].o",
    "let a = m .n",
    "let a = tire.m[i-1] * 2",
    "let a = mass + at + in + log",
    "let a = 1 \\\n + 2",
    "let a = 1 \\\r\n + 2",
    "let a = 1 \\\r + 2",
    "let a = 1 + \\\n 2 # comment \\\n",
    "param a = 1\r\nparam b = 2\r\n",
    "param a = 1\rparam b = 2",
    "param a = 1; param b = 2;;\n; param c = 3",
    "   \t param a = 1",
    "# only a comment",
    "# comment\n\n  # another\nparam a = 1 # here\n\n",
    "input y\ninput y[2]\ninput y [ 2 ]  \nnode n\nnode n[i]  ",
    "force F at x\nforce F[i] at x + 1",
    "mass x = 2 kg\nmass e = 1 kg at 2*x - n\nmass f = 1 at y\nmass g = 1 kg   \nmass h[i] = m_total / (n - 1)",
    "point p = x - y",
    "spring s (x, y) k = 1, loss = 0.1\ndamper d (x) c = 1\ninerter i (x, ground) b = 1",
    "lever l (y, x) ratio = 3, mass = 1 g",
    "spring s (x, y) k = 1 loss = 0.1",
    "spring s (x, y) k = 1 foo",
    "spring s(x,y)k=1,loss=0.1",
    "spring s (x, y)",
    "spring s (x, y)   # no arguments",
    "spring s[i] (m[i-1], m[i]) k = n * k_total, loss = loss",
    "output o = vel(x)\noutput p = force(s)",
    "sweep 0.1 Hz .. 1 kHz, 200 points, lin",
    "sweep 1..10, 20 points",
    "sweep 1 .. 10, n points  ",
    "sweep a..b, 20 points, log",
    "sweep 1.5..2.5e3, 2 points,log",
    "case c { a = 2,\n  b = 3 }",
    "case c {\n\n  a = 2\n\n  b = 3,\n}",
    "case c {}",
    "case c { , a = 1 ,, }",
    "import \"lib/tires.qcar\"",
    "component pair(k) (a, b) {\n  mass m = 1 kg\n  spring s (a, m) k = k\n  spring t (m, b) k = k\n}",
    "component c() () {}",
    "component c(n, m_total, k_total, loss = 0) (a, b) {\n    for i in 1 .. n-1 {\n        mass m[i] = m_total / (n - 1)\n    }\n}",
    "use chain tire (n = 3, loss = gamma) (road, wheel)",
    "use c x () ()",
    "use c x[i] (k = 1) (a[i], b)",
    "for i in 1 .. 3 {\n  mass q[i] = 1 kg\n}",
    "for i in 1..n {\n}",
    "for i in 1..n{mass m[i] = 1;mass n[i] = 2}",
    "for i in a.b .. c { }",
    "for i in 1e..n { }",
    "for i in 1 .. 2 { for j in 1 .. i { node n[i] } }",
];

/// Texts pest rejects: the parser must report an error.
const INVALID: &[&str] = &[
    "param a 1",
    "param a = ",
    "param a = 1 +",
    "param a = 1 + * 2",
    "let a = 1..2",
    "let a = 1.e5",
    "let a = m [1]  .x",
    "let a = m. n",
    "let a = f(1,)",
    "let a = f(1, 2",
    "let a = (1",
    "let a = 1)",
    "let a = 1 2",
    "let a = x y",
    "param a = 1 param b = 2",
    "massx = 1",
    "let a = 2 mass",
    "let a = 2 at",
    "mass x = 1 kg at",
    "mass x = 1 kg,",
    "spring s () k = 1",
    "spring s (x, y) k = 1,",
    "sweep 1 .. 2, 3 points,",
    "sweep 1 .. 2, 3 points, cubic",
    "case c { a = 1; b = 2 }",
    "case c { a = 1 b = 2 }",
    "case c { a = 1",
    "model m \"unterminated",
    "model m \"two\nlines\"",
    "import lib",
    "for i in 1 .. 2 { mass m = 1",
    "for i in 1 .. 2 { mass m = 1 }}",
    "}",
    "foo bar",
    "let a = 1 # comment \\\n + 2",
    "let a = 1 \\ + 2",
    "let a = é",
    "\u{feff}param a = 1",
    "let a = 1 m*",
];

#[test]
fn tricky_snippets_parse_as_pest_parses_them() {
    let mut wrong = Vec::new();
    for src in VALID {
        if pest(src).is_none() {
            wrong.push(format!("pest rejects {src:?}"));
        } else if !agrees(src) {
            wrong.push(format!("the parser does not accept {src:?}"));
        }
    }
    for src in INVALID {
        if pest(src).is_some() {
            wrong.push(format!("pest accepts {src:?}"));
        }
        assert!(!agrees(src), "the parser accepts {src:?}");
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// A small deterministic generator (xorshift64*), so the random test needs no crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }

    fn pick<'a>(&mut self, items: &[&'a str]) -> &'a str {
        items[self.below(items.len())]
    }
}

/// Random statements close to the grammar, with random spacing, comments, continuations
/// and, now and then, a deliberate mistake.
struct Generator {
    rng: Rng,
    out: String,
}

const NAMES: &[&str] = &[
    "m", "x", "k", "kg", "at", "in", "mass", "loss", "log", "lin", "points", "ratio", "spring",
    "_a1", "s", "m_total", "e", "E", "z9",
];
const UNITS: &[&str] = &["kg", "m", "s", "kN", "Hz", "N", "g", "e", "at", "mass", "x"];

impl Generator {
    /// The space between two tokens: usually one space, sometimes nothing or more.
    fn gap(&mut self) {
        match self.rng.below(20) {
            0..=4 => {}
            5..=14 => self.out.push(' '),
            15 => self.out.push_str("  \t"),
            16 => self.out.push_str(" \\\n  "),
            17 => self.out.push_str(" \\\r\n"),
            18 => self.out.push_str(" # note\n"),
            _ => self.out.push('\t'),
        }
    }

    fn tok(&mut self, s: &str) {
        self.out.push_str(s);
    }

    fn name(&mut self) {
        let n = self.rng.pick(NAMES);
        self.tok(n);
    }

    fn number(&mut self) {
        let n = self
            .rng
            .pick(&["1", "0.5", ".25", "2e3", "1E-2", "3.5e+1", "10", "1e", "7."]);
        self.tok(n);
    }

    fn unit(&mut self) {
        let count = 1 + self.rng.below(3);
        for i in 0..count {
            if i > 0 {
                let op = self.rng.pick(&["*", "/"]);
                self.tok(op);
            }
            let u = self.rng.pick(UNITS);
            self.tok(u);
            if self.rng.chance(25) {
                let p = self
                    .rng
                    .pick(&["^2", "^-1", "^", "^x", "^-", "^99999999999"]);
                self.tok(p);
            }
        }
    }

    fn primary(&mut self, depth: usize) {
        let choice = if depth > 3 {
            self.rng.below(2)
        } else {
            self.rng.below(5)
        };
        match choice {
            0 => {
                self.number();
                if self.rng.chance(40) {
                    if self.rng.chance(50) {
                        self.gap();
                    }
                    self.unit();
                }
            }
            1 => {
                self.name();
                while self.rng.chance(20) {
                    if self.rng.chance(30) {
                        self.gap();
                    }
                    self.tok(".");
                    self.name();
                }
                if self.rng.chance(15) {
                    self.gap();
                    self.tok("[");
                    self.gap();
                    self.expr(depth + 1);
                    self.gap();
                    self.tok("]");
                }
            }
            2 => {
                self.name();
                self.gap();
                self.tok("(");
                let args = self.rng.below(3);
                for i in 0..args {
                    if i > 0 {
                        self.gap();
                        self.tok(",");
                    }
                    self.gap();
                    self.expr(depth + 1);
                }
                self.gap();
                self.tok(")");
            }
            _ => {
                self.tok("(");
                self.gap();
                self.expr(depth + 1);
                self.gap();
                self.tok(")");
            }
        }
    }

    fn expr(&mut self, depth: usize) {
        loop {
            while self.rng.chance(15) {
                let sign = self.rng.pick(&["-", "+"]);
                self.tok(sign);
                self.gap();
            }
            self.primary(depth);
            if !self.rng.chance(35) {
                break;
            }
            self.gap();
            let op = self.rng.pick(&["+", "-", "*", "/", "^"]);
            self.tok(op);
            self.gap();
        }
    }

    fn decl_name(&mut self) {
        self.name();
        if self.rng.chance(20) {
            self.gap();
            self.tok("[");
            self.expr(2);
            self.tok("]");
        }
    }

    fn args(&mut self, comma_optional: bool) {
        let count = self.rng.below(3);
        for i in 0..count {
            if i > 0 {
                self.gap();
                if !comma_optional || self.rng.chance(70) {
                    self.tok(",");
                }
            }
            self.gap();
            self.name();
            self.gap();
            self.tok("=");
            self.gap();
            self.expr(0);
        }
    }

    fn stmt(&mut self, depth: usize) {
        let kinds = if depth > 1 { 12 } else { 15 };
        match self.rng.below(kinds) {
            0 => {
                self.tok("model ");
                self.name();
                if self.rng.chance(50) {
                    self.gap();
                    let s = self.rng.pick(&["\"a model\"", "\"µ\"", "\"\"", "\"open"]);
                    self.tok(s);
                }
            }
            1 | 2 => {
                let kw = self.rng.pick(&["param ", "let "]);
                self.tok(kw);
                self.name();
                self.gap();
                self.tok("=");
                self.gap();
                self.expr(0);
            }
            3 => {
                let kw = self.rng.pick(&["input ", "node "]);
                self.tok(kw);
                self.decl_name();
            }
            4 => {
                self.tok("force ");
                self.decl_name();
                self.tok(" at ");
                self.expr(0);
            }
            5 | 6 => {
                let kw = self.rng.pick(&["mass ", "point ", "output "]);
                self.tok(kw);
                self.decl_name();
                self.gap();
                self.tok("=");
                self.gap();
                self.expr(0);
                if kw == "mass " && self.rng.chance(30) {
                    self.tok(" at ");
                    self.expr(0);
                }
            }
            7 | 8 => {
                let kw = self.rng.pick(&["spring ", "damper ", "inerter ", "lever "]);
                self.tok(kw);
                self.decl_name();
                self.gap();
                self.tok("(");
                self.expr(1);
                if self.rng.chance(70) {
                    self.tok(",");
                    self.gap();
                    self.expr(1);
                }
                self.tok(")");
                self.gap();
                self.args(true);
            }
            9 => {
                self.tok("sweep ");
                self.expr(1);
                self.gap();
                self.tok("..");
                self.gap();
                self.expr(1);
                self.tok(",");
                self.gap();
                self.expr(1);
                self.tok(" points");
                if self.rng.chance(50) {
                    self.gap();
                    let s = self.rng.pick(&[", log", ",lin", ", cubic", ","]);
                    self.tok(s);
                }
            }
            10 => {
                self.tok("case ");
                self.name();
                self.gap();
                self.tok("{");
                let count = self.rng.below(4);
                for _ in 0..count {
                    let sep = self.rng.pick(&[",", "\n", ", \n", "\n\n", "", ";"]);
                    self.tok(sep);
                    self.gap();
                    self.name();
                    self.tok(" = ");
                    self.expr(1);
                }
                if self.rng.chance(50) {
                    self.tok("\n");
                }
                self.tok("}");
            }
            11 => {
                self.tok("use ");
                self.name();
                self.tok(" ");
                self.decl_name();
                self.gap();
                self.tok("(");
                self.args(false);
                self.tok(")");
                self.gap();
                self.tok("(");
                self.expr(1);
                self.tok(")");
            }
            12 => {
                self.tok("import ");
                let s = self.rng.pick(&["\"lib.qcar\"", "\"ü/x.qcar\"", "lib"]);
                self.tok(s);
            }
            13 => {
                self.tok("component ");
                self.name();
                self.gap();
                self.tok("(");
                if self.rng.chance(60) {
                    self.name();
                    if self.rng.chance(50) {
                        self.tok(" = ");
                        self.expr(1);
                    }
                }
                self.tok(")");
                self.gap();
                self.tok("(a, b)");
                self.gap();
                self.block(depth);
            }
            _ => {
                self.tok("for ");
                self.name();
                self.tok(" in ");
                self.expr(1);
                self.gap();
                self.tok("..");
                self.gap();
                self.expr(1);
                self.gap();
                self.block(depth);
            }
        }
    }

    fn block(&mut self, depth: usize) {
        self.tok("{");
        let count = self.rng.below(3);
        for _ in 0..count {
            self.tok("\n  ");
            self.stmt(depth + 1);
        }
        let end = self.rng.pick(&["\n}", "}", "\n\n}", " # end\n}"]);
        self.tok(end);
    }

    fn file(&mut self) -> String {
        self.out.clear();
        let count = 1 + self.rng.below(4);
        for _ in 0..count {
            self.stmt(0);
            let sep = self
                .rng
                .pick(&["\n", "\n\n", ";", "\r\n", " # c\n", "\\\n", "  \n"]);
            self.tok(sep);
        }
        std::mem::take(&mut self.out)
    }
}

#[test]
fn random_statements_parse_as_pest_parses_them() {
    let mut g = Generator {
        rng: Rng(0x9e37_79b9_7f4a_7c15),
        out: String::new(),
    };
    let (mut valid, total) = (0, 6000);
    let mut missed = Vec::new();
    for _ in 0..total {
        let text = g.file();
        let ours = agrees(&text);
        let pest_ok = ours || pest(&text).is_some();
        valid += usize::from(pest_ok);
        if pest_ok && !ours && !text.contains("^99999999999") {
            missed.push(text);
        }
    }
    // Many generated files are valid, and the parser must accept all of those.
    assert!(
        valid > total / 10,
        "only {valid} of {total} generated files are valid"
    );
    assert!(missed.is_empty(), "the parser refuses these: {missed:#?}");
}

#[test]
fn random_token_soups_parse_as_pest_parses_them() {
    const TOKENS: &[&str] = &[
        "mass",
        "spring",
        "param",
        "let",
        "for",
        "in",
        "at",
        "sweep",
        "points",
        "case",
        "use",
        "component",
        "model",
        "x",
        "m",
        "kg",
        "1",
        "2.5",
        ".5",
        "1e3",
        "=",
        "+",
        "-",
        "*",
        "/",
        "^",
        "(",
        ")",
        "[",
        "]",
        "{",
        "}",
        ",",
        ".",
        "..",
        ";",
        "\n",
        "\r\n",
        " ",
        "  ",
        "\t",
        "#c",
        "\\\n",
        "\\",
        "\"s\"",
        "\"",
        "log",
        "é",
    ];
    let mut rng = Rng(0x1234_5678_9abc_def1);
    for _ in 0..4000 {
        let len = 1 + rng.below(14);
        let mut text = String::new();
        for _ in 0..len {
            text.push_str(rng.pick(TOKENS));
            if rng.chance(50) {
                text.push(' ');
            }
        }
        agrees(&text);
    }
    // Soups built from valid statements with one token dropped or duplicated.
    let mut g = Generator {
        rng: Rng(77),
        out: String::new(),
    };
    for _ in 0..1500 {
        let text = g.file();
        let cut = g.rng.below(text.len());
        let Some((i, c)) = text.char_indices().find(|&(i, _)| i >= cut) else {
            continue;
        };
        let mut dropped = text.clone();
        dropped.remove(i);
        agrees(&dropped);
        let mut doubled = text.clone();
        doubled.insert(i, c);
        agrees(&doubled);
        // Whitespace, a comment or a continuation where there was none: where pest
        // still accepts the text, every span must still match.
        let gap = g.rng.pick(&[" ", "\t", " \\\n", " # gap\n", "\n", "\r\n"]);
        let mut spaced = text.clone();
        spaced.insert_str(i, gap);
        agrees(&spaced);
    }
}

// ---- the parser on its own ------------------------------------------------------------

fn parse_ok(src: &str) -> SourceFile {
    parse(src, FileId::MAIN)
        .into_result()
        .unwrap_or_else(|d| panic!("{src}: {d:?}"))
}

fn errors(src: &str) -> Vec<crate::Diagnostic> {
    parse(src, FileId::MAIN).errors
}

/// The text a diagnostic's span covers.
fn at<'a>(src: &'a str, d: &crate::Diagnostic) -> &'a str {
    &src[d.span.unwrap().range()]
}

fn only_value(file: &SourceFile) -> &Expr {
    match &file.stmts[0].kind {
        StmtKind::Param { value, .. } | StmtKind::Let { value, .. } => value,
        other => panic!("{other:?}"),
    }
}

#[test]
fn units_bind_to_numbers_without_spaces_inside() {
    let file = parse_ok("let x = 2.2 kN*s/m\nlet y = 1.2 m * z\nlet w = 2100 kg*m^2");
    let value = |i: usize| match &file.stmts[i].kind {
        StmtKind::Let { value, .. } => value.clone(),
        _ => unreachable!(),
    };
    let ExprKind::Number {
        value: v,
        unit: Some(u),
    } = value(0).kind
    else {
        panic!()
    };
    assert_eq!(v, 2.2);
    let factors: Vec<(&str, i32)> = u
        .node
        .factors
        .iter()
        .map(|f| (f.name.as_str(), f.power))
        .collect();
    assert_eq!(factors, [("kN", 1), ("s", 1), ("m", -1)]);
    let ExprKind::Binary {
        op: BinaryOp::Mul,
        lhs,
        ..
    } = value(1).kind
    else {
        panic!()
    };
    assert!(matches!(lhs.kind, ExprKind::Number { unit: Some(_), .. }));
    let ExprKind::Number { unit: Some(u), .. } = value(2).kind else {
        panic!()
    };
    assert_eq!(u.node.factors[1].power, 2);
}

#[test]
fn power_binds_tighter_than_unary_minus() {
    let file = parse_ok("let b = -a^2");
    assert!(matches!(
        only_value(&file).kind,
        ExprKind::Unary {
            op: UnaryOp::Neg,
            ..
        }
    ));
}

#[test]
fn spans_end_at_the_last_token() {
    let src = "param x = 1 / 0        # oops\nlet y = m [ 1 ]  \\\n  # c\nmodel m   \n";
    let file = parse_ok(src);
    let text = |s: Span| &src[s.range()];
    assert_eq!(text(only_value(&file).span), "1 / 0");
    assert_eq!(text(file.stmts[0].span), "param x = 1 / 0");
    let StmtKind::Let { value, .. } = &file.stmts[1].kind else {
        panic!()
    };
    assert_eq!(text(value.span), "m [ 1 ]");
    assert_eq!(text(file.stmts[2].span), "model m");
}

#[test]
fn a_byte_order_mark_starts_a_file_and_nothing_else() {
    let src = "\u{feff}param a = 1\n";
    let file = parse_ok(src);
    assert_eq!(&src[file.stmts[0].span.range()], "param a = 1");
    let errs = errors("param a = 1\n\u{feff}param b = 2\n");
    assert_eq!(errs.len(), 1);
    assert_eq!(
        errs[0].message,
        "a byte order mark in the middle of the file"
    );
}

#[test]
fn a_non_ascii_name_says_which_character() {
    let src = "mass bödy = 1 kg\nmass b\u{043e}dy = 1 kg\nlet x = \u{e9}t\u{e9}\n";
    let errs = errors(src);
    assert_eq!(errs.len(), 3, "{errs:?}");
    assert_eq!(errs[0].message, "`ö` (U+00F6) cannot be part of a name");
    assert_eq!(at(src, &errs[0]), "ö");
    assert!(errs[0].hints[0].contains("ASCII letters, digits and `_`"));
    assert_eq!(
        errs[1].message,
        "`\u{043e}` (U+043E) cannot be part of a name"
    );
    assert_eq!(at(src, &errs[1]), "\u{043e}");
    assert_eq!(at(src, &errs[2]), "\u{e9}");
}

#[test]
fn a_long_description_is_just_a_string() {
    let src = format!("model m \"{}\"\n", "-".repeat(300));
    let file = parse_ok(&src);
    let StmtKind::Model { description, .. } = &file.stmts[0].kind else {
        panic!()
    };
    assert_eq!(description.as_ref().unwrap().node.len(), 300);
}

#[test]
fn deep_blocks_and_deep_expressions_get_their_own_messages() {
    let blocks = |n: usize| {
        format!(
            "{}node n{}",
            "for i in 1 .. 2 {\n".repeat(n),
            "\n}".repeat(n)
        )
    };
    assert!(errors(&blocks(crate::MAX_BLOCK_DEPTH)).is_empty());
    let src = blocks(crate::MAX_BLOCK_DEPTH + 1);
    let errs = errors(&src);
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert_eq!(errs[0].message, "blocks nested more than 64 levels deep");
    let line = crate::line_col(&src, errs[0].span.unwrap().start as usize).0;
    assert_eq!(line, crate::MAX_BLOCK_DEPTH + 1);
    let parens = |n: usize| format!("let a = {}1{}", "(".repeat(n), ")".repeat(n));
    assert!(errors(&parens(MAX_NESTING - 1)).is_empty());
    let errs = errors(&parens(MAX_NESTING + 10));
    assert_eq!(errs.len(), 1);
    assert_eq!(
        errs[0].message,
        "expression nested more than 256 levels deep"
    );
    assert_eq!(errs[0].span.unwrap().start as usize, 8 + MAX_NESTING);
    // A case block and a component nest too.
    let src = format!(
        "{}case c {{ a = 1 }}{}",
        "component c () () {\n".repeat(crate::MAX_BLOCK_DEPTH),
        "\n}".repeat(crate::MAX_BLOCK_DEPTH)
    );
    assert!(errors(&src).is_empty(), "{:?}", errors(&src));
}

/// Run on a thread with the default stack of a spawned thread (2 MiB), in a debug build.
fn on_small_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(2 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn no_input_overflows_the_stack() {
    on_small_stack(|| {
        let n = 100_000;
        let src = format!("let a = {}1{}\nnode x", "(".repeat(n), ")".repeat(n));
        let parsed = parse(&src, FileId::MAIN);
        assert_eq!(parsed.errors.len(), 1);
        assert!(parsed.errors[0].message.contains("nested"));
        assert_eq!(parsed.file.stmts.len(), 1, "the next statement is parsed");
        for src in [
            format!("let a = {}1", "-".repeat(n)),
            format!("let a = {}1", "2^".repeat(n)),
            format!("let a = {}1", "f(".repeat(n)),
            format!("let a = {}1", "m[".repeat(n)),
            format!("let a = 1{}", " + 1".repeat(n)),
            format!("{}node x", "for i in 1 .. 2 {\n".repeat(n)),
            "case c {\n".repeat(n),
            format!("for i in 1..2 {}", "{".repeat(n)),
            "}\n".repeat(n),
        ] {
            let errs = parse(&src, FileId::MAIN).errors;
            assert!(!errs.is_empty());
            assert!(errs.len() <= crate::MAX_SYNTAX_ERRORS + 1);
        }
        assert!(parse_expr(&"(".repeat(n), FileId::MAIN).is_err());
    });
}

#[test]
fn syntax_errors_say_what_was_expected_and_where() {
    let src = "param a 1";
    let err = &errors(src)[0];
    assert_eq!(err.message, "expected `=`, found a number");
    assert_eq!(at(src, err), "1");
    let src = "model m \"unterminated\n";
    let err = &errors(src)[0];
    assert_eq!(err.message, "unterminated string");
    assert_eq!(at(src, err), "\"unterminated");
    let err = &errors("mas x = 1")[0];
    assert_eq!(err.message, "unknown statement `mas`");
    assert_eq!(err.hints, ["did you mean `mass`?"]);
    let err = &errors("for i in 1 .. 2 {\n  node n\n")[0];
    assert_eq!(err.message, "expected `}`, found the end of the file");
    assert_eq!(err.labels[0].message, "the block opened here");
}

#[test]
fn every_statement_with_a_syntax_error_is_reported() {
    let src = "param a 1\nmass x = 2 kg\nspring s (x k = 1\ncase c {\n  a = 2,\n  b = \n}\nfoo bar\nnode ok\n";
    let parsed = parse(src, FileId::MAIN);
    let lines: Vec<usize> = parsed
        .errors
        .iter()
        .map(|d| crate::line_col(src, d.span.unwrap().start as usize).0)
        .collect();
    assert_eq!(lines, [1, 3, 6, 8], "{:?}", parsed.errors);
    // The statements that parsed are in the tree.
    let names: Vec<&str> = parsed
        .file
        .stmts
        .iter()
        .map(|s| &src[s.span.range()])
        .collect();
    assert_eq!(names, ["mass x = 2 kg", "node ok"]);
    // Inside a block, the block goes on after a broken statement.
    let src = "for i in 1 .. 2 {\n  mass m[i] = \n  node n[i]\n}\nnode after\n";
    let parsed = parse(src, FileId::MAIN);
    assert_eq!(parsed.errors.len(), 1);
    let StmtKind::For { body, .. } = &parsed.file.stmts[0].kind else {
        panic!("{:?}", parsed.file)
    };
    assert_eq!(body.len(), 1);
    assert_eq!(parsed.file.stmts.len(), 2);
}

#[test]
fn a_stray_brace_is_one_error() {
    let src = "node a\n}\nnode b\n} }\n";
    let parsed = parse(src, FileId::MAIN);
    assert_eq!(parsed.errors.len(), 2, "{:?}", parsed.errors);
    assert_eq!(parsed.file.stmts.len(), 2);
}

#[test]
fn errors_are_capped() {
    let src = "param\n".repeat(200);
    let errs = errors(&src);
    assert_eq!(errs.len(), crate::MAX_SYNTAX_ERRORS + 1);
    assert!(
        errs.last()
            .unwrap()
            .message
            .starts_with("more than 50 syntax errors")
    );
}

#[test]
fn numbers_that_cannot_be_represented_are_refused_and_unit_powers_kept_for_the_model() {
    // A unit power is kept as written, saturated to `i32` (its range is the model's one
    // rule on unit powers); pest's lowering made this one a power of 1.
    let src = "let k = 39.48 N/m^99999999999";
    assert!(errors(src).is_empty());
    let parsed = parse(src, FILE);
    let StmtKind::Let { value, .. } = &parsed.file.stmts[0].kind else {
        panic!("not a let");
    };
    let ExprKind::Number {
        unit: Some(unit), ..
    } = &value.kind
    else {
        panic!("not a number with a unit");
    };
    let powers: Vec<i32> = unit.node.factors.iter().map(|f| f.power).collect();
    assert_eq!(powers, [1, -i32::MAX]);
    let src = "let k = 1e999 kg";
    assert_eq!(errors(src)[0].message, "number too large");
    assert!(errors("let k = 1 m^1000 / s^-1000").is_empty());
}

#[test]
fn command_line_expressions_keep_their_own_offsets() {
    let e = parse_expr("0.5 kg", FileId::COMMAND_LINE).unwrap();
    assert_eq!((e.span.start, e.span.end), (0, 6));
    let e = parse_expr("0.5 kg  # c\n", FileId::COMMAND_LINE).unwrap();
    assert_eq!((e.span.start, e.span.end), (0, 6));
    let err = parse_expr("1 +", FileId::COMMAND_LINE).unwrap_err();
    assert_eq!(
        err.message,
        "expected an expression, found the end of the file"
    );
    assert!(parse_expr("1\nmass x = 1", FileId::COMMAND_LINE).is_err());
    assert!(parse_expr("", FileId::COMMAND_LINE).is_err());
}

#[test]
fn parsing_is_linear_in_the_statements() {
    // Not a timing test: the parser allocates one node per name, nothing per file size
    // (names are inline). A 1,000-statement file and a 10,000-statement one give
    // trees ten times apart.
    let flat = |n: usize| {
        (1..=n)
            .map(|i| {
                format!(
                    "mass m{i} = 0.5 * m\nspring s{i} (m{}, m{i}) k = 2 * k\n",
                    i - 1
                )
            })
            .collect::<String>()
    };
    let small = parse_ok(&flat(1000));
    let large = parse_ok(&flat(10_000));
    assert_eq!(large.stmts.len(), 10 * small.stmts.len());
}

#[test]
fn random_text_never_panics_and_every_error_is_located_on_the_text() {
    const PIECES: &[&str] = &[
        "a", "m1", "1", ".", "..", "e", "^", "-", "+", "*", "/", "(", ")", "[", "]", "{", "}", ",",
        ";", "=", "\"", "#", "\\", "\n", "\r", " ", "\t", "ö", "€", "\u{feff}", "𝑥", "@", "for",
        "in", "case", "mass", "spring", "sweep", "points", "at", "kg", "0.5",
    ];
    let mut rng = Rng(0xdead_beef_cafe_f00d);
    for _ in 0..20_000 {
        let len = rng.below(30);
        let text: String = (0..len).map(|_| rng.pick(PIECES)).collect();
        let parsed = parse(&text, FILE);
        assert!(parsed.errors.len() <= crate::MAX_SYNTAX_ERRORS + 1);
        for d in &parsed.errors {
            let span = d.span.expect("located");
            assert_eq!(span.file, FILE);
            assert!(
                text.get(span.range()).is_some(),
                "{text:?}: {d:?} is not on the text"
            );
        }
        let _ = parse_expr(&text, FILE);
    }
}

/// A large file's lines: `n` masses and springs, flat.
fn flat_lines(n: usize) -> Vec<String> {
    let mut lines = vec!["param k = 1 kN/m".to_string(), "input road".to_string()];
    for i in 0..n {
        lines.push(format!("mass m{i} = 0.5 kg   # a comment"));
        lines.push(format!("spring s{i} (road, m{i}) k = 2 * k, loss = 0.1"));
    }
    lines
}

#[test]
fn a_large_file_parsed_in_parts_is_the_one_thread_parse() {
    // Flat: the parts path is taken (on a machine with one core it is not, and `parse` is
    // still the one-thread parse).
    let text = flat_lines(20_000).join("\n") + "\n";
    assert!(text.len() >= PARALLEL_PARSE_BYTES);
    let serial = parse_serial(&text, FILE, false);
    assert!(serial.errors.is_empty());
    if std::thread::available_parallelism().is_ok_and(|n| n.get() > 1) {
        let parts = parse_in_parts(&text, FILE, false).expect("a flat file is cut");
        assert_eq!(parts, serial);
    }
    assert_eq!(parse(&text, FILE), serial);
    // With `\r\n` line breaks and a byte order mark.
    let text = format!("\u{feff}{}\r\n", flat_lines(20_000).join("\r\n"));
    assert_eq!(parse(&text, FILE), parse_serial(&text, FILE, false));
}

#[test]
fn a_cut_inside_a_block_a_continuation_or_an_error_gives_the_one_thread_parse() {
    // Every line inside one `for` block, with keywords at column 0: every cut is inside
    // the block, each part has an error, and the file goes to the one-thread parse.
    let lines = flat_lines(20_000);
    let text = format!("for i in 1 .. 2 {{\n{}\n}}\n", lines[2..].join("\n"));
    assert_eq!(parse_in_parts(&text, FILE, false), None);
    let serial = parse_serial(&text, FILE, false);
    assert!(serial.errors.is_empty());
    assert_eq!(parse(&text, FILE), serial);
    // Every line continued with `\`: the text is one long statement (an error), the same
    // errors as on one thread.
    let text = lines.join(" \\\n") + "\n";
    assert_eq!(parse(&text, FILE), parse_serial(&text, FILE, false));
    // A syntax error in the middle of a large file: exactly the one-thread errors.
    let mut lines = flat_lines(20_000);
    lines[20_000] = "spring broken (road, m1) k = ".to_string();
    let text = lines.join("\n");
    let serial = parse_serial(&text, FILE, false);
    assert_eq!(serial.errors.len(), 1);
    assert_eq!(parse(&text, FILE), serial);
}

/// `parse_stubbed` is `parse` with the top-level element statements whose name has no
/// index kept as stubs (kind, name, span), and each stub parsed again from its span is
/// exactly `parse`'s statement; the errors are `parse`'s.
fn assert_stubbed_is_parse(text: &str) {
    let whole = parse(text, FILE);
    let stubbed = parse_stubbed(text, FILE);
    assert_eq!(stubbed.errors, whole.errors, "{text:?}");
    assert_eq!(stubbed.file.stmts.len(), whole.file.stmts.len(), "{text:?}");
    for (s, w) in stubbed.file.stmts.iter().zip(&whole.file.stmts) {
        let indexed = matches!(&w.kind, StmtKind::Element { name, .. } if name.index.is_some());
        let element = matches!(w.kind, StmtKind::Element { .. });
        assert_eq!(s.is_stub(), element && !indexed, "{text:?}: {w:?}");
        assert!(!w.is_stub(), "parse keeps every tree whole: {w:?}");
        if !s.is_stub() {
            assert_eq!(s, w);
            continue;
        }
        assert_eq!(s.span, w.span);
        let (
            StmtKind::Element {
                kind: sk, name: sn, ..
            },
            StmtKind::Element {
                kind: wk, name: wn, ..
            },
        ) = (&s.kind, &w.kind)
        else {
            unreachable!("both are elements")
        };
        assert_eq!((sk, sn), (wk, wn));
        assert_eq!(
            reparse_statement(text, s.span).as_ref(),
            Some(w),
            "{text:?}"
        );
    }
}

#[test]
fn a_stubbed_parse_is_the_parse_and_its_stubs_parse_again_whole() {
    let root = workspace();
    let mut qcar = Vec::new();
    for dir in ["models", "examples", "tests", "docs", "fuzz"] {
        files_under(&root.join(dir), "qcar", &mut qcar);
    }
    let mut stubs = 0;
    for path in &qcar {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue;
        };
        assert_stubbed_is_parse(&text);
        stubs += parse_stubbed(&text, FILE)
            .file
            .stmts
            .iter()
            .filter(|s| s.is_stub())
            .count();
    }
    assert!(stubs >= 50, "only {stubs} stubs in the workspace's models");
    for text in [
        "spring s (a, b) k = 1 N/m\n  , loss = 0.1 # continued\n",
        "spring s (a, b) k = 1; damper d (a) c = 2 N*s/m; lever l (a, b) ratio = 2 mass = 1 kg",
        "\u{feff}inerter b (x, y) b = 5 kg\r\nspring s[1] (x, y) k = 1",
        "for i in 1 .. 2 { spring s[i] (a, b) k = 1 }\nspring t (a, b) k = (1 + 2)",
        "spring s (a, b) k = \nspring t (a, b) k = 1\nspring u (a b) k = 1",
        "component c () (a) { spring s (a) k = 1 }\nuse c x () (p)\nspring s (p) k = 1",
    ] {
        assert_stubbed_is_parse(text);
    }
    // A large file, parsed in parts, with and without an error in it.
    let text = flat_lines(20_000).join("\n") + "\n";
    assert!(text.len() >= PARALLEL_PARSE_BYTES);
    assert_stubbed_is_parse(&text);
    let mut lines = flat_lines(20_000);
    lines[20_000] = "spring broken (road, m1) k = ".to_string();
    assert_stubbed_is_parse(&lines.join("\n"));
}

#[test]
fn a_span_that_is_not_one_statement_is_not_parsed_again() {
    let text = "spring s (a, b) k = 1\nspring t (a, b) k = 2\n";
    let whole = parse(text, FILE).file.stmts;
    assert_eq!(
        reparse_statement(text, whole[1].span).as_ref(),
        Some(&whole[1])
    );
    let two = whole[0].span.to(whole[1].span);
    for span in [
        two,
        Span::new(FILE, 0, 5),
        Span::new(FILE, 1, 21),
        Span::new(FILE, 0, 1000),
        Span::new(FILE, 30, 10),
    ] {
        assert_eq!(reparse_statement(text, span), None, "{span:?}");
    }
    let text = "spring s (a, b) k = 1\u{e9}";
    assert_eq!(reparse_statement(text, Span::new(FILE, 0, 23)), None);
}
