//! Shared pieces of the readers: the file being read (for messages), line splitting with line
//! numbers, and number parsing with messages that show the offending bytes.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use crate::MeshError;

/// The file a reader works on: its path for messages and its stem for default group names.
pub(crate) struct Source<'a> {
    /// The file, as named in every error.
    pub path: &'a Path,
}

impl Source<'_> {
    /// A parse error at a one-based line (or `None` for binary data).
    pub fn error(&self, line: Option<usize>, message: impl Into<String>) -> MeshError {
        MeshError::Parse {
            path: self.path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    /// A parse error at a one-based line of a text file.
    pub fn at(&self, line: usize, message: impl Into<String>) -> MeshError {
        self.error(Some(line), message)
    }

    /// A parse error without a line number.
    pub fn whole(&self, message: impl Into<String>) -> MeshError {
        self.error(None, message)
    }

    /// The group name for faces the file does not put in a named group: the file stem.
    pub fn default_group(&self) -> String {
        match self.path.file_stem() {
            Some(stem) if !stem.is_empty() => stem.to_string_lossy().into_owned(),
            _ => "mesh".to_string(),
        }
    }

    /// The owned path, for error variants.
    pub fn path_buf(&self) -> PathBuf {
        self.path.to_path_buf()
    }
}

/// Rejects UTF-16 text (recognised by its byte-order mark): nape's text formats are ASCII or
/// UTF-8.
pub(crate) fn reject_utf16(bytes: &[u8], src: &Source, format: &str) -> Result<(), MeshError> {
    if bytes.starts_with(b"\xFF\xFE") || bytes.starts_with(b"\xFE\xFF") {
        return Err(src.whole(format!(
            "the file is UTF-16 text; {format} files must be ASCII or UTF-8 (re-save it as UTF-8)"
        )));
    }
    Ok(())
}

/// The bytes without a leading UTF-8 byte-order mark.
pub(crate) fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

/// Lines of a byte buffer with their one-based numbers; `\n`, `\r\n` and a lone `\r` (old Mac
/// files) each end a line.
pub(crate) struct Lines<'a> {
    rest: &'a [u8],
    number: usize,
}

impl<'a> Lines<'a> {
    /// Lines of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Lines {
            rest: bytes,
            number: 0,
        }
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        self.number += 1;
        let (line, rest) = match self.rest.iter().position(|&b| b == b'\n' || b == b'\r') {
            Some(i) => {
                let crlf = self.rest[i] == b'\r' && self.rest.get(i + 1) == Some(&b'\n');
                (&self.rest[..i], &self.rest[i + 1 + usize::from(crlf)..])
            }
            None => (self.rest, &self.rest[self.rest.len()..]),
        };
        self.rest = rest;
        Some((self.number, line))
    }
}

/// Whitespace-separated tokens of a line.
pub(crate) fn tokens(line: &[u8]) -> impl Iterator<Item = &[u8]> {
    line.split(|b| b.is_ascii_whitespace())
        .filter(|t| !t.is_empty())
}

/// The line with leading and trailing ASCII whitespace removed.
pub(crate) fn trim(line: &[u8]) -> &[u8] {
    line.trim_ascii()
}

/// A token as shown in messages: quoted, non-printable bytes escaped, long tokens cut.
pub(crate) fn show(token: &[u8]) -> String {
    const MAX: usize = 40;
    let cut = token.len() > MAX;
    let shown: String = token[..token.len().min(MAX)].escape_ascii().to_string();
    if cut {
        format!("\"{shown}...\"")
    } else {
        format!("\"{shown}\"")
    }
}

/// A token as UTF-8 text, or a message saying it is not text.
fn as_text<'t>(token: &'t [u8], what: &str) -> Result<&'t str, String> {
    std::str::from_utf8(token).map_err(|_| {
        format!(
            "expected {what}, found non-UTF-8 bytes {} (binary data?)",
            show(token)
        )
    })
}

/// Parses a finite floating-point coordinate.
pub(crate) fn parse_coordinate(token: &[u8]) -> Result<f64, String> {
    let text = as_text(token, "a number")?;
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("coordinate {} is not a finite number", show(token))),
        Err(_) => Err(format!("expected a number, found {}", show(token))),
    }
}

/// Parses a signed integer (an index or a count).
pub(crate) fn parse_integer(token: &[u8], what: &str) -> Result<i64, String> {
    let text = as_text(token, what)?;
    text.parse::<i64>().map_err(|e| match e.kind() {
        std::num::IntErrorKind::PosOverflow | std::num::IntErrorKind::NegOverflow => {
            let what = what
                .strip_prefix("a ")
                .or(what.strip_prefix("an "))
                .unwrap_or(what);
            format!("{what} {} is too large", show(token))
        }
        _ => format!("expected {what}, found {}", show(token)),
    })
}

/// Lossy UTF-8 text of a name (group names may be in any encoding).
pub(crate) fn name_text(bytes: &[u8]) -> String {
    match String::from_utf8_lossy(trim(bytes)) {
        Cow::Borrowed(s) => s.to_string(),
        Cow::Owned(s) => s,
    }
}

/// Makes a group name writable on one line: control characters become `_`, surrounding
/// whitespace is trimmed, and an empty name becomes `default`.
pub(crate) fn sanitize_name(name: &str) -> Cow<'_, str> {
    let clean = name.trim();
    if clean.is_empty() {
        return Cow::Borrowed("default");
    }
    if clean.chars().any(char::is_control) {
        Cow::Owned(
            clean
                .chars()
                .map(|c| if c.is_control() { '_' } else { c })
                .collect(),
        )
    } else {
        Cow::Borrowed(clean)
    }
}

/// Writes an `f64` so that parsing it back gives the same value: Rust's shortest round-trip
/// representation, in plain notation for ordinary magnitudes and exponent notation for very
/// large or very small ones.
pub(crate) struct Exact(pub f64);

impl std::fmt::Display for Exact {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || (1e-5..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_number_from_one_and_strip_carriage_returns() {
        let lines: Vec<_> = Lines::new(b"a\r\nb\n\nc\rd\r").collect();
        let expected: Vec<(usize, &[u8])> =
            vec![(1, b"a"), (2, b"b"), (3, b""), (4, b"c"), (5, b"d")];
        assert_eq!(lines, expected);
    }

    #[test]
    fn coordinates_reject_garbage_and_non_finite_values() {
        assert_eq!(parse_coordinate(b"-1.5e3"), Ok(-1500.0));
        assert!(
            parse_coordinate(b"nan")
                .unwrap_err()
                .contains("not a finite number")
        );
        assert!(
            parse_coordinate(b"inf")
                .unwrap_err()
                .contains("not a finite number")
        );
        assert!(
            parse_coordinate(b"1,5")
                .unwrap_err()
                .contains("expected a number")
        );
        assert!(
            parse_coordinate(b"\xff\xfe")
                .unwrap_err()
                .contains("non-UTF-8")
        );
    }

    #[test]
    fn exact_formatting_round_trips() {
        for x in [
            0.1,
            -0.0,
            1e-300,
            5e-324,
            1e300,
            f64::MAX,
            123456.789,
            1.0 / 3.0,
        ] {
            let s = Exact(x).to_string();
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
        assert_eq!(Exact(0.25).to_string(), "0.25");
        assert_eq!(Exact(1e-300).to_string(), "1e-300");
    }

    #[test]
    fn names_are_sanitized_for_one_line() {
        assert_eq!(sanitize_name("  a b\nc "), "a b_c");
        assert_eq!(sanitize_name(" "), "default");
    }
}
