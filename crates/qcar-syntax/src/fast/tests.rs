//! The fast path against pest: on the workspace's files, on tricky snippets and on random
//! text. The property everywhere: the fast path's `Some` is pest's successful parse, and
//! where pest fails the fast path says `None`.

use super::parse_fast;
use crate::parser::{check_nesting, parse_with_pest};
use crate::span::FileId;
use std::path::{Path, PathBuf};

/// Not `FileId::MAIN`, so that a span built with the wrong file would show.
const FILE: FileId = FileId(7);

/// pest's statements for a text that `parse` would hand to a parser, `None` where it
/// fails (or would not be asked).
fn pest(source: &str) -> Option<Vec<crate::ast::Stmt>> {
    // `parse` refuses overly nested text before either parser sees it, and pest's
    // lowering overflows negating this unit power (a panic in a debug build).
    if check_nesting(source, FILE).is_err() || source.contains("^-2147483648") {
        return None;
    }
    parse_with_pest(source, FILE)
}

/// Checks the invariant on one text and says whether the fast path took it.
fn agrees(source: &str) -> bool {
    let Some(fast) = parse_fast(source, FILE) else {
        return false;
    };
    match pest(source) {
        Some(pest) => assert_eq!(fast, pest, "fast and pest differ on {source:?}"),
        None => panic!("fast accepts what pest rejects: {source:?}\n{fast:?}"),
    }
    true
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
        let pest_ok = pest(&text).is_some();
        let fast_ok = agrees(&text);
        valid += usize::from(pest_ok);
        taken += usize::from(fast_ok);
        assert_eq!(
            fast_ok,
            pest_ok,
            "the fast path does not take {}",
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
    // accepts there, the fast path must take too.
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
        let pest_ok = pest(text).is_some();
        let fast_ok = agrees(text);
        assert_eq!(fast_ok, pest_ok, "the fast path does not take {text:?}");
        inline_valid += usize::from(pest_ok && text.trim().contains(' '));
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
    "let a = 1 m^99999999999",
    "let a = 1 s/m^-2147483647",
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

/// Texts pest rejects: the fast path must leave them to pest.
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
            wrong.push(format!("the fast path does not take {src:?}"));
        }
    }
    for src in INVALID {
        if pest(src).is_some() {
            wrong.push(format!("pest accepts {src:?}"));
        }
        assert!(!agrees(src), "the fast path takes {src:?}");
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // `Lower::unit` overflows negating this power (pest's lowering panics in a debug
    // build), so the fast path leaves it to pest rather than guess.
    assert!(parse_fast("let a = 1 s/m^-2147483648", FILE).is_none());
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
        let fast = agrees(&text);
        let pest_ok = fast || pest(&text).is_some();
        valid += usize::from(pest_ok);
        if pest_ok && !fast {
            missed.push(text);
        }
    }
    // Many generated files are valid, and the fast path must take all of those.
    assert!(
        valid > total / 10,
        "only {valid} of {total} generated files are valid"
    );
    assert!(
        missed.is_empty(),
        "the fast path leaves these to pest: {missed:#?}"
    );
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
