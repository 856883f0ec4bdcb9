//! The one table of the language's words: the statement keywords, the other keywords, the
//! spacing words of a sweep and the argument names that a number's unit may not be. The
//! lexer, the parser and the messages ("unknown statement", suggestions) all read it, and
//! so may later phases (a name that is a keyword, for instance).

use crate::ast::{ElementKind, Spacing};

/// What a word is to the grammar.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Keyword {
    /// Starts a statement.
    Statement(StmtKeyword),
    /// `at` (a mass's or a force's place).
    At,
    /// `in` (a loop's range).
    In,
    /// `points` (a sweep's count).
    Points,
    /// `log` / `lin` (a sweep's spacing).
    Spacing(Spacing),
}

/// The words that start a statement.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StmtKeyword {
    Model,
    Param,
    Let,
    Input,
    Force,
    Node,
    Mass,
    Point,
    Element(ElementKind),
    Output,
    Sweep,
    Case,
    Import,
    Component,
    Use,
    For,
}

/// Every keyword with its text, statement keywords first, in the order the docs list them.
pub const KEYWORDS: &[(&str, Keyword)] = &[
    ("model", Keyword::Statement(StmtKeyword::Model)),
    ("param", Keyword::Statement(StmtKeyword::Param)),
    ("let", Keyword::Statement(StmtKeyword::Let)),
    ("input", Keyword::Statement(StmtKeyword::Input)),
    ("force", Keyword::Statement(StmtKeyword::Force)),
    ("node", Keyword::Statement(StmtKeyword::Node)),
    ("mass", Keyword::Statement(StmtKeyword::Mass)),
    ("point", Keyword::Statement(StmtKeyword::Point)),
    (
        "spring",
        Keyword::Statement(StmtKeyword::Element(ElementKind::Spring)),
    ),
    (
        "damper",
        Keyword::Statement(StmtKeyword::Element(ElementKind::Damper)),
    ),
    (
        "inerter",
        Keyword::Statement(StmtKeyword::Element(ElementKind::Inerter)),
    ),
    (
        "lever",
        Keyword::Statement(StmtKeyword::Element(ElementKind::Lever)),
    ),
    ("output", Keyword::Statement(StmtKeyword::Output)),
    ("sweep", Keyword::Statement(StmtKeyword::Sweep)),
    ("case", Keyword::Statement(StmtKeyword::Case)),
    ("import", Keyword::Statement(StmtKeyword::Import)),
    ("component", Keyword::Statement(StmtKeyword::Component)),
    ("use", Keyword::Statement(StmtKeyword::Use)),
    ("for", Keyword::Statement(StmtKeyword::For)),
    ("at", Keyword::At),
    ("in", Keyword::In),
    ("points", Keyword::Points),
    ("log", Keyword::Spacing(Spacing::Log)),
    ("lin", Keyword::Spacing(Spacing::Lin)),
];

/// Argument names that may follow a number without a comma (`k = 1 loss = 0.1`,
/// `ratio = 3 mass = 1 g`), so a number's unit is never one of them.
pub const ARGUMENTS_AFTER_NUMBERS: &[&str] = &["loss", "ratio", "mass"];

/// The keyword `word` is, if any.
pub fn keyword(word: &str) -> Option<Keyword> {
    KEYWORDS.iter().find(|(w, _)| *w == word).map(|&(_, k)| k)
}

/// Whether `word` is a keyword of the language (any of [`KEYWORDS`]).
pub fn is_keyword(word: &str) -> bool {
    keyword(word).is_some()
}

/// The statement `word` starts, if it is a statement keyword.
pub fn statement_keyword(word: &str) -> Option<StmtKeyword> {
    match keyword(word)? {
        Keyword::Statement(s) => Some(s),
        _ => None,
    }
}

/// The statement keywords, in the docs' order (for "unknown statement" suggestions).
pub fn statement_keywords() -> impl Iterator<Item = &'static str> {
    KEYWORDS
        .iter()
        .filter(|(_, k)| matches!(k, Keyword::Statement(_)))
        .map(|&(w, _)| w)
}

/// Words that a number's unit may not be: the keywords that may follow an expression
/// (`at`, `in`, `points`, `log`, `lin`) and [`ARGUMENTS_AFTER_NUMBERS`].
pub fn is_reserved_after_number(word: &str) -> bool {
    matches!(
        keyword(word),
        Some(Keyword::At | Keyword::In | Keyword::Points | Keyword::Spacing(_))
    ) || ARGUMENTS_AFTER_NUMBERS.contains(&word)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_answers_each_question() {
        assert_eq!(
            statement_keyword("spring"),
            Some(StmtKeyword::Element(ElementKind::Spring))
        );
        assert_eq!(statement_keyword("at"), None);
        assert!(is_keyword("points") && !is_keyword("loss"));
        // The grammar's `reserved` rule, exactly.
        let reserved: Vec<&str> = ["at", "points", "log", "lin", "in", "loss", "ratio", "mass"]
            .into_iter()
            .filter(|w| is_reserved_after_number(w))
            .collect();
        assert_eq!(reserved.len(), 8);
        assert!(!is_reserved_after_number("kg") && !is_reserved_after_number("model"));
        assert_eq!(statement_keywords().count(), 19);
    }
}
