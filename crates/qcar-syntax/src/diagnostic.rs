//! The diagnostic type every phase returns: a severity, a message, a primary span,
//! labelled secondary spans and hints. Rendering happens at the edge (the CLI).

use crate::span::Span;
use std::fmt;

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    Error,
    Warning,
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
        })
    }
}

/// A secondary span with a note, e.g. "first declared here".
#[derive(Clone, Debug, PartialEq)]
pub struct Label {
    pub span: Span,
    pub message: String,
}

/// One problem found in a model or on the command line.
///
/// `span` is `None` only for problems that have no place in a source file, such as an
/// unknown `--case` name given on the command line.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub message: String,
    pub span: Option<Span>,
    pub labels: Vec<Label>,
    pub hints: Vec<String>,
}

impl Diagnostic {
    pub fn error(span: Span, message: impl Into<String>) -> Self {
        Self::new(Severity::Error, Some(span), message)
    }

    pub fn warning(span: Span, message: impl Into<String>) -> Self {
        Self::new(Severity::Warning, Some(span), message)
    }

    /// An error with no place in a source file (command-line overrides and the like).
    pub fn error_unspanned(message: impl Into<String>) -> Self {
        Self::new(Severity::Error, None, message)
    }

    fn new(severity: Severity, span: Option<Span>, message: impl Into<String>) -> Self {
        Diagnostic {
            severity,
            message: message.into(),
            span,
            labels: Vec::new(),
            hints: Vec::new(),
        }
    }

    pub fn with_label(mut self, span: Span, message: impl Into<String>) -> Self {
        self.labels.push(Label {
            span,
            message: message.into(),
        });
        self
    }

    pub fn with_hint(mut self, hint: impl Into<String>) -> Self {
        self.hints.push(hint.into());
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.severity, self.message)
    }
}

/// Diagnostics that get a "did you mean" hint from a search of the model's names; those
/// after them do not (see [`Diagnostics::may_suggest`]). As many as the CLI shows.
pub const MAX_SUGGESTING: usize = 200;

/// Collects diagnostics while a phase keeps going after the first problem.
#[derive(Debug, Default)]
pub struct Diagnostics {
    items: Vec<Diagnostic>,
}

impl Diagnostics {
    pub fn push(&mut self, diagnostic: Diagnostic) {
        self.items.push(diagnostic);
    }

    /// How many there are.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Whether a diagnostic pushed now may still look for a "did you mean" among many
    /// names: the first [`MAX_SUGGESTING`] do. Each search scans every candidate, so
    /// without this bound 10,000 unknown names among 10,000 declared ones took seconds.
    pub fn may_suggest(&self) -> bool {
        self.items.len() < MAX_SUGGESTING
    }

    pub fn has_errors(&self) -> bool {
        self.items.iter().any(Diagnostic::is_error)
    }

    pub fn extend(&mut self, other: impl IntoIterator<Item = Diagnostic>) {
        self.items.extend(other);
    }

    pub fn into_vec(self) -> Vec<Diagnostic> {
        self.items
    }

    pub fn iter(&self) -> impl Iterator<Item = &Diagnostic> {
        self.items.iter()
    }
}

/// How many names a message lists before "and N more".
pub const LISTED_NAMES: usize = 10;

/// The first [`LISTED_NAMES`] of `names` joined by `, `, then ` and N more` for the rest:
/// a message about a million coordinates stays one short line.
pub fn name_list<I>(names: I) -> String
where
    I: IntoIterator,
    I::IntoIter: ExactSizeIterator,
    I::Item: std::fmt::Display,
{
    let names = names.into_iter();
    let total = names.len();
    let mut out = String::new();
    for (k, name) in names.take(LISTED_NAMES).enumerate() {
        if k > 0 {
            out.push_str(", ");
        }
        out.push_str(&name.to_string());
    }
    if total > LISTED_NAMES {
        out.push_str(&format!(" and {} more", total - LISTED_NAMES));
    }
    out
}

/// The longest name [`suggest`] finds a neighbour for.
pub const SUGGEST_CHARS: usize = 256;

/// The closest candidate to `name` by edit distance, if it is close enough to suggest.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let chars = name.chars().count();
    // A generated name of thousands of characters: no suggestion (its edit distance to
    // every candidate would cost the product of their lengths).
    if chars > SUGGEST_CHARS {
        return None;
    }
    let limit = chars.div_ceil(3).max(1);
    candidates
        .into_iter()
        .filter(|c| *c != name)
        // The distance is at least the difference in length.
        .filter(|c| c.len() <= 4 * (chars + limit) && c.chars().count().abs_diff(chars) <= limit)
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, _)| *d <= limit)
        // Ties go to the shortest, then the first in order: the same answer every run,
        // whatever order the candidates come in (they often come from a hash map).
        .min_by_key(|(d, c)| (*d, c.len(), *c))
        .map(|(_, c)| c)
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = if ca == *cb {
                prev
            } else {
                1 + prev.min(row[j]).min(row[j + 1])
            };
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_past_256_characters_get_no_suggestion() {
        let long = "x".repeat(300);
        let other = format!("{long}y");
        assert_eq!(suggest(&long, [other.as_str()]), None);
        assert_eq!(
            suggest("spring_k", ["spring_kk", &other]),
            Some("spring_kk")
        );
    }

    #[test]
    fn name_lists_stop_after_a_few() {
        assert_eq!(name_list(["a"]), "a");
        assert_eq!(name_list(["a", "b"]), "a, b");
        let many: Vec<String> = (0..1_600_000).map(|i| format!("`x{i}`")).collect();
        let list = name_list(&many);
        assert!(list.starts_with("`x0`, `x1`,"), "{list}");
        assert!(list.ends_with("`x9` and 1599990 more"), "{list}");
        assert_eq!(name_list(&many[..LISTED_NAMES]).matches(',').count(), 9);
    }

    #[test]
    fn suggests_close_names_only() {
        assert_eq!(suggest("bdy", ["body", "wheel"]), Some("body"));
        assert_eq!(suggest("xyz", ["body", "wheel"]), None);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }
}
