//! Imports: the files an `import` names, read through the caller's [`SourceLoader`] (the
//! library does no IO), parsed, each once, in an order where every library comes after
//! those it imports.
//!
//! Architecture invariant: this module only reads and parses libraries; it never
//! evaluates or expands anything.

use qcar_syntax::ast::{SourceFile, StmtKind};
use qcar_syntax::{Diagnostic, FileId};
use rustc_hash::FxHashSet as HashSet;

/// Reads imported files for the elaborator (the library does no IO itself).
pub trait SourceLoader {
    /// The text of `path` (as written in an `import` of file `from`), with a file id that
    /// is the same every time the same file is asked for.
    fn load(&mut self, path: &str, from: FileId) -> Result<(FileId, String), String>;
}

/// Reads the files `file` imports, recursively, each once: the libraries, in an order
/// where every file comes after those it imports, and the errors found.
pub(crate) fn load_imports(
    file: &SourceFile,
    loader: Option<&mut dyn SourceLoader>,
) -> (Vec<SourceFile>, Vec<Diagnostic>) {
    let mut libraries = Vec::new();
    let mut diags = Vec::new();
    let mut loader = loader;
    collect_imports(
        file,
        FileId::MAIN,
        &mut loader,
        &mut vec![FileId::MAIN],
        &mut HashSet::default(),
        &mut libraries,
        &mut diags,
    );
    (libraries, diags)
}

#[allow(clippy::too_many_arguments)]
fn collect_imports(
    file: &SourceFile,
    id: FileId,
    loader: &mut Option<&mut dyn SourceLoader>,
    stack: &mut Vec<FileId>,
    seen: &mut HashSet<FileId>,
    out: &mut Vec<SourceFile>,
    diags: &mut Vec<Diagnostic>,
) {
    for stmt in &file.stmts {
        let StmtKind::Import { path } = &stmt.kind else {
            continue;
        };
        let Some(l) = loader.as_deref_mut() else {
            diags.push(
                Diagnostic::error(
                    path.span,
                    "imports need files: this model was compiled from a string",
                )
                .with_hint(
                    "compile it with a loader (the `qcar` command does) or paste the components in",
                ),
            );
            continue;
        };
        let (lib_id, text) = match l.load(&path.node, id) {
            Ok(x) => x,
            Err(message) => {
                diags.push(Diagnostic::error(
                    path.span,
                    format!("cannot import \"{}\": {message}", path.node),
                ));
                continue;
            }
        };
        if stack.contains(&lib_id) {
            diags.push(Diagnostic::error(
                path.span,
                format!(
                    "import cycle: \"{}\" imports itself, directly or through others",
                    path.node
                ),
            ));
            continue;
        }
        if !seen.insert(lib_id) {
            continue; // already imported through another path
        }
        let lib = match qcar_syntax::parse(&text, lib_id).into_result() {
            Ok(lib) => lib,
            Err(d) => {
                diags.extend(d);
                continue;
            }
        };
        for s in &lib.stmts {
            if !matches!(s.kind, StmtKind::Component { .. } | StmtKind::Import { .. }) {
                diags.push(
                    Diagnostic::error(
                        s.span,
                        "a library holds only `component` and `import` statements",
                    )
                    .with_label(path.span, "imported here"),
                );
            }
        }
        stack.push(lib_id);
        collect_imports(&lib, lib_id, loader, stack, seen, out, diags);
        stack.pop();
        out.push(lib);
    }
}
