//! Stage 2: cut the symbol sequence into PTB tokens.
//!
//! The scanner hands each token to a sink as a `&str`; the sink lowercases it and drops
//! the punctuation tokens the wrapper removes. Tokens that the wrapper always drops
//! (quotes, single `.` `,` `:` `;` `-`, `--`, `...`) may be skipped without emitting.

use super::normalise::{CENTS, DASH, DOLLAR, ELLIPSIS, FRACTIONS, FRAC_BASE, POUND, SYM_FLAG};
use super::words::{ABBREV_ANY, ABBREV_CAP, ABBREV_NUM, SENTENCE_STARTERS, SPLIT_WORDS};

const NBSP: char = '\u{a0}';

#[inline]
fn is_word(c: u32) -> bool {
    if c < 0x80 {
        (c as u8).is_ascii_alphanumeric() || c == b'_' as u32
    } else {
        c < 0x11_0000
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
fn is_upper(c: u32) -> bool {
    c < 0x80 && (c as u8).is_ascii_uppercase()
}
#[inline]
fn ch(c: u32) -> char {
    char::from_u32(c).unwrap_or(' ')
}

pub(crate) struct Lexer<'a, F: FnMut(&str)> {
    s: &'a [u32],
    /// Symbols of the next non-blank line: the official lexer looks across the newline.
    next: &'a [u32],
    sink: F,
    buf: String,
}

impl<'a, F: FnMut(&str)> Lexer<'a, F> {
    pub(crate) fn new(s: &'a [u32], next: &'a [u32], sink: F) -> Self {
        Lexer { s, next, sink, buf: String::with_capacity(64) }
    }

    /// The first non-space symbol after position `i` (which must be a space or the end),
    /// looking into the next line when this one ends: (slice, index).
    fn following(&self, mut i: usize) -> Option<(&'a [u32], usize)> {
        let sp = ' ' as u32;
        let n = self.s.len();
        if i < n && self.s[i] != sp {
            return None;
        }
        while i < n && self.s[i] == sp {
            i += 1;
        }
        if i < n {
            return Some((self.s, i));
        }
        let mut k = 0;
        while k < self.next.len() && self.next[k] == sp {
            k += 1;
        }
        if k < self.next.len() {
            Some((self.next, k))
        } else {
            None
        }
    }

    #[inline]
    fn at(&self, i: usize) -> u32 {
        if i < self.s.len() {
            self.s[i]
        } else {
            ' ' as u32
        }
    }

    fn emit_range(&mut self, a: usize, b: usize) {
        self.buf.clear();
        for k in a..b {
            let c = self.s[k];
            self.buf.push(ch(c));
        }
        (self.sink)(&self.buf);
    }

    fn emit_str(&mut self, t: &str) {
        (self.sink)(t);
    }

    fn run_len(&self, i: usize, c: u32) -> usize {
        let mut j = i;
        while j < self.s.len() && self.s[j] == c {
            j += 1;
        }
        j - i
    }

    /// Lower-case ASCII copy of s[a..b] if it is all ASCII letters.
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

    /// Is the next word after the whitespace at `i` a capitalised sentence starter?
    fn starter_follows(&self, i: usize) -> bool {
        let Some((t, a)) = self.following(i) else { return false };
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
        // single letter
        if len == 1 && is_alpha(self.s[a]) {
            return !self.starter_follows(b + 1);
        }
        // acronym: letters separated by single periods (u.s, e.g, a.m)
        if len >= 3 {
            let mut ok = true;
            let mut k = a;
            while k < b {
                if !is_alpha(self.s[k]) {
                    ok = false;
                    break;
                }
                if k + 1 < b {
                    if self.s[k + 1] != '.' as u32 {
                        ok = false;
                        break;
                    }
                    k += 2;
                } else {
                    k += 1;
                }
            }
            if ok {
                return true;
            }
        }
        let mut low = [0u8; 16];
        let Some(l) = self.ascii_lower(a, b, &mut low) else { return false };
        let w = std::str::from_utf8(&low[..l]).unwrap();
        if ABBREV_ANY.contains(&w) {
            if w == "mfg" {
                return !(a..b).all(|k| is_upper(self.s[k]));
            }
            return true;
        }
        if ABBREV_CAP.contains(&w) {
            return is_upper(self.s[a]);
        }
        if ABBREV_NUM.contains(&w) {
            return matches!(self.following(b + 1), Some((t, k)) if is_digit(t[k]));
        }
        if w == "mfg" {
            return !(a..b).all(|k| is_upper(self.s[k]));
        }
        false
    }

    /// Does the apostrophe at `j` join the word that starts at `i` (`o'clock`, `l'orange`)?
    fn apostrophe_joins(&self, i: usize, j: usize) -> bool {
        let pre = j - i;
        if !(i..j).all(|k| is_alpha(self.s[k])) {
            return false;
        }
        let lc = |k: usize| ch(self.at(k)).to_ascii_lowercase();
        let vowel = |c: char| matches!(c, 'a' | 'e' | 'i' | 'o' | 'u');
        if pre == 1 && matches!(lc(i), 'd' | 'l' | 'n' | 'o') {
            return true;
        }
        if pre == 1 && lc(i) == 'c' && lc(j + 1) == 'm' && lc(j + 2) == 'o' && lc(j + 3) == 'n' {
            return true;
        }
        if pre == 2 && vowel(lc(i + 1)) && vowel(lc(j + 1)) {
            return true;
        }
        // graffiti'ed
        let mut low = [0u8; 16];
        if let Some(l) = self.ascii_lower(i, j, &mut low) {
            if &low[..l] == b"graffiti" && lc(j + 1) == 'e' && lc(j + 2) == 'd' {
                return true;
            }
        }
        false
    }

    /// End of a word starting at `i` (a word character).
    fn scan_word(&self, i: usize) -> usize {
        let n = self.s.len();
        let mut j = i;
        let mut numeric = is_digit(self.s[i]) || (i > 0 && matches!(ch(self.s[i - 1]), '-' | '+' | '.'));
        let mut num_mode = false; // after a `.`, `,` or `:` inside a number: digits only
        loop {
            while j < n && is_word(self.s[j]) {
                if num_mode && !is_digit(self.s[j]) {
                    return j;
                }
                j += 1;
            }
            if j + 1 < n && is_word(self.s[j + 1]) {
                let c = self.s[j];
                let prev = self.s[j - 1];
                let next = self.s[j + 1];
                let join = match ch(c) {
                    '-' | '/' | '!' | '?' | '@' => true,
                    '.' => {
                        if numeric && (i..j).all(|k| is_digit(self.s[k]) || matches!(ch(self.s[k]), '.' | ',' | ':')) {
                            num_mode = true;
                        }
                        true
                    }
                    '\'' => self.apostrophe_joins(i, j),
                    ',' | ':' => {
                        let ok = is_digit(prev) && is_digit(next);
                        if ok {
                            num_mode = true;
                        }
                        ok
                    }
                    '&' => is_upper(prev) && is_upper(next),
                    _ => false,
                };
                if join {
                    if ch(c) == '&' {
                        // A&W: capitals only on both sides
                        j += 1;
                        while j < n && is_upper(self.s[j]) {
                            j += 1;
                        }
                        return j;
                    }
                    if ch(c) == '-' || ch(c) == '/' {
                        numeric = is_digit(next);
                        num_mode = false;
                    }
                    j += 1;
                    continue;
                }
            }
            return j;
        }
    }

    /// Emits the word s[a..b], splitting contractions.
    fn emit_word(&mut self, a: usize, b: usize) {
        let len = b - a;
        // whole-word splits (cannot, gonna, ...)
        let mut low = [0u8; 16];
        if let Some(l) = self.ascii_lower(a, b, &mut low) {
            let w = std::str::from_utf8(&low[..l]).unwrap();
            for &(sw, at) in SPLIT_WORDS {
                if w == sw {
                    self.emit_range(a, a + at);
                    self.emit_range(a + at, b);
                    return;
                }
            }
        }
        // n't
        if len > 3 {
            let lc = |k: usize| ch(self.s[k]).to_ascii_lowercase();
            if self.s[b - 2] == '\'' as u32 && lc(b - 3) == 'n' && lc(b - 1) == 't' {
                self.emit_word(a, b - 3);
                self.emit_range(b - 3, b);
                return;
            }
        }
        // 's 'm 'd 're 've 'll
        let mut k = b;
        while k > a && self.s[k - 1] != '\'' as u32 {
            k -= 1;
        }
        if k > a + 1 {
            let ap = k - 1;
            let suf = b - k;
            let lc = |k: usize| ch(self.s[k]).to_ascii_lowercase();
            let is_suffix = match suf {
                1 => matches!(lc(k), 's' | 'm' | 'd'),
                2 => matches!((lc(k), lc(k + 1)), ('r', 'e') | ('v', 'e') | ('l', 'l')),
                _ => false,
            };
            if is_suffix {
                self.emit_word(a, ap);
                self.emit_range(ap, b);
                return;
            }
        }
        self.emit_range(a, b);
    }

    fn digits_end(&self, mut i: usize) -> usize {
        while i < self.s.len() && is_digit(self.s[i]) {
            i += 1;
        }
        i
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
        let sep = |c: u32| c == ' ' as u32 || c == '-' as u32;
        if sep(self.at(j)) {
            j += 1;
        } else if self.s[i] != '(' as u32 {
            return None;
        }
        if self.digits_end(j) != j + 3 || !sep(self.at(j + 3)) {
            return None;
        }
        j += 4;
        if self.digits_end(j) != j + 4 || is_word(self.at(j + 4)) {
            return None;
        }
        Some(j + 4)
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

    pub(crate) fn run(&mut self) {
        let n = self.s.len();
        let mut i = 0;
        while i < n {
            let c = self.s[i];
            if c == ' ' as u32 {
                i += 1;
                continue;
            }
            let prev_space = i == 0 || self.s[i - 1] == ' ' as u32;
            if prev_space && (is_digit(c) || c == '(' as u32) {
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
                    DASH | ELLIPSIS => {}
                    CENTS => self.emit_str("cents"),
                    POUND => self.emit_str("#"),
                    DOLLAR => self.emit_str("$"),
                    _ if (FRAC_BASE..FRAC_BASE + 5).contains(&c) => {
                        self.emit_str(FRACTIONS[(c - FRAC_BASE) as usize])
                    }
                    _ => {
                        let mut tmp = [0u8; 4];
                        let t = ch(c & !SYM_FLAG).encode_utf8(&mut tmp);
                        (self.sink)(t);
                    }
                }
                i += 1;
                continue;
            }
            i = self.punct(i);
        }
    }

    /// A word starting at `i`; returns the position after it.
    fn word(&mut self, i: usize) -> usize {
        let n = self.s.len();
        // URL
        if let Some(e) = self.url(i) {
            self.emit_range(i, e);
            return e;
        }
        let j = self.scan_word(i);
        // number + single space + fraction -> one token joined by U+00A0
        if (i == 0 || !is_word(self.s[i - 1]) && self.s[i - 1] != '-' as u32 && self.s[i - 1] != '.' as u32)
            && (i..j).all(|k| is_digit(self.s[k]))
            && self.at(j) == ' ' as u32
            && is_digit(self.at(j + 1))
        {
            let d1 = self.digits_end(j + 1);
            if self.at(d1) == '/' as u32 && is_digit(self.at(d1 + 1)) {
                let d2 = self.digits_end(d1 + 1);
                self.buf.clear();
                for k in i..d2 {
                    self.buf.push(if k == j { NBSP } else { ch(self.s[k]) });
                }
                (self.sink)(&self.buf);
                return d2;
            }
        }
        // c++ c# f#
        if j == i + 1 && is_alpha(self.s[i]) {
            if self.at(j) == '+' as u32 && self.at(j + 1) == '+' as u32 && !is_word(self.at(j + 2)) {
                self.emit_range(i, j + 2);
                return j + 2;
            }
            if self.at(j) == '#' as u32 && !is_word(self.at(j + 1)) {
                self.emit_range(i, j + 1);
                return j + 1;
            }
        }
        if self.at(j) == '\'' as u32 {
            let lc = |k: usize| ch(self.at(k)).to_ascii_lowercase();
            // n't
            if j - i >= 2 && lc(j - 1) == 'n' && lc(j + 1) == 't' && !is_word(self.at(j + 2)) {
                self.emit_word(i, j - 1);
                self.emit_range(j - 1, j + 2);
                return j + 2;
            }
            let mut low = [0u8; 16];
            if let Some(l) = self.ascii_lower(i, j, &mut low) {
                let w = &low[..l];
                if (w == b"dunkin" && !is_word(self.at(j + 1))) || (w == b"y" && lc(j + 1) == 'a' && lc(j + 2) == 'l' && lc(j + 3) == 'l' && !is_word(self.at(j + 4))) {
                    self.emit_range(i, j + 1);
                    return j + 1;
                }
            }
        }
        if j < n
            && self.s[j] == '.' as u32
            && (matches!(ch(self.at(j + 1)), ',' | ';' | ':') || self.keeps_period(i, j))
        {
            self.emit_word(i, j + 1);
            return j + 1;
        }
        self.emit_word(i, j);
        j
    }

    fn url(&self, i: usize) -> Option<usize> {
        let n = self.s.len();
        let mut j = i;
        while j < n && is_alpha(self.s[j]) {
            j += 1;
        }
        if j == i || j + 3 > n || self.s[j] != ':' as u32 || self.s[j + 1] != '/' as u32 || self.s[j + 2] != '/' as u32 {
            return None;
        }
        let mut low = [0u8; 16];
        let l = self.ascii_lower(i, j, &mut low)?;
        if !matches!(&low[..l], b"http" | b"https") {
            return None;
        }
        let mut e = j + 3;
        while e < n && self.s[e] != ' ' as u32 {
            e += 1;
        }
        while e > j + 3 && matches!(ch(self.s[e - 1]), '.' | ',' | ';' | ':' | '!' | '?' | ')' | '"' | '\'') {
            e -= 1;
        }
        Some(e)
    }

    /// A token starting with ASCII punctuation at `i`; returns the position after it.
    fn punct(&mut self, i: usize) -> usize {
        let c = ch(self.s[i]);
        let n = self.s.len();
        match c {
            '"' | '`' => i + 1,
            '\'' => {
                let nx = self.at(i + 1);
                let lc = |k: usize| ch(self.at(k)).to_ascii_lowercase();
                // 's 'm 'd 're 've 'll as a token
                let suf = if matches!(lc(i + 1), 's' | 'm' | 'd') && !is_word(self.at(i + 2)) {
                    1
                } else if matches!((lc(i + 1), lc(i + 2)), ('r', 'e') | ('v', 'e') | ('l', 'l'))
                    && !is_word(self.at(i + 3))
                {
                    2
                } else {
                    0
                };
                if suf > 0 {
                    self.emit_range(i, i + 1 + suf);
                    return i + 1 + suf;
                }
                if lc(i + 1) == 'n' && self.at(i + 2) == '\'' as u32 {
                    self.emit_range(i, i + 3);
                    return i + 3;
                }
                if is_digit(nx) {
                    let d = self.digits_end(i + 1);
                    if d - (i + 1) == 2 {
                        let e = if lc(d) == 's' { d + 1 } else { d };
                        if !is_word(self.at(e)) {
                            self.emit_range(i, e);
                            return e;
                        }
                    }
                }
                if is_alpha(nx) {
                    let e = self.scan_word(i + 1);
                    let mut low = [0u8; 16];
                    if let Some(l) = self.ascii_lower(i + 1, e, &mut low) {
                        match &low[..l] {
                            b"tis" | b"twas" => {
                                self.emit_range(i, i + 2);
                                self.emit_range(i + 2, e);
                                return e;
                            }
                            b"em" | b"cause" => {
                                self.emit_range(i, e);
                                return e;
                            }
                            _ => {}
                        }
                    }
                }
                i + 1
            }
            '+' if is_digit(self.at(i + 1)) => {
                let e = self.scan_word(i + 1);
                self.emit_range(i, e);
                e
            }
            '-' if self.bracket_word(i).is_some() => {
                let e = self.bracket_word(i).unwrap();
                self.emit_range(i, e);
                e
            }
            '-' => {
                let r = self.run_len(i, '-' as u32);
                if r == 1 {
                    if is_digit(self.at(i + 1)) {
                        let e = self.scan_word(i + 1);
                        self.emit_range(i, e);
                        return e;
                    }
                    return i + 1;
                }
                if r >= 5 {
                    self.emit_range(i, i + r);
                }
                i + r
            }
            '.' => {
                if is_digit(self.at(i + 1)) {
                    let e = self.scan_word(i + 1);
                    self.emit_range(i, e);
                    return e;
                }
                i + self.run_len(i, '.' as u32)
            }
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
                if c == '=' {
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
            '*' => {
                let r = self.run_len(i, '*' as u32);
                self.emit_range(i, i + r);
                i + r
            }
            '<' => {
                let nx = self.at(i + 1);
                if is_alpha(nx) || nx == '/' as u32 || nx == '!' as u32 {
                    let mut j = i + 1;
                    while j < n && self.s[j] != '>' as u32 && self.s[j] != '<' as u32 {
                        j += 1;
                    }
                    if j < n && self.s[j] == '>' as u32 {
                        self.buf.clear();
                        for k in i..=j {
                            let c = ch(self.s[k]);
                            self.buf.push(if c == ' ' { NBSP } else { c });
                        }
                        (self.sink)(&self.buf);
                        return j + 1;
                    }
                }
                if nx == '<' as u32 {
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
            '#' | '@' => {
                let mut j = i + 1;
                if c == '#' {
                    while j < n && is_alpha(self.s[j]) {
                        j += 1;
                    }
                } else {
                    while j < n && is_word(self.s[j]) && self.s[j] != '\'' as u32 {
                        j += 1;
                    }
                }
                self.emit_range(i, j);
                j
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

    /// A literal `-LRB-` (any case) and friends: returns the end.
    fn bracket_word(&self, i: usize) -> Option<usize> {
        if self.at(i + 4) != '-' as u32 || is_word(self.at(i + 5)) {
            return None;
        }
        let mut low = [0u8; 16];
        let l = self.ascii_lower(i + 1, i + 4, &mut low)?;
        match &low[..l] {
            b"lrb" | b"rrb" | b"lsb" | b"rsb" | b"lcb" | b"rcb" => Some(i + 5),
            _ => None,
        }
    }

    fn emoticon(&mut self, i: usize) -> Option<usize> {
        let mut j = i + 1;
        let mut out = String::new();
        out.push(ch(self.s[i]));
        if self.at(j) == '-' as u32 {
            out.push('-');
            j += 1;
        } else if ch(self.at(j)) == 'o' && self.at(j + 1) == ')' as u32 {
            out.push('o');
            j += 1;
        }
        let c = ch(self.at(j));
        match c {
            ')' => out.push_str("-RRB-"),
            '(' => out.push_str("-LRB-"),
            'D' | 'P' | 'p' | ']' => out.push(c),
            _ => return None,
        }
        if is_word(self.at(j + 1)) {
            return None;
        }
        self.emit_str(&out);
        Some(j + 1)
    }
}
