//! Text from a request or a file, made safe for a log line, a status text or the heartbeat
//! (docs/INPUTS.md, "Text in logs and status texts"): every control character (C0, DEL, C1),
//! line and paragraph separator and bidirectional or zero-width format character is written as
//! an escape (`\n`, `\r`, `\t`, else `\u{1b}`), and the text is bounded. A forged category such
//! as `"x\nERROR forged"` therefore stays on its own line, and ESC never reaches a terminal.
//!
//! Escaping is idempotent (its output holds no character it would escape), so text escaped
//! where an error is formatted can pass another escape on its way to a log unchanged.

use std::fmt;

/// Characters kept from an escaped text before it is cut (with `…` appended).
pub const DEFAULT_MAX_CHARS: usize = 96;

/// Whether `c` is written as an escape: controls, separators and invisible format characters
/// that reorder or hide text.
pub fn needs_escape(c: char) -> bool {
    c.is_control()
        || matches!(c, '\u{2028}' | '\u{2029}' | '\u{200b}'..='\u{200f}' | '\u{202a}'..='\u{202e}')
        || matches!(c, '\u{2060}'..='\u{2064}' | '\u{2066}'..='\u{2069}' | '\u{feff}')
}

/// `text` as it may be shown: escaped, at most `max_chars` characters of it (then `…`).
#[derive(Debug, Clone, Copy)]
pub struct Escaped<'a> {
    text: &'a str,
    max_chars: usize,
}

/// `text` escaped and bounded to [`DEFAULT_MAX_CHARS`] characters.
pub fn escaped(text: &str) -> Escaped<'_> {
    Escaped { text, max_chars: DEFAULT_MAX_CHARS }
}

/// `text` escaped and bounded to `max_chars` characters.
pub fn escaped_max(text: &str, max_chars: usize) -> Escaped<'_> {
    Escaped { text, max_chars }
}

impl fmt::Display for Escaped<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (n, c) in self.text.chars().enumerate() {
            if n == self.max_chars {
                return f.write_str("…");
            }
            match c {
                '\n' => f.write_str("\\n")?,
                '\r' => f.write_str("\\r")?,
                '\t' => f.write_str("\\t")?,
                c if needs_escape(c) => write!(f, "\\u{{{:x}}}", c as u32)?,
                c => fmt::Write::write_char(f, c)?,
            }
        }
        Ok(())
    }
}

/// Replace, in a NUL-terminated UTF-8 byte array, every byte of a character that
/// [`needs_escape`] (and every byte that is not UTF-8) with `?`, in place and without
/// allocating: for fixed texts that come from elsewhere (a response's error text on its way to
/// the heartbeat). Bytes after the first NUL are left as they are.
#[cfg_attr(not(feature = "ipc"), allow(dead_code))] // the heartbeat's (feature ipc)
pub(crate) fn scrub(bytes: &mut [u8]) {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    let mut i = 0;
    while i < end {
        let width = match bytes[i] {
            0x00..=0x7f => 1,
            0xc2..=0xdf => 2,
            0xe0..=0xef => 3,
            0xf0..=0xf4 => 4,
            _ => 0,
        };
        let c = (width > 0 && i + width <= end)
            .then(|| std::str::from_utf8(&bytes[i..i + width]).ok())
            .flatten()
            .and_then(|s| s.chars().next());
        match c {
            Some(c) => {
                if needs_escape(c) {
                    bytes[i..i + width].fill(b'?');
                }
                i += width;
            }
            None => {
                bytes[i] = b'?';
                i += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn controls_newlines_and_escapes_are_written_as_escapes() {
        let s = escaped("x\nERROR forged\r\u{1b}[31mred\u{7f}\u{85}\u{202e}").to_string();
        assert_eq!(s, "x\\nERROR forged\\r\\u{1b}[31mred\\u{7f}\\u{85}\\u{202e}");
        assert!(!s.chars().any(needs_escape));
        assert_eq!(escaped(&s).to_string(), s, "idempotent");
        assert_eq!(escaped("mug").to_string(), "mug");
        assert_eq!(escaped("ünïcødé ok").to_string(), "ünïcødé ok");
    }

    #[test]
    fn text_is_bounded() {
        let long = "a".repeat(1000);
        assert_eq!(escaped(&long).to_string().chars().count(), DEFAULT_MAX_CHARS + 1);
        assert_eq!(escaped_max("abcdef", 3).to_string(), "abc…");
    }

    #[test]
    fn scrub_replaces_controls_in_place() {
        let mut b = *b"ok\nERROR \x1b[0m\xff\0rest\n";
        scrub(&mut b);
        assert_eq!(&b, b"ok?ERROR ?[0m?\0rest\n");
        let mut u = [0u8; 16];
        u[..6].copy_from_slice("é\u{2028}x".as_bytes());
        scrub(&mut u);
        assert_eq!(&u[..6], "é???x".as_bytes());
    }
}
