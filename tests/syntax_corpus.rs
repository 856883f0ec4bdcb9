//! The grammar's fixture corpus (in the manner of ruff's parser fixtures):
//! - every `tests/data/syntax/ok/*.qcar` parses without an error, and its tree is an insta
//!   snapshot (`syntax_corpus__ok@NAME.snap`);
//! - together they use every statement form and every expression form of the AST;
//! - every syntax error the parser can report ([`SyntaxError::all`]) appears in the
//!   rendered diagnostics of at least one `tests/data/err` fixture (their snapshots).

use qcar::syntax::SyntaxError;
use qcar::syntax::ast::Expr;
use qcar::syntax::ast::{ExprKind, SourceFile, Stmt, StmtKind};
use std::collections::BTreeSet;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn files(dir: &str, ext: &str, prefix: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension().is_some_and(|e| e == ext)
                && p.file_name().unwrap().to_string_lossy().starts_with(prefix)
        })
        .collect();
    files.sort();
    files
}

fn stmt_form(s: &Stmt) -> &'static str {
    match &s.kind {
        StmtKind::Model { .. } => "model",
        StmtKind::Param { .. } => "param",
        StmtKind::Let { .. } => "let",
        StmtKind::Input { .. } => "input",
        StmtKind::Force { .. } => "force",
        StmtKind::Node { .. } => "node",
        StmtKind::Mass { .. } => "mass",
        StmtKind::Point { .. } => "point",
        StmtKind::Element { .. } => "element",
        StmtKind::Output { .. } => "output",
        StmtKind::Sweep { .. } => "sweep",
        StmtKind::Case { .. } => "case",
        StmtKind::Import { .. } => "import",
        StmtKind::Component { .. } => "component",
        StmtKind::Use { .. } => "use",
        StmtKind::For { .. } => "for",
    }
}

const STMT_FORMS: usize = 16;

/// The expression forms in `e` and below.
fn expr_forms(e: &Expr, out: &mut BTreeSet<String>) {
    match &e.kind {
        ExprKind::Number { unit, .. } => {
            out.insert("number".into());
            if let Some(u) = unit {
                out.insert("unit".into());
                if u.node.factors.iter().any(|f| f.power < 0) {
                    out.insert("unit with a negative power".into());
                }
                if u.node.factors.iter().any(|f| f.power > 1) {
                    out.insert("unit with a power".into());
                }
            }
        }
        ExprKind::Path(p) => {
            out.insert("path".into());
            if p.segments.len() > 1 {
                out.insert("dotted path".into());
            }
            for s in &p.segments {
                if let Some(i) = &s.index {
                    out.insert("indexed path".into());
                    expr_forms(i, out);
                }
            }
        }
        ExprKind::Call { args, .. } => {
            out.insert(format!("call with {} arguments", args.len().min(2)));
            args.iter().for_each(|a| expr_forms(a, out));
        }
        ExprKind::Unary { op, operand } => {
            out.insert(format!("unary {op:?}"));
            expr_forms(operand, out);
        }
        ExprKind::Binary { op, lhs, rhs } => {
            out.insert(format!("binary {}", op.symbol()));
            expr_forms(lhs, out);
            expr_forms(rhs, out);
        }
    }
}

fn stmt_exprs(s: &Stmt) -> Vec<&Expr> {
    match &s.kind {
        StmtKind::Param { value, .. }
        | StmtKind::Let { value, .. }
        | StmtKind::Output { value, .. }
        | StmtKind::Point { form: value, .. } => vec![value],
        StmtKind::Force { at, .. } => vec![at],
        StmtKind::Mass { value, at, .. } => {
            [Some(value), at.as_deref()].into_iter().flatten().collect()
        }
        StmtKind::Element {
            terminals, args, ..
        } => terminals
            .iter()
            .chain(args.iter().map(|a| &a.value))
            .collect(),
        StmtKind::Sweep {
            from, to, points, ..
        } => vec![from, to, points],
        StmtKind::Case { overrides, .. } => overrides.iter().map(|a| &a.value).collect(),
        StmtKind::Use { args, ports, .. } => {
            args.iter().map(|a| &a.value).chain(ports.iter()).collect()
        }
        StmtKind::For { from, to, .. } => vec![from, to],
        StmtKind::Component { params, .. } => {
            params.iter().filter_map(|p| p.default.as_ref()).collect()
        }
        _ => Vec::new(),
    }
}

fn walk(stmts: &[Stmt], forms: &mut BTreeSet<String>, exprs: &mut BTreeSet<String>) {
    for s in stmts {
        forms.insert(stmt_form(s).into());
        for e in stmt_exprs(s) {
            expr_forms(e, exprs);
        }
        if let StmtKind::For { body, .. } | StmtKind::Component { body, .. } = &s.kind {
            walk(body, forms, exprs);
        }
    }
}

#[test]
fn every_ok_fixture_parses_and_the_corpus_covers_the_grammar() {
    let (mut forms, mut exprs) = (BTreeSet::new(), BTreeSet::new());
    let ok = files("tests/data/syntax/ok", "qcar", "");
    assert!(ok.len() >= 4, "{ok:?}");
    for path in &ok {
        let text = std::fs::read_to_string(path).unwrap();
        let parsed = qcar::parse(&text, qcar::FileId::MAIN);
        assert!(
            parsed.errors.is_empty(),
            "{}: {:?}",
            path.display(),
            parsed.errors
        );
        let file: &SourceFile = &parsed.file;
        walk(&file.stmts, &mut forms, &mut exprs);
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        insta::with_settings!({ omit_expression => true, snapshot_suffix => name }, {
            insta::assert_snapshot!("ok", format!("{file:#?}"));
        });
    }
    assert_eq!(forms.len(), STMT_FORMS, "statement forms used: {forms:?}");
    let wanted = [
        "number",
        "unit",
        "unit with a power",
        "unit with a negative power",
        "path",
        "dotted path",
        "indexed path",
        "call with 0 arguments",
        "call with 1 arguments",
        "call with 2 arguments",
        "unary Neg",
        "unary Plus",
        "binary +",
        "binary -",
        "binary *",
        "binary /",
        "binary ^",
    ];
    let missing: Vec<&str> = wanted.into_iter().filter(|w| !exprs.contains(*w)).collect();
    assert!(
        missing.is_empty(),
        "expression forms not in the corpus: {missing:?}"
    );
}

#[test]
fn every_syntax_error_message_has_a_fixture() {
    let snapshots: String = files("tests/snapshots", "snap", "diagnostics__err@")
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    let missing: Vec<String> = SyntaxError::all()
        .iter()
        .map(SyntaxError::fixed_text)
        .filter(|text| !snapshots.contains(text.as_str()))
        .collect();
    assert!(
        missing.is_empty(),
        "syntax errors no tests/data/err fixture shows: {missing:#?}"
    );
}
