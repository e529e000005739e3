//! Stage 1: map the caption to a sequence of lexer symbols.
//!
//! Every input character becomes one symbol (`u32`): ASCII and word characters stay
//! themselves, whitespace-like and untokenizable characters become `' '`, the soft hyphen
//! and nothing else is deleted, and characters that the official tool rewrites become
//! the sentinels below. The classes come from the official tool's output on `q<c>z` for
//! every BMP code point (see `tables.rs`); characters outside the BMP (emoji) behave as
//! whitespace.

use super::tables::{SPACE, SYMBOL};

/// Sentinel symbols (outside the Unicode range, so they cannot collide with input).
pub(crate) const DASH: u32 = 0x11_0000; // en/em dash, horizontal bar, cp1252 0x96/0x97 -> `--`
pub(crate) const ELLIPSIS: u32 = 0x11_0001; // U+2026 -> `...`
pub(crate) const CENTS: u32 = 0x11_0002; // U+00A2 -> `cents`
pub(crate) const POUND: u32 = 0x11_0003; // U+00A3 -> `#` (a token of its own)
pub(crate) const DOLLAR: u32 = 0x11_0004; // euro, currency sign, U+20A0, cp1252 0x80 -> `$`
pub(crate) const FRAC_BASE: u32 = 0x11_0010; // + index into FRACTIONS
pub(crate) const LT: u32 = 0x11_0005; // `&lt;` -> `<` (never starts a tag)
pub(crate) const GT: u32 = 0x11_0006; // `&gt;` -> `>`
pub(crate) const APOS91: u32 = 0x11_0007; // cp1252 0x91: an opening quote (kept verbatim inside tokens)
pub(crate) const APOS92: u32 = 0x11_0008; // cp1252 0x92: an apostrophe (kept verbatim inside tokens)
pub(crate) const APOS_ENT: u32 = 0x11_0009; // `&apos;`: an apostrophe like U+2019, kept verbatim
pub(crate) const SYM_FLAG: u32 = 0x20_0000; // | code point: a symbol that is a token by itself
pub(crate) const ENT_FLAG: u32 = 0x40_0000; // | code point: part of a letter entity (`&eacute;`), a word character

pub(crate) const FRACTIONS: [&str; 5] = ["1/4", "1/2", "3/4", "1/3", "2/3"];

fn in_ranges(table: &[(u16, u16)], c: u32) -> bool {
    if c > 0xFFFF {
        return false;
    }
    let c = c as u16;
    table
        .binary_search_by(|&(lo, hi)| {
            if hi < c {
                std::cmp::Ordering::Less
            } else if lo > c {
                std::cmp::Ordering::Greater
            } else {
                std::cmp::Ordering::Equal
            }
        })
        .is_ok()
}

/// Named HTML entities the official tool decodes (any case).
const ENTITIES: [(&str, u32); 8] = [
    ("&amp;", '&' as u32),
    ("&lt;", LT),
    ("&gt;", GT),
    ("&quot;", '"' as u32),
    ("&apos;", APOS_ENT),
    ("&nbsp;", ' ' as u32),
    ("&mdash;", DASH),
    ("&ndash;", DASH),
];

/// Letter entities (`&eacute;`, `&Ouml;`) are kept verbatim as part of a word.
fn letter_entity(rest: &[u8]) -> Option<usize> {
    let end = rest.iter().take(12).position(|&b| b == b';')?;
    let name = &rest[1..end];
    if name.is_empty() || !name[0].is_ascii_alphabetic() {
        return None;
    }
    const SUFFIXES: [&[u8]; 8] = [
        b"acute", b"grave", b"circ", b"uml", b"tilde", b"ring", b"cedil", b"slash",
    ];
    for suf in SUFFIXES {
        if name.len() == suf.len() + 1 && name[1..].eq_ignore_ascii_case(suf) {
            return Some(end + 1);
        }
    }
    None
}

/// Appends the symbols of `text` to `out` (cleared first).
pub(crate) fn normalise(text: &str, out: &mut Vec<u32>) {
    out.clear();
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let b = bytes[i];
        if b < 0x80 {
            i += 1;
            let sym = match b {
                b'&' => {
                    let rest = &bytes[i - 1..];
                    let mut hit = None;
                    for (name, s) in ENTITIES {
                        // any case, but `A&GT;` glued to capitals is left to the A&W rule
                        let m = rest.len() >= name.len()
                            && rest[..name.len()].eq_ignore_ascii_case(name.as_bytes())
                            && !(rest[1].is_ascii_uppercase()
                                && i >= 2
                                && bytes[i - 2].is_ascii_uppercase()
                                && !(name == "&amp;"
                                    && rest
                                        .get(name.len())
                                        .is_some_and(|b| b.is_ascii_uppercase())));
                        if m {
                            hit = Some((name.len(), s));
                            break;
                        }
                    }
                    match hit {
                        Some((len, s)) => {
                            i += len - 1;
                            s
                        }
                        None => match letter_entity(rest) {
                            Some(len) => {
                                for &b in &rest[..len] {
                                    out.push(ENT_FLAG | b as u32);
                                }
                                i += len - 1;
                                continue;
                            }
                            None => '&' as u32,
                        },
                    }
                }
                0x21..=0x7E => b as u32,
                _ => ' ' as u32, // controls, DEL, space
            };
            out.push(sym);
            continue;
        }
        let ch = text[i..].chars().next().unwrap();
        i += ch.len_utf8();
        let c = ch as u32;
        let sym = match c {
            0xAD => continue, // soft hyphen: deleted, joins
            0x80 | 0xA4 | 0x20A0 | 0x20AC => DOLLAR,
            0xA2 => CENTS,
            0xA3 => POUND,
            0x91 => APOS91,
            0x92 => APOS92,
            0x2018 | 0x2019 | 0x201B => c, // apostrophe-like, kept verbatim inside tokens
            0x2039 | 0x203A => '"' as u32, // single guillemets: quotes, dropped
            0x93 | 0x94 | 0xAB | 0xBB | 0x201C | 0x201D => '"' as u32,
            0x96 | 0x97 | 0x2013 | 0x2014 | 0x2015 => DASH,
            0x2026 => ELLIPSIS,
            0x2010 | 0x2011 => c, // hyphens: joined like `-`, kept verbatim
            0x2044 => c,          // fraction slash: joins digits (`1⁄2`)
            0xBC => FRAC_BASE,
            0xBD => FRAC_BASE + 1,
            0xBE => FRAC_BASE + 2,
            0x2153 => FRAC_BASE + 3,
            0x2154 => FRAC_BASE + 4,
            _ if c > 0xFFFF => ' ' as u32,
            _ if in_ranges(SPACE, c) => ' ' as u32,
            _ if in_ranges(SYMBOL, c) => SYM_FLAG | c,
            _ => c,
        };
        out.push(sym);
    }
}
