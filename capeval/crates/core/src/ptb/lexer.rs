//! Stage 2: cut the symbol sequence into PTB tokens.
//!
//! The scanner hands each token to a sink as a `&str`; the sink lowercases it and drops
//! the punctuation tokens the wrapper removes. Tokens that the wrapper always drops
//! (quotes, single `.` `,` `:` `;` `-`, `--`, `...`) are skipped without being emitted.
//! Every rule here was derived from the official tool's output on probe captions.

use super::normalise::{
    APOS91, APOS92, APOS_ENT, CENTS, DASH, DOLLAR, ELLIPSIS, ENT_FLAG, FRACTIONS, FRAC_BASE, GT,
    LT, POUND, SYM_FLAG,
};
use super::words::{ABBREV_ANY, ABBREV_CAP, ABBREV_NUM, SENTENCE_STARTERS, SPLIT_WORDS, URL_TLDS};

const NBSP: char = '\u{a0}';
const SP: u32 = ' ' as u32;

#[inline]
fn is_word(c: u32) -> bool {
    if c < 0x80 {
        (c as u8).is_ascii_alphanumeric()
    } else if c < 0x11_0000 {
        !matches!(c, 0x2010 | 0x2011 | 0x2018 | 0x2019 | 0x201B | 0x2044)
    } else {
        c & ENT_FLAG != 0
    }
}
#[inline]
fn is_digit(c: u32) -> bool {
    (b'0' as u32..=b'9' as u32).contains(&c)
}
#[inline]
fn is_alpha(c: u32) -> bool {
    c < 0x80 && (c as u8).is_ascii_alphabetic()
}
#[inline]
fn is_alnum(c: u32) -> bool {
    c < 0x80 && (c as u8).is_ascii_alphanumeric()
}
#[inline]
fn is_upper(c: u32) -> bool {
    c < 0x80 && (c as u8).is_ascii_uppercase()
}
/// Apostrophes (`'`, `’`, cp1252 0x92).
#[inline]
fn is_close(c: u32) -> bool {
    c == '\'' as u32 || c == 0x2019 || c == APOS92 || c == APOS_ENT
}
/// Opening single quotes that still make `n't` (`` ` ``, `‘`, `‛`, cp1252 0x91).
#[inline]
fn is_open(c: u32) -> bool {
    c == '`' as u32 || c == 0x2018 || c == 0x201B || c == APOS91
}
#[inline]
fn is_hyphen(c: u32) -> bool {
    c == '-' as u32 || c == 0x2010 || c == 0x2011
}
#[inline]
fn ch(c: u32) -> char {
    char::from_u32(c & !(SYM_FLAG | ENT_FLAG)).unwrap_or(' ')
}
#[inline]
fn lc(c: u32) -> char {
    ch(c).to_ascii_lowercase()
}

pub(crate) struct Lexer<'a, F: FnMut(&str)> {
    s: &'a [u32],
    /// Symbols of the next non-blank line: the official lexer looks across the newline.
    next: &'a [u32],
    sink: F,
    buf: String,
    /// Whether the line has an `@` at all: most captions need no e-mail scan.
    has_at: bool,
}

impl<'a, F: FnMut(&str)> Lexer<'a, F> {
    pub(crate) fn new(s: &'a [u32], next: &'a [u32], sink: F) -> Self {
        Lexer {
            s,
            next,
            sink,
            buf: String::with_capacity(64),
            has_at: s.contains(&('@' as u32)),
        }
    }

    #[inline]
    fn at(&self, i: usize) -> u32 {
        if i < self.s.len() {
            self.s[i]
        } else {
            SP
        }
    }

    #[inline]
    fn lat(&self, i: usize) -> char {
        lc(self.at(i))
    }

    /// Does the text at `i` spell `word` (ASCII, case-insensitive)?
    fn spells(&self, i: usize, word: &str) -> bool {
        word.bytes()
            .enumerate()
            .all(|(k, b)| self.lat(i + k) == b as char)
    }

    /// The first non-space symbol after position `i` (which must be a space or the end),
    /// looking into the next line when this one ends: (slice, index).
    fn following(&self, mut i: usize) -> Option<(&'a [u32], usize)> {
        let n = self.s.len();
        if i < n && self.s[i] != SP {
            return None;
        }
        while i < n && self.s[i] == SP {
            i += 1;
        }
        if i < n {
            return Some((self.s, i));
        }
        let k = self.next.iter().position(|&c| c != SP)?;
        Some((self.next, k))
    }

    fn push_raw(&mut self, c: u32) {
        match c {
            APOS91 => self.buf.push('\u{91}'),
            APOS92 => self.buf.push('\u{92}'),
            APOS_ENT => self.buf.push_str("&apos;"),
            _ => self.buf.push(ch(c)),
        }
    }

    fn emit_range(&mut self, a: usize, b: usize) {
        self.buf.clear();
        for k in a..b {
            self.push_raw(self.s[k]);
        }
        if !self.buf.is_empty() {
            (self.sink)(&self.buf);
        }
    }

    fn emit_str(&mut self, t: &str) {
        (self.sink)(t);
    }

    fn run_len(&self, i: usize, c: u32) -> usize {
        self.s[i..].iter().take_while(|&&x| x == c).count()
    }

    /// Lower-case ASCII copy of s[a..b] if it is all ASCII letters (at most 16).
    fn ascii_lower(&self, a: usize, b: usize, out: &mut [u8; 16]) -> Option<usize> {
        if b - a > 16 {
            return None;
        }
        for k in a..b {
            let c = self.s[k];
            if !is_alpha(c) {
                return None;
            }
            out[k - a] = (c as u8).to_ascii_lowercase();
        }
        Some(b - a)
    }

    fn is_word_in(&self, a: usize, b: usize, list: &[&str]) -> bool {
        let mut low = [0u8; 16];
        match self.ascii_lower(a, b, &mut low) {
            Some(l) => list.iter().any(|w| w.as_bytes() == &low[..l]),
            None => false,
        }
    }

    fn digits_end(&self, mut i: usize) -> usize {
        while i < self.s.len() && is_digit(self.s[i]) {
            i += 1;
        }
        i
    }

    // ----------------------------------------------------------------------------------
    // Periods after words
    // ----------------------------------------------------------------------------------

    /// Is the next word after the whitespace at `i` a capitalised sentence starter?
    fn starter_follows(&self, i: usize) -> bool {
        let Some((t, a)) = self.following(i) else {
            return false;
        };
        let n = t.len();
        let mut e = a;
        while e < n && is_alpha(t[e]) {
            e += 1;
        }
        if e == a || e - a > 16 || !is_upper(t[a]) || (e < n && is_word(t[e])) {
            return false;
        }
        let mut low = [0u8; 16];
        for k in a..e {
            low[k - a] = (t[k] as u8).to_ascii_lowercase();
        }
        let w = std::str::from_utf8(&low[..e - a]).unwrap();
        let caps_ok = (a + 1..e).all(|k| !is_upper(t[k])) || (a..e).all(|k| is_upper(t[k]));
        caps_ok && SENTENCE_STARTERS.contains(&w)
    }

    /// Does the word s[a..b] keep the period at s[b]?
    fn keeps_period(&self, a: usize, b: usize) -> bool {
        let len = b - a;
        if len == 1 && is_alpha(self.s[a]) {
            return !self.starter_follows(b + 1);
        }
        // acronyms: single letters separated by periods (u.s, e.g, a.m); ph.d
        if len >= 3 {
            let mut k = a;
            let mut ok = true;
            while k < b {
                if !is_alpha(self.s[k]) || (k + 1 < b && self.s[k + 1] != '.' as u32) {
                    ok = false;
                    break;
                }
                k += 2;
            }
            if ok && k == b + 1 {
                return true;
            }
            if len == 4 && self.spells(a, "ph.d") {
                return true;
            }
        }
        let mut low = [0u8; 16];
        let Some(l) = self.ascii_lower(a, b, &mut low) else {
            return false;
        };
        let w = std::str::from_utf8(&low[..l]).unwrap();
        if ABBREV_ANY.contains(&w) {
            return true;
        }
        if w == "mfg" {
            return !(a..b).all(|k| is_upper(self.s[k]));
        }
        if ABBREV_CAP.contains(&w) {
            return is_upper(self.s[a]);
        }
        if ABBREV_NUM.contains(&w) {
            if is_digit(self.at(b + 1)) {
                return true;
            }
            return matches!(self.following(b + 1), Some((t, k)) if is_digit(t[k]));
        }
        false
    }

    // ----------------------------------------------------------------------------------
    // Words
    // ----------------------------------------------------------------------------------

    /// Does the apostrophe at `j` join the word that starts at `i` (`o'clock`, `l'orange`,
    /// `ma'am`, `O'NEIL`)?
    fn apostrophe_joins(&self, i: usize, j: usize) -> bool {
        let pre = j - i;
        if !(i..j).all(|k| is_alpha(self.s[k])) || !is_alpha(self.at(j + 1)) {
            return false;
        }
        let vowel = |c: char| matches!(c, 'a' | 'e' | 'i' | 'o' | 'u');
        let first = self.lat(i);
        if pre == 1 && matches!(first, 'd' | 'l' | 'n' | 'o') {
            return true;
        }
        if pre == 1 && first == 'c' && self.spells(j + 1, "mon") {
            return true;
        }
        if pre == 1
            && is_upper(self.s[i])
            && first != 'i'
            && first != 'y'
            && !self.contraction_at(j + 1)
        {
            return true;
        }
        let x = self.lat(j - 1);
        let y = self.lat(j + 1);
        if (vowel(x) || x == 'y') && vowel(y) && pre >= 2 {
            return true;
        }
        if pre == 8 && self.spells(i, "graffiti") && self.spells(j + 1, "ed") {
            return true;
        }
        // capitals on both sides join, except a contraction at the end of the word
        if is_upper(self.s[j - 1]) && is_upper(self.at(j + 1)) && pre >= 2 && (vowel(x) || x == 'y')
        {
            let mut e = j + 1;
            while e < self.s.len() && is_alpha(self.s[e]) {
                e += 1;
            }
            let suf = e - (j + 1);
            let contraction = match suf {
                1 => matches!(y, 's' | 'm' | 'd') || (y == 't' && x == 'n'),
                2 => {
                    self.spells(j + 1, "re") || self.spells(j + 1, "ve") || self.spells(j + 1, "ll")
                }
                _ => false,
            };
            return !contraction;
        }
        false
    }

    /// Is the text at `k` (after an apostrophe) s, m, d, re, ve or ll ending the word?
    fn contraction_at(&self, k: usize) -> bool {
        let mut e = k;
        while e < self.s.len() && is_alpha(self.s[e]) {
            e += 1;
        }
        match e - k {
            1 => matches!(self.lat(k), 's' | 'm' | 'd'),
            2 => self.spells(k, "re") || self.spells(k, "ve") || self.spells(k, "ll"),
            _ => false,
        }
    }

    /// Does an `http://` / `https://` URL start at `k`?
    fn url_starts(&self, k: usize) -> bool {
        if self.lat(k) != 'h' || !self.spells(k, "http") {
            return false;
        }
        let m = if self.lat(k + 4) == 's' { k + 5 } else { k + 4 };
        self.at(m) == ':' as u32
            && self.at(m + 1) == '/' as u32
            && self.at(m + 2) == '/' as u32
            && self.url_char(self.at(m + 3))
            && {
                let mut e = m + 3;
                while e < self.s.len() && (is_alnum(self.s[e]) || self.s[e] == '-' as u32) {
                    e += 1;
                }
                self.at(e) == '.' as u32 && is_alnum(self.at(e + 1))
                    || self.at(e) == ':' as u32
                    || e >= m + 5
            }
    }

    fn url_char(&self, c: u32) -> bool {
        is_word(c) && c < 0x11_0000
            || matches!(
                ch(c),
                '.' | '/'
                    | ':'
                    | '?'
                    | '='
                    | '&'
                    | '%'
                    | '#'
                    | '_'
                    | '~'
                    | '-'
                    | '+'
                    | '@'
                    | '!'
                    | ','
                    | ';'
                    | '$'
                    | '*'
                    | '\''
            )
    }

    /// End of a URL starting at `i` (after url_starts).
    fn url_end(&self, i: usize) -> usize {
        let n = self.s.len();
        let mut e = i;
        while e < n && self.url_char(self.s[e]) {
            e += 1;
        }
        while matches!(ch(self.s[e - 1]), '.' | ',' | ';' | ':' | '!' | '?' | '\'') {
            e -= 1;
        }
        e
    }

    /// An e-mail address starting at `i`: returns its end.
    fn email(&self, i: usize) -> Option<usize> {
        if !self.has_at {
            return None;
        }
        let n = self.s.len();
        let local = |c: u32| is_alnum(c) || matches!(ch(c), '.' | '+' | '-' | '_');
        let mut j = i;
        while j < n && local(self.s[j]) {
            j += 1;
        }
        if j == i || self.at(j) != '@' as u32 || !is_alnum(self.at(j + 1)) {
            return None;
        }
        if !(i..j).any(|k| matches!(ch(self.s[k]), '+' | '_')) {
            return None; // plain a@b.c is an ordinary word
        }
        let mut e = j + 1;
        while e < n && (is_alnum(self.s[e]) || matches!(ch(self.s[e]), '.' | '-')) {
            e += 1;
        }
        while ch(self.s[e - 1]) == '.' {
            e -= 1;
        }
        Some(e)
    }

    /// End of the word starting at `i` (a word character). A run of letters, digits,
    /// `.` and `,` that contains a hyphen between word characters is one token
    /// (`plate.555-1234`, `on555.123.4567top3-4`).
    fn scan_word(&self, i: usize) -> usize {
        let j = self.scan_word_inner(i);
        let stop = self.at(j);
        if !matches!(ch(stop), '.' | ',') && !is_alnum(stop) {
            return j;
        }
        let n = self.s.len();
        let mut e = i;
        let mut hyphen = false;
        while e < n {
            let c = self.s[e];
            if is_alnum(c) || matches!(ch(c), '.' | ',') {
                e += 1;
            } else if c == '-' as u32
                && e > i
                && is_alnum(self.s[e - 1])
                && is_alnum(self.at(e + 1))
            {
                if e < j {
                    return j;
                }
                hyphen = true;
                e += 1;
            } else {
                break;
            }
        }
        if !hyphen {
            return j;
        }
        while e > j && matches!(ch(self.s[e - 1]), '.' | ',') {
            e -= 1;
        }
        e.max(j)
    }

    fn scan_word_inner(&self, i: usize) -> usize {
        let n = self.s.len();
        let mut j = i;
        // Whether everything so far is a number (digits and , . : between digits).
        let mut numeric = is_digit(self.s[i]);
        let mut num_mode = false; // inside a number after , . : or ⁄ : digits only
        let mut plain = true; // only ASCII letters, digits and periods so far
        let mut dotted = false;
        let mut after_at = false;
        let mut had_sep = false; // a , . : inside a number so far
        let mut slashes = 0; // `/` joined so far (at most two: a/b/c)
        let mut frac = false; // after digits/digits: no more - : /
        let all_numeric = |k: usize| {
            (i..k).all(|m| {
                is_digit(self.s[m]) || matches!(ch(self.s[m]), '-' | '/' | '.' | ',' | ':')
            })
        };
        loop {
            while j < n && is_word(self.s[j]) {
                let c = self.s[j];
                if num_mode && !is_digit(c) {
                    return j;
                }
                if !is_digit(c) {
                    numeric = false;
                }
                j += 1;
            }
            if j + 1 >= n {
                return j;
            }
            let c = self.s[j];
            let prev = self.s[j - 1];
            let next = self.s[j + 1];
            if c == '@' as u32 && next == '@' as u32 && j > i {
                j += self.run_len(j, c);
                continue;
            }
            if !(is_word(next) || c == '_' as u32 && next == '_' as u32) {
                return j;
            }
            let join = match ch(c) {
                '.' if after_at && (is_alnum(next)) => true,
                '.' => {
                    if !plain {
                        false
                    } else if is_digit(next) {
                        if numeric {
                            num_mode = true;
                            had_sep = true;
                            true
                        } else {
                            false
                        }
                    } else if numeric || self.is_word_in(i, j, ABBREV_NUM) && is_digit(next) {
                        false
                    } else {
                        dotted = true;
                        true
                    }
                }
                '-' | '\u{2010}' | '\u{2011}' if frac && is_digit(next) => false,
                ':' if frac => false,
                '-' | '\u{2010}' | '\u{2011}' => {
                    frac = false;
                    numeric = is_digit(next) && all_numeric(j);
                    num_mode = false;
                    plain = false;
                    true
                }
                '/' => {
                    if dotted || had_sep || slashes == 2 || self.s[j - 1] >= 0x80 {
                        false
                    } else {
                        slashes += 1;
                        if is_digit(prev) && is_digit(next) {
                            frac = true;
                        }
                        numeric = is_digit(next) && all_numeric(j);
                        num_mode = false;
                        plain = false;
                        true
                    }
                }
                '\u{2044}' => {
                    let ok = is_digit(prev) && is_digit(next) && numeric && slashes == 0;
                    if ok {
                        num_mode = true;
                    }
                    ok
                }
                '@' => {
                    after_at = true;
                    true
                }
                '!' | '?' => {
                    plain = false;
                    true
                }
                '_' => {
                    plain = false;
                    numeric = false;
                    is_word(next) && !dotted
                }
                ':' if j >= i + 6 && self.spells(j - 6, "mailto") => true,
                ',' | ':' => {
                    let ok = numeric && is_digit(next);
                    if ok {
                        num_mode = true;
                        had_sep = true;
                    }
                    ok
                }
                '&' | '+' => {
                    if is_upper(prev) && is_upper(next) && (i..j).all(|k| is_upper(self.s[k])) {
                        // A&W, AT&T, S&PA&W, A+B: capitals only on both sides
                        let mut e = j + 1;
                        loop {
                            while e < n && is_upper(self.s[e]) {
                                e += 1;
                            }
                            if matches!(ch(self.at(e)), '&' | '+') && is_upper(self.at(e + 1)) {
                                e += 1;
                                continue;
                            }
                            break;
                        }
                        return e;
                    }
                    false
                }
                _ if (is_close(c) || is_open(c))
                    && j == i + 1
                    && self.s[i] == 'c' as u32
                    && self.spells(j + 1, "mon") =>
                {
                    return j + 4;
                }
                _ if is_close(c) || is_open(c) => {
                    let ok = self.apostrophe_joins(i, j);
                    if ok {
                        plain = false;
                    }
                    ok
                }
                _ => false,
            };
            if !join {
                return j;
            }
            j += 1;
        }
    }

    /// Emits the word s[a..b], splitting whole-word contractions (cannot, gonna).
    fn emit_word(&mut self, a: usize, b: usize) {
        let mut low = [0u8; 16];
        let before_apos = self.at(b) == '\'' as u32;
        if let Some(l) = self.ascii_lower(a, b, &mut low).filter(|_| !before_apos) {
            for &(sw, at) in SPLIT_WORDS {
                if sw.as_bytes() == &low[..l] {
                    self.emit_range(a, a + at);
                    self.emit_range(a + at, b);
                    return;
                }
            }
        }
        self.emit_range(a, b);
    }

    /// A word starting at `i`; returns the position after it.
    fn word(&mut self, i: usize) -> usize {
        let n = self.s.len();
        if self.url_starts(i) {
            let e = self.url_end(i);
            self.emit_range(i, e);
            return e;
        }
        if self.spells(i, "mailto:") {
            if let Some(e) = self.email(i + 7).or_else(|| {
                let e = self.scan_word(i + 7);
                (e > i + 7 && (i + 7..e).any(|k| self.s[k] == '@' as u32)).then_some(e)
            }) {
                self.emit_range(i, e);
                return e;
            }
        }
        if let Some(e) = self.email(i) {
            self.emit_range(i, e);
            return e;
        }
        let mut j = self.scan_word(i);
        // domain + path: google.com/maps
        if self.at(j) == '/' as u32 {
            if let Some(e) = self.domain_path(i, j) {
                self.emit_range(i, e);
                return e;
            }
        }
        // number + single space + fraction -> one token joined by U+00A0
        if (i..j).all(|k| is_digit(self.s[k])) && self.at(j) == SP && is_digit(self.at(j + 1)) {
            let d1 = self.digits_end(j + 1);
            if (self.at(d1) == '/' as u32 || self.at(d1) == 0x2044) && is_digit(self.at(d1 + 1)) {
                let d2 = self.digits_end(d1 + 1);
                self.buf.clear();
                for k in i..d2 {
                    self.buf.push(if k == j { NBSP } else { ch(self.s[k]) });
                }
                (self.sink)(&self.buf);
                return d2;
            }
        }
        let len = j - i;
        // c++ c# f#
        if len == 1 && matches!(self.lat(i), 'c' | 'f') {
            if self.lat(i) == 'c' && self.at(j) == '+' as u32 && self.at(j + 1) == '+' as u32 {
                self.emit_range(i, j + 2);
                return j + 2;
            }
            if self.at(j) == '#' as u32 {
                self.emit_range(i, j + 1);
                return j + 1;
            }
        }
        // US$ C$ HK$
        if self.at(j) == '$' as u32 && (i..j).all(|k| is_upper(self.s[k])) {
            self.emit_range(i, j + 1);
            return j + 1;
        }
        // anti-
        if is_hyphen(self.at(j))
            && !is_word(self.at(j + 1))
            && !is_hyphen(self.at(j + 1))
            && self.is_word_in(i, j, &["anti"])
        {
            self.emit_range(i, j + 1);
            return j + 1;
        }
        let a = self.at(j);
        let has_apos = (i..j).any(|k| is_close(self.s[k]) || is_open(self.s[k]));
        if has_apos && (is_close(a) || is_open(a)) {
            self.emit_word(i, j);
            return j;
        }
        if is_close(a) || is_open(a) {
            // n't (also n`t); the token takes any letters that follow (n'ta)
            if len >= 2
                && self.lat(j - 1) == 'n'
                && self.lat(j + 1) == 't'
                && (len == 2 || self.lat(j - 2) != 'n')
                && (i..j).all(|k| is_alpha(self.s[k]))
            {
                self.emit_word(i, j - 1);
                let mut e = j + 2;
                while e < n && is_word(self.s[e]) && !is_digit(self.s[e]) {
                    e += 1;
                }
                if e == j + 2 {
                    self.emit_str(if is_close(a) { "n't" } else { "n`t" });
                    // keep the case of n and t for lowercasing: all lowercase anyway
                } else {
                    self.emit_range(j - 1, e);
                }
                return e;
            }
            if is_close(a) {
                if self.is_word_in(i, j, &["dunkin"]) && !is_word(self.at(j + 1)) {
                    self.emit_range(i, j + 1);
                    return j + 1;
                }
                if len == 1 && self.lat(i) == 'y' && is_word(self.at(j + 1)) {
                    self.emit_range(i, j + 1);
                    return j + 1;
                }
            }
        }
        if self.at(j) == '.' as u32 && self.at(j + 1) == '-' as u32 && is_digit(self.at(j + 2)) {
            let e = self.digits_end(j + 2);
            self.emit_range(i, e);
            return e;
        }
        if self.at(j) == '.' as u32
            && ((matches!(ch(self.at(j + 1)), ',' | ';' | ':')
                && (i..j).any(|k| !is_digit(self.s[k]) && is_word(self.s[k])))
                || self.keeps_period(i, j))
        {
            j += 1;
        }
        self.emit_word(i, j);
        j
    }

    /// `google.com/maps`: a dotted word ending in a known top-level domain, then `/` and a
    /// path of at least two characters.
    fn domain_path(&self, i: usize, j: usize) -> Option<usize> {
        let dot = (i..j).rev().find(|&k| self.s[k] == '.' as u32)?;
        if (i..j).any(|k| is_upper(self.s[k])) && !self.spells(i, "www.") {
            return None;
        }
        if !self.is_word_in(dot + 1, j, URL_TLDS) {
            return None;
        }
        let n = self.s.len();
        let mut e = j + 1;
        while e < n
            && (is_alnum(self.s[e])
                || matches!(
                    ch(self.s[e]),
                    '.' | '/' | '#' | '_' | '~' | '-' | '?' | '=' | '&' | '%' | '+'
                ))
        {
            e += 1;
        }
        while e > j + 1 && matches!(ch(self.s[e - 1]), '.' | '?') {
            e -= 1;
        }
        (e >= j + 3).then_some(e)
    }

    /// `ddd`, `(ddd)` phone prefix then `[ -]?ddd[ -]dddd`: returns the end.
    fn phone(&self, i: usize) -> Option<usize> {
        let mut j = i;
        if self.at(j) == '(' as u32 {
            if self.digits_end(j + 1) != j + 4 || self.at(j + 4) != ')' as u32 {
                return None;
            }
            j += 5;
        } else {
            if self.digits_end(j) != j + 3 {
                return None;
            }
            j += 3;
        }
        let sep = |c: u32| c == SP || c == '-' as u32;
        if sep(self.at(j)) {
            j += 1;
        } else if self.s[i] != '(' as u32 {
            return None;
        }
        if self.digits_end(j) != j + 3 || !sep(self.at(j + 3)) {
            return None;
        }
        j += 4;
        let e = self.digits_end(j);
        if e < j + 4 {
            return None;
        }
        Some(e)
    }

    fn emit_phone(&mut self, a: usize, b: usize) {
        self.buf.clear();
        for k in a..b {
            match ch(self.s[k]) {
                '(' => self.buf.push_str("-LRB-"),
                ')' => self.buf.push_str("-RRB-"),
                ' ' => self.buf.push(NBSP),
                c => self.buf.push(c),
            }
        }
        (self.sink)(&self.buf);
    }

    // ----------------------------------------------------------------------------------
    // Main loop
    // ----------------------------------------------------------------------------------

    pub(crate) fn run(&mut self) {
        let n = self.s.len();
        let mut i = 0;
        while i < n {
            let c = self.s[i];
            if c == SP {
                i += 1;
                continue;
            }
            let prev = if i == 0 { SP } else { self.s[i - 1] };
            if (!is_word(prev) && is_digit(c)) || c == '(' as u32 {
                if let Some(e) = self.phone(i) {
                    self.emit_phone(i, e);
                    i = e;
                    continue;
                }
            }
            if is_word(c) {
                i = self.word(i);
                continue;
            }
            if c >= 0x11_0000 {
                match c {
                    DASH | ELLIPSIS | APOS91 => {}
                    CENTS => self.emit_str("cents"),
                    POUND => self.emit_str("#"),
                    DOLLAR => self.emit_str("$"),
                    LT => self.emit_str("<"),
                    GT => self.emit_str(">"),
                    APOS92 | APOS_ENT => {
                        i = self.apostrophe(i);
                        continue;
                    }
                    _ if (FRAC_BASE..FRAC_BASE + 5).contains(&c) => {
                        self.emit_str(FRACTIONS[(c - FRAC_BASE) as usize])
                    }
                    _ => {
                        let mut tmp = [0u8; 4];
                        let t = ch(c).encode_utf8(&mut tmp);
                        (self.sink)(t);
                    }
                }
                i += 1;
                continue;
            }
            i = self.punct(i);
        }
    }

    /// An apostrophe that did not join a word.
    fn apostrophe(&mut self, i: usize) -> usize {
        let c = self.s[i];
        if !is_close(c) {
            return i + 1; // an opening quote: dropped
        }
        let prev = if i == 0 { SP } else { self.s[i - 1] };
        if c == '\'' as u32 && self.at(i + 1) == '\'' as u32 {
            return i + 2; // '' : a closing double quote, dropped
        }
        // 's 'm 'd 're 've 'll (after a straight quote only before a non-word)
        let suf = if matches!(self.lat(i + 1), 's' | 'm' | 'd') {
            1
        } else if matches!(
            (self.lat(i + 1), self.lat(i + 2)),
            ('r', 'e') | ('v', 'e') | ('l', 'l')
        ) {
            2
        } else {
            0
        };
        if suf > 0 && (c != '\'' as u32 || !is_alpha(self.at(i + 1 + suf))) {
            self.buf.clear();
            self.buf.push('\'');
            for k in i + 1..i + 1 + suf {
                self.push_raw(self.s[k]);
            }
            (self.sink)(&self.buf);
            return i + 1 + suf;
        }
        // 'n' and 'n
        if self.lat(i + 1) == 'n' && (!is_word(self.at(i + 2)) || c != '\'' as u32) {
            let e = if is_close(self.at(i + 2)) {
                i + 3
            } else {
                i + 2
            };
            self.emit_range(i, e);
            return e;
        }
        // '90s '08 (not after a digit: 5'10")
        if !(is_digit(prev) && c == '\'' as u32) && is_digit(self.at(i + 1)) {
            let d = self.digits_end(i + 1);
            if d - (i + 1) == 2 {
                // decades ('60s) may be glued to a following word; '99s is not a decade
                if self.lat(d) == 's' && (self.at(d - 1) == '0' as u32 || !is_alpha(self.at(d + 1)))
                {
                    self.emit_range(i, d + 1);
                    return d + 1;
                }
                if self.at(d) == SP {
                    self.emit_range(i, d);
                    return d;
                }
            }
        }
        if is_alpha(self.at(i + 1)) {
            if self.spells(i + 1, "tis") || self.spells(i + 1, "twas") {
                self.emit_range(i, i + 2);
                return i + 2;
            }
            for w in ["em", "cause", "til"] {
                if self.spells(i + 1, w) {
                    let e = i + 1 + w.len();
                    self.emit_range(i, e);
                    return e;
                }
            }
        }
        i + 1
    }

    /// A token starting with ASCII punctuation at `i`; returns the position after it.
    fn punct(&mut self, i: usize) -> usize {
        let c = self.s[i];
        let n = self.s.len();
        if is_close(c) || is_open(c) {
            return self.apostrophe(i);
        }
        if c == 0x2010 || c == 0x2011 || c == 0x2044 {
            if c == 0x2044 {
                self.emit_range(i, i + 1);
            }
            return i + 1;
        }
        let chr = ch(c);
        match chr {
            '"' => i + 1,
            '+' if is_digit(self.at(i + 1)) => self.signed_number(i),
            '-' => {
                if let Some(e) = self.bracket_word(i) {
                    self.emit_range(i, e);
                    return e;
                }
                if self.at(i + 1) == '_' as u32 && self.at(i + 2) == '-' as u32 {
                    self.emit_str("-_-");
                    return i + 3;
                }
                let r = self.run_len(i, '-' as u32);
                if r == 1 {
                    if is_digit(self.at(i + 1)) {
                        return self.signed_number(i);
                    }
                    return i + 1;
                }
                if r >= 5 {
                    self.emit_range(i, i + r);
                }
                i + r
            }
            '.' | ',' | ':' if is_digit(self.at(i + 1)) => self.signed_number(i),
            '.' => i + self.run_len(i, '.' as u32),
            '!' | '?' => {
                let mut j = i;
                while j < n && (self.s[j] == '!' as u32 || self.s[j] == '?' as u32) {
                    j += 1;
                }
                if j - i > 1 {
                    self.emit_range(i, j);
                }
                j
            }
            ':' | ';' | '=' => {
                if let Some(e) = self.emoticon(i) {
                    return e;
                }
                if chr == '=' {
                    self.emit_str("=");
                }
                i + 1
            }
            ',' => i + 1,
            '(' => {
                self.emit_str("-LRB-");
                i + 1
            }
            ')' => {
                self.emit_str("-RRB-");
                i + 1
            }
            '[' => {
                self.emit_str("-LSB-");
                i + 1
            }
            ']' => {
                self.emit_str("-RSB-");
                i + 1
            }
            '{' => {
                self.emit_str("-LCB-");
                i + 1
            }
            '}' => {
                self.emit_str("-RCB-");
                i + 1
            }
            '*' | '_' | '#' | '@' => {
                let r = self.run_len(i, c);
                if r > 1 || chr == '*' {
                    self.emit_range(i, i + r);
                    return i + r;
                }
                if chr == '_' {
                    self.emit_str("_");
                    return i + 1;
                }
                let mut j = i + 1;
                if chr == '#' {
                    while j < n && is_alpha(self.s[j]) {
                        j += 1;
                    }
                } else {
                    while j < n && is_word(self.s[j]) {
                        j += 1;
                    }
                }
                self.emit_range(i, j);
                j
            }
            '^' if self.at(i + 1) == '_' as u32 && self.at(i + 2) == '^' as u32 => {
                self.emit_str("^_^");
                i + 3
            }
            '>' if self.at(i + 1) == '_' as u32 && self.at(i + 2) == '<' as u32 => {
                self.emit_str(">_<");
                i + 3
            }
            '<' => {
                if let Some(e) = self.tag(i) {
                    self.buf.clear();
                    for k in i..e {
                        let c = ch(self.s[k]);
                        self.buf.push(if c == ' ' { NBSP } else { c });
                    }
                    (self.sink)(&self.buf);
                    return e;
                }
                if self.at(i + 1) == '<' as u32 {
                    self.emit_str("<<");
                    return i + 2;
                }
                self.emit_str("<");
                i + 1
            }
            '>' => {
                if self.at(i + 1) == '>' as u32 {
                    self.emit_str(">>");
                    return i + 2;
                }
                self.emit_str(">");
                i + 1
            }
            '&' => {
                // numeric character references are kept whole
                if self.at(i + 1) == '#' as u32 && is_digit(self.at(i + 2)) {
                    let d = self.digits_end(i + 2);
                    if self.at(d) == ';' as u32 {
                        self.emit_range(i, d + 1);
                        return d + 1;
                    }
                }
                self.emit_str("&");
                i + 1
            }
            _ => {
                self.emit_range(i, i + 1);
                i + 1
            }
        }
    }

    /// `-5`, `+5`, `.5`, `,000`, `:30`: a sign or separator then a number (digits only
    /// after any further separator).
    fn signed_number(&mut self, i: usize) -> usize {
        let n = self.s.len();
        let mut e = self.digits_end(i + 1);
        let lead = ch(self.s[i]);
        if matches!(lead, '-' | '+') {
            // the rest is a number: 5.5, 1,000
            loop {
                if e + 1 < n && matches!(ch(self.s[e]), '.' | ',' | ':') && is_digit(self.s[e + 1])
                {
                    e = self.digits_end(e + 1);
                } else {
                    break;
                }
            }
        } else {
            loop {
                if e + 1 < n && matches!(ch(self.s[e]), '.' | ',' | ':') && is_digit(self.s[e + 1])
                {
                    e = self.digits_end(e + 1);
                } else {
                    break;
                }
            }
        }
        self.emit_range(i, e);
        e
    }

    /// An SGML-like tag `<b>`, `</b>`, `<br/>`, `<a href="x">`: returns its end.
    fn tag(&self, i: usize) -> Option<usize> {
        let n = self.s.len();
        let mut j = i + 1;
        if self.at(j) == '/' as u32 {
            j += 1;
        }
        if !is_alpha(self.at(j)) {
            return None;
        }
        while j < n {
            let c = ch(self.s[j]);
            if c == '>' {
                return Some(j + 1);
            }
            if matches!(c, '<' | ':') {
                return None;
            }
            j += 1;
        }
        None
    }

    /// A literal `-LRB-` (any case) and friends: returns the end.
    fn bracket_word(&self, i: usize) -> Option<usize> {
        if self.at(i + 4) != '-' as u32 {
            return None;
        }
        ["lrb", "rrb", "lsb", "rsb", "lcb", "rcb"]
            .iter()
            .any(|w| self.spells(i + 1, w))
            .then_some(i + 5)
    }

    fn emoticon(&mut self, i: usize) -> Option<usize> {
        let eye = ch(self.s[i]);
        let mut j = i + 1;
        let nose = if self.at(j) == '-' as u32 {
            j += 1;
            "-"
        } else if eye == ':' && self.at(j) == '\'' as u32 && self.at(j + 1) == '(' as u32 {
            j += 1;
            "'"
        } else {
            ""
        };
        let m = ch(self.at(j));
        let ok = match (eye, nose.is_empty()) {
            (':', true) => matches!(
                m,
                ')' | '(' | 'D' | 'P' | 'p' | ']' | '[' | '|' | 'O' | '3' | '@' | '0' | '{'
            ),
            (':', false) => matches!(m, ')' | '(' | 'D' | 'P' | ']' | '|' | 'O'),
            (';', true) => matches!(m, ')' | '(' | 'D' | 'P' | 'p' | ']'),
            (';', false) => matches!(m, ')' | '('),
            ('=', true) => matches!(m, ')' | '(' | 'D' | 'P' | ']' | '[' | '|'),
            _ => false,
        };
        if !ok {
            return None;
        }
        let after = self.at(j + 1);
        if m != '3' && m != '0' && is_alnum(after) {
            return None;
        }
        self.buf.clear();
        self.buf.push(eye);
        self.buf.push_str(nose);
        match m {
            ')' => self.buf.push_str("-RRB-"),
            '(' => self.buf.push_str("-LRB-"),
            _ => self.buf.push(m),
        }
        (self.sink)(&self.buf);
        Some(j + 1)
    }
}
