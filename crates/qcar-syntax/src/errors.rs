//! Every syntax error the parser can report, as one enum: its message and hint are written
//! here and nowhere else, and [`SyntaxError::ALL`] lists one of each so that a test can
//! check that the fixture corpus (tests/data/err) shows every message at least once.

use crate::diagnostic::Diagnostic;
use crate::keywords::statement_keywords;
use crate::span::Span;

/// What the parser expected where it stopped ("expected `=`"). Each is a fixed phrase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expected {
    /// `=` after a declared name.
    Equals,
    /// A name (after a keyword, in an argument).
    Name,
    /// An expression (after `=`, an operator, `(`).
    Expression,
    /// `,` or `)` in a list.
    CommaOrClose,
    /// `)` closing a parenthesised expression.
    CloseParen,
    /// `]` closing an index.
    CloseBracket,
    /// `(` opening a list (terminals, parameters, ports, arguments).
    OpenParen,
    /// `{` opening a block.
    OpenBrace,
    /// `}` closing a block (at the end of the file).
    CloseBrace,
    /// `at` after a force's name.
    At,
    /// `in` after a loop variable.
    In,
    /// `..` between a range's ends.
    Range,
    /// `,` after a sweep's range.
    Comma,
    /// `points` after a sweep's count.
    Points,
    /// `log` or `lin` after a sweep's `,`.
    Spacing,
    /// A string (`import "lib.qcar"`).
    String,
    /// `name = value` (in a case block).
    Argument,
    /// `,`, a line break or `}` between a case's arguments.
    CaseSeparator,
    /// A new line or `;` after a complete statement.
    EndOfStatement,
}

impl Expected {
    pub const ALL: &'static [Expected] = &[
        Expected::Equals,
        Expected::Name,
        Expected::Expression,
        Expected::CommaOrClose,
        Expected::CloseParen,
        Expected::CloseBracket,
        Expected::OpenParen,
        Expected::OpenBrace,
        Expected::CloseBrace,
        Expected::At,
        Expected::In,
        Expected::Range,
        Expected::Comma,
        Expected::Points,
        Expected::Spacing,
        Expected::String,
        Expected::Argument,
        Expected::CaseSeparator,
        Expected::EndOfStatement,
    ];

    fn words(self) -> &'static str {
        match self {
            Expected::Equals => "`=`",
            Expected::Name => "a name",
            Expected::Expression => "an expression",
            Expected::CommaOrClose => "`,` or `)`",
            Expected::CloseParen => "`)`",
            Expected::CloseBracket => "`]`",
            Expected::OpenParen => "`(`",
            Expected::OpenBrace => "`{`",
            Expected::CloseBrace => "`}`",
            Expected::At => "`at`",
            Expected::In => "`in`",
            Expected::Range => "`..`",
            Expected::Comma => "`,`",
            Expected::Points => "`points`",
            Expected::Spacing => "`log` or `lin`",
            Expected::String => "a string",
            Expected::Argument => "an argument `name = value`",
            Expected::CaseSeparator => "`,`, a new line or `}`",
            Expected::EndOfStatement => "the end of the statement",
        }
    }

    fn hint(self) -> Option<&'static str> {
        Some(match self {
            Expected::Equals => "a declaration is written `NAME = VALUE`",
            Expected::CommaOrClose => "separate the items with `,` and close the list with `)`",
            Expected::OpenParen => {
                "terminals, parameters, ports and arguments are in parentheses: \
                 `spring s (a, b) k = 1 kN/m`"
            }
            Expected::EndOfStatement => {
                "write one statement per line, or separate statements with `;`"
            }
            Expected::CloseBrace => "every `{` needs its `}`",
            Expected::At => "a force is written `force NAME at FORM`",
            Expected::In => "a loop is written `for VAR in FROM .. TO { ... }`",
            Expected::Range => "a range is written `FROM .. TO`",
            Expected::Comma | Expected::Points => {
                "a sweep is written `sweep FROM .. TO, N points[, log|lin]`"
            }
            Expected::Spacing => "a sweep ends with `, log` or `, lin` (log is the default)",
            Expected::String => "the path is in quotes: `import \"lib/tires.qcar\"`",
            Expected::Argument | Expected::CaseSeparator => {
                "a case is written `case NAME { PARAM = VALUE, ... }`, one override per line \
                 or separated by `,`"
            }
            _ => return None,
        })
    }
}

/// A syntax error. The parser builds these; [`SyntaxError::diagnostic`] words them.
#[derive(Clone, Debug, PartialEq)]
pub enum SyntaxError {
    /// Something else than `expected` at this place; `found` describes the token there.
    Expected {
        expected: Expected,
        found: Option<String>,
    },
    /// A line starts with a word that is no statement keyword.
    UnknownStatement { word: String },
    /// A line starts with something that is not a word (`= 3`, `)`).
    ExpectedStatement,
    /// A `"` with no closing one on its line.
    UnterminatedString,
    /// A character outside ASCII letters, digits and `_` inside or at the start of a name.
    NonAsciiName { ch: char },
    /// A character that starts no token (`@`, `$`, `é` outside a name).
    UnexpectedCharacter { ch: char },
    /// A number too large to be finite (`1e999`).
    NumberOutOfRange,
    /// Parentheses, brackets or signs nested past [`crate::MAX_NESTING`].
    ExpressionTooDeep,
    /// More binary operators than [`crate::MAX_OPERATORS`] in one expression.
    TooManyOperators,
    /// `for`, `case` and `component` blocks nested past [`crate::MAX_BLOCK_DEPTH`].
    BlocksTooDeep,
    /// A byte order mark that is not at the start of the file.
    MisplacedByteOrderMark,
    /// More errors than [`crate::MAX_SYNTAX_ERRORS`]: the rest are not reported.
    TooManyErrors,
}

impl SyntaxError {
    /// One of each error (for the corpus test); the messages' fixed parts do not depend on
    /// the fields chosen here.
    pub fn all() -> Vec<SyntaxError> {
        let mut all: Vec<SyntaxError> = Expected::ALL
            .iter()
            .map(|&expected| SyntaxError::Expected {
                expected,
                found: None,
            })
            .collect();
        all.extend([
            SyntaxError::UnknownStatement {
                word: String::new(),
            },
            SyntaxError::ExpectedStatement,
            SyntaxError::UnterminatedString,
            SyntaxError::NonAsciiName { ch: 'ö' },
            SyntaxError::UnexpectedCharacter { ch: '@' },
            SyntaxError::NumberOutOfRange,
            SyntaxError::ExpressionTooDeep,
            SyntaxError::TooManyOperators,
            SyntaxError::BlocksTooDeep,
            SyntaxError::MisplacedByteOrderMark,
            SyntaxError::TooManyErrors,
        ]);
        all
    }

    /// The part of the message that every instance shows (what the corpus test looks for).
    pub fn fixed_text(&self) -> String {
        match self {
            SyntaxError::Expected { expected, .. } => {
                format!("expected {}, found", expected.words())
            }
            SyntaxError::UnknownStatement { .. } => "unknown statement `".into(),
            SyntaxError::NonAsciiName { .. } => "cannot be part of a name".into(),
            SyntaxError::UnexpectedCharacter { .. } => "unexpected character".into(),
            other => other.message(),
        }
    }

    pub fn message(&self) -> String {
        match self {
            SyntaxError::Expected { expected, found } => match found {
                Some(found) => format!("expected {}, found {found}", expected.words()),
                None => format!("expected {}", expected.words()),
            },
            SyntaxError::UnknownStatement { word } => format!("unknown statement `{word}`"),
            SyntaxError::ExpectedStatement => "expected a statement".into(),
            SyntaxError::UnterminatedString => "unterminated string".into(),
            SyntaxError::NonAsciiName { ch } => {
                format!("`{ch}` ({}) cannot be part of a name", code_point(*ch))
            }
            SyntaxError::UnexpectedCharacter { ch } => {
                format!(
                    "unexpected character `{}` ({})",
                    ch.escape_debug(),
                    code_point(*ch)
                )
            }
            SyntaxError::NumberOutOfRange => "number too large".into(),
            SyntaxError::ExpressionTooDeep => format!(
                "expression nested more than {} levels deep",
                crate::MAX_NESTING
            ),
            SyntaxError::TooManyOperators => format!(
                "more than {} operators in one expression",
                crate::MAX_OPERATORS
            ),
            SyntaxError::BlocksTooDeep => {
                format!(
                    "blocks nested more than {} levels deep",
                    crate::MAX_BLOCK_DEPTH
                )
            }
            SyntaxError::MisplacedByteOrderMark => {
                "a byte order mark in the middle of the file".into()
            }
            SyntaxError::TooManyErrors => format!(
                "more than {} syntax errors; the rest are not reported",
                crate::MAX_SYNTAX_ERRORS
            ),
        }
    }

    fn hint(&self) -> Option<String> {
        Some(match self {
            SyntaxError::Expected { expected, .. } => expected.hint()?.to_string(),
            SyntaxError::UnknownStatement { word } => {
                match crate::suggest(word, statement_keywords()) {
                    Some(s) => format!("did you mean `{s}`?"),
                    None => statement_list(),
                }
            }
            SyntaxError::ExpectedStatement => statement_list(),
            SyntaxError::UnterminatedString => "close the string with `\"` on the same line".into(),
            SyntaxError::NonAsciiName { .. } => {
                "names are ASCII letters, digits and `_` (and do not start with a digit)".into()
            }
            SyntaxError::UnexpectedCharacter { .. } => {
                "outside strings and comments, a file is ASCII names, numbers and operators".into()
            }
            SyntaxError::NumberOutOfRange => {
                "every value must be finite (at most about 1.8e308)".into()
            }
            SyntaxError::ExpressionTooDeep | SyntaxError::TooManyOperators => {
                "split the expression with `let` statements".into()
            }
            SyntaxError::BlocksTooDeep => {
                "flatten the blocks: a component can use other components".into()
            }
            SyntaxError::MisplacedByteOrderMark => {
                "delete it: a byte order mark may only start a file".into()
            }
            SyntaxError::TooManyErrors => "fix these first".into(),
        })
    }

    /// The error as a diagnostic at `span`.
    pub fn diagnostic(&self, span: Span) -> Diagnostic {
        let d = Diagnostic::error(span, self.message());
        match self.hint() {
            Some(h) => d.with_hint(h),
            None => d,
        }
    }
}

fn statement_list() -> String {
    format!(
        "a statement starts with one of: {}",
        statement_keywords().collect::<Vec<_>>().join(", ")
    )
}

/// `U+00F6`.
fn code_point(ch: char) -> String {
    format!("U+{:04X}", ch as u32)
}
