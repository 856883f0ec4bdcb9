//! The lexer: every decision about characters. What is trivia (spaces, tabs, a `\` before a
//! line break, `#` comments), where a name, a number or a string ends, what separates
//! statements, and what the token at a position is (for the parser's messages and its
//! recovery).
//!
//! It works on bytes at positions the parser asks about rather than producing a token
//! list first, because the grammar is whitespace-sensitive in places (a unit `kN*s/m` has
//! no spaces inside; `1..n` is a number and a range) and the parser knows which: a
//! position-based lexer keeps the tree allocation the only allocation.

/// What the token at a position is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Tok {
    /// An ASCII name.
    Ident,
    /// An ASCII name that runs into a non-ASCII letter or digit, or such a character
    /// alone: `ch` at byte `at`.
    BadName {
        ch: char,
        at: usize,
    },
    Number,
    /// A complete string.
    String,
    /// A `"` with no closing `"` on its line (the token runs to the line's end).
    OpenString,
    /// A line break (`\n`, `\r\n` or `\r`).
    Newline,
    /// One of `; , = ( ) [ ] { } + - * / ^ .` or `..`.
    Punct,
    /// A character that starts no token.
    Unknown(char),
    Eof,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Token {
    pub kind: Tok,
    pub start: usize,
    pub end: usize,
}

pub(crate) fn is_ident_start(b: u8) -> bool {
    b.is_ascii_alphabetic() || b == b'_'
}

pub(crate) fn is_ident_char(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

#[derive(Clone, Copy)]
pub(crate) struct Lexer<'s> {
    pub src: &'s str,
    pub b: &'s [u8],
}

impl<'s> Lexer<'s> {
    pub fn new(src: &'s str) -> Self {
        Lexer {
            src,
            b: src.as_bytes(),
        }
    }

    /// The byte at `i`, or 0 past the end.
    pub fn at(&self, i: usize) -> u8 {
        self.b.get(i).copied().unwrap_or(0)
    }

    /// Skips trivia from `i`: spaces, tabs, a `\` before a line break, comments.
    pub fn skip_trivia(&self, mut i: usize) -> usize {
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

    /// The end of the statement separator (a line break or `;`) at `i`, if any.
    pub fn sep_end(&self, i: usize) -> Option<usize> {
        match self.at(i) {
            b';' => Some(i + 1),
            _ => self.newline_end(i),
        }
    }

    /// The end of the line break at `i`, if any.
    pub fn newline_end(&self, i: usize) -> Option<usize> {
        match self.at(i) {
            b'\n' => Some(i + 1),
            b'\r' if self.at(i + 1) == b'\n' => Some(i + 2),
            b'\r' => Some(i + 1),
            _ => None,
        }
    }

    /// The end of the ASCII name starting at `i`, if one does.
    pub fn ident_end(&self, i: usize) -> Option<usize> {
        if !is_ident_start(self.at(i)) {
            return None;
        }
        let mut j = i + 1;
        while is_ident_char(self.at(j)) {
            j += 1;
        }
        Some(j)
    }

    /// The character starting at byte `i` (which is a char boundary).
    pub fn char_at(&self, i: usize) -> Option<char> {
        self.src.get(i..).and_then(|s| s.chars().next())
    }

    /// A non-ASCII letter or digit at `i`, which would make a name not ASCII.
    pub fn non_ascii_name_char(&self, i: usize) -> Option<char> {
        if self.at(i) < 0x80 {
            return None;
        }
        self.char_at(i).filter(|c| c.is_alphanumeric())
    }

    /// `(digits ("." digits)? | "." digits) (("e"|"E") ("+"|"-")? digits)?` at `start`.
    /// `1.` without digits after the dot is the number `1` (`1..n` is a range), and an
    /// exponent without digits is not part of the number.
    pub fn number_end(&self, start: usize) -> Option<usize> {
        let digits_end = |mut i: usize| {
            while self.at(i).is_ascii_digit() {
                i += 1;
            }
            i
        };
        let mut i = digits_end(start);
        if i > start {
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

    /// The string at `start` (a `"`): `Ok(end)` after the closing quote, or `Err(end)`,
    /// the end of the line, when it has none. Only ASCII bytes end it, so byte scanning
    /// keeps UTF-8 text whole.
    pub fn string_end(&self, start: usize) -> Result<usize, usize> {
        let mut i = start + 1;
        loop {
            match self.at(i) {
                b'"' => return Ok(i + 1),
                b'\n' | b'\r' => return Err(i),
                _ if i >= self.b.len() => return Err(i),
                _ => i += 1,
            }
        }
    }

    /// The token at `i` (where no trivia starts).
    pub fn token(&self, i: usize) -> Token {
        let tok = |kind, end| Token {
            kind,
            start: i,
            end,
        };
        if i >= self.b.len() {
            return tok(Tok::Eof, i);
        }
        let b = self.b[i];
        if let Some(end) = self.newline_end(i) {
            return tok(Tok::Newline, end);
        }
        if let Some(end) = self.ident_end(i) {
            if let Some(ch) = self.non_ascii_name_char(end) {
                return tok(Tok::BadName { ch, at: end }, end + ch.len_utf8());
            }
            return tok(Tok::Ident, end);
        }
        if let Some(end) = self.number_end(i) {
            return tok(Tok::Number, end);
        }
        match b {
            b'"' => match self.string_end(i) {
                Ok(end) => tok(Tok::String, end),
                Err(end) => tok(Tok::OpenString, end),
            },
            b'.' if self.at(i + 1) == b'.' => tok(Tok::Punct, i + 2),
            b';' | b',' | b'=' | b'(' | b')' | b'[' | b']' | b'{' | b'}' | b'+' | b'-' | b'*'
            | b'/' | b'^' | b'.' => tok(Tok::Punct, i + 1),
            _ => {
                let ch = self.char_at(i).unwrap_or('\u{fffd}');
                let end = i + ch.len_utf8();
                if ch.is_alphanumeric() && !ch.is_ascii() {
                    tok(Tok::BadName { ch, at: i }, end)
                } else {
                    tok(Tok::Unknown(ch), end)
                }
            }
        }
    }

    /// The token's text, shortened for a message: "`foo`", "a number", "the end of the line".
    pub fn describe(&self, t: Token) -> String {
        match t.kind {
            Tok::Eof => "the end of the file".into(),
            Tok::Newline => "the end of the line".into(),
            Tok::Number => "a number".into(),
            Tok::String | Tok::OpenString => "a string".into(),
            _ => {
                let text = &self.src[t.start..t.end];
                if text.chars().count() > 20 {
                    let short: String = text.chars().take(20).collect();
                    format!("`{short}...`")
                } else {
                    format!("`{text}`")
                }
            }
        }
    }
}
