//! METEOR's `-norm` normaliser for English (keeping punctuation), as meteor-1.5.jar runs it.
//!
//! A Moses-style tokenizer: a fixed sequence of regular-expression rewrites, then a pass
//! over the words that splits a final dot unless the word is a non-breaking prefix
//! ("Mr.", or "No." before a number) or is followed by a lower-case word, and drops the
//! dots of mixed words ("U.S." -> "US"). Written from the documented behaviour of the
//! jar and checked against it on every COCO val2014 caption (tests/test_meteor_normaliser.py).
//!
//! Character classes are the jar's: its letters are ASCII and Latin-1/Latin Extended-A
//! ranges, its digits, spaces and lower-case letters are ASCII only (Java's default
//! `\p{Digit}`, `\s`, `\p{Lower}`), so they are spelled out here instead of using the
//! Unicode classes of the `regex` crate.

use regex::Regex;
use rustc_hash::FxHashMap;

/// The jar's letters: ASCII, Latin-1, Latin Extended-A, Cyrillic (with its supplement
/// and Extended-B), phonetic extensions.
macro_rules! alpha {
    () => {
        "A-Za-z\u{160}\u{17D}\u{161}\u{17E}\u{178}\u{C0}-\u{D6}\u{D8}-\u{F6}\u{F8}-\u{17E}\
         \u{400}-\u{4FF}\u{500}-\u{527}\u{A640}-\u{A66E}\u{A67E}-\u{A697}\u{1D00}-\u{1D7F}"
    };
}
const ALPHA: &str = alpha!();
const ALNUM: &str = concat!("0-9", alpha!());
/// The spaces the jar collapses at the end: ASCII space, no-break spaces, the typographic
/// spaces U+2000..U+200A, U+205F and the ideographic space.
const COLLAPSED_SPACES: &str = "[ \u{A0}\u{2000}-\u{200A}\u{202F}\u{205F}\u{3000}]+";
/// Java's `\s`.
const SPACE: &str = r" \t\n\x0B\x0C\r";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Prefix {
    /// Never ends a sentence ("Mr").
    Any,
    /// Does not end a sentence before a number ("No").
    NumericOnly,
}

/// The compiled rewrites and the non-breaking prefixes.
pub struct Normaliser {
    rewrites: Vec<(Regex, &'static str)>,
    multi_dot: Regex,
    multi_dot_next: Regex,
    commas: [Regex; 3],
    contractions: Vec<(Regex, &'static str)>,
    quotes: [(Regex, &'static str); 2],
    dash_between: Regex,
    letter: Regex,
    spaces: Regex,
    prefixes: FxHashMap<String, Prefix>,
}

fn re(pattern: &str) -> Regex {
    Regex::new(pattern).expect("a valid pattern")
}

impl Normaliser {
    /// A normaliser with the non-breaking prefixes of `prefixes` (the text of the jar's
    /// `nonbreaking/english.prefixes`: one prefix per line, `#` comments, an optional
    /// `#NUMERIC_ONLY#` after the prefix).
    pub fn english(prefixes: &str) -> Self {
        let mut table = FxHashMap::default();
        for line in prefixes.lines() {
            // Java's StringTokenizer: split on space, tab, \n, \r, \f.
            let mut words = line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty());
            let Some(prefix) = words.next() else { continue };
            if prefix.starts_with('#') {
                continue;
            }
            let kind = match words.next() {
                Some("#NUMERIC_ONLY#") => Prefix::NumericOnly,
                _ => Prefix::Any,
            };
            table.insert(prefix.to_string(), kind);
        }
        Normaliser {
            rewrites: vec![(re(&format!("([^{ALNUM}{SPACE}.'`,\\-‘’])")), " $1 ")],
            multi_dot: re(r"\.([.]+)"),
            multi_dot_next: re(r"DOTMULTI\.([^.])"),
            commas: [re("([^0-9])[,]([^0-9])"), re("([0-9])[,]([^0-9])"),
                     re("([^0-9])[,]([0-9])")],
            quotes: [(re("([`‘’])"), "'"), (re("([“”]|'')"), " \" ")],
            dash_between: re(&format!("([{ALNUM}.])[-]([{ALNUM}])")),
            contractions: vec![
                (re(&format!("([^{ALPHA}])[']([^{ALPHA}])")), "$1 ' $2"),
                (re(&format!("([^{ALPHA}0-9])[']([{ALPHA}])")), "$1 ' $2"),
                (re(&format!("([{ALPHA}])[']([^{ALPHA}])")), "$1 ' $2"),
                (re(&format!("([{ALPHA}])[']([{ALPHA}])")), "$1 '$2"),
                (re("([0-9])[']([s])"), "$1 '$2"),
            ],
            letter: re(&format!("[{ALPHA}]")),
            spaces: re(COLLAPSED_SPACES),
            prefixes: table,
        }
    }

    /// The normalised line (then lower-cased by the scorer, as the jar does).
    pub fn normalise(&self, line: &str) -> String {
        let mut s = format!(" {line} ");
        for (pattern, with) in &self.rewrites {
            s = pattern.replace_all(&s, *with).into_owned();
        }
        // Runs of dots are escaped so that the word pass leaves them alone.
        s = self.multi_dot.replace_all(&s, " DOTMULTI$1").into_owned();
        while s.contains("DOTMULTI.") {
            s = self.multi_dot_next.replace_all(&s, "DOTDOTMULTI $1").into_owned();
            s = s.replace("DOTMULTI.", "DOTDOTMULTI");
        }
        for pattern in &self.commas {
            s = pattern.replace_all(&s, "$1 , $2").into_owned();
        }
        for (pattern, with) in &self.quotes {
            s = pattern.replace_all(&s, *with).into_owned();
        }
        s = s.replace('–', "-").replace("--", "-");
        s = self.dash_between.replace_all(&s, "$1 $2").into_owned();
        for (pattern, with) in &self.contractions {
            s = pattern.replace_all(&s, *with).into_owned();
        }
        s = self.split_final_dots(&s);
        while s.contains("DOTDOTMULTI") {
            s = s.replace("DOTDOTMULTI", "DOTMULTI.");
        }
        s = s.replace("DOTMULTI", ".");
        let s = self.spaces.replace_all(&s, " ");
        // Java's trim(): every character up to U+0020 at either end.
        s.trim_matches(|c: char| c <= ' ').to_string()
    }

    fn split_final_dots(&self, line: &str) -> String {
        let words: Vec<&str> =
            line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty()).collect();
        let mut out = String::with_capacity(line.len() + 8);
        for (i, word) in words.iter().enumerate() {
            let next = words.get(i + 1);
            match word.strip_suffix('.') {
                Some(prefix) if !prefix.is_empty() => {
                    let kind = self.prefixes.get(prefix).copied();
                    if prefix.contains('.') && self.letter.is_match(prefix) {
                        out.push_str(&word.replace('.', "")); // U.S. -> US
                    } else if kind == Some(Prefix::Any)
                        || next.is_some_and(|w| w.starts_with(|c: char| c.is_ascii_lowercase()))
                    {
                        out.push_str(word);
                    } else if kind == Some(Prefix::NumericOnly)
                        && next.is_some_and(|w| w.starts_with(|c: char| c.is_ascii_digit()))
                    {
                        out.push_str(word);
                    } else {
                        out.push_str(prefix);
                        out.push_str(" .");
                    }
                }
                _ => out.push_str(word),
            }
            out.push(' ');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PREFIXES: &str = "#comment\nMr\nNo #NUMERIC_ONLY#\n";

    #[test]
    fn normalises_like_the_jar() {
        // Expected lines from the jar (tests/oracle/MeteorOracle.java norm).
        let n = Normaliser::english(PREFIXES);
        for (line, expected) in [
            ("a man's hat, (red).", "a man 's hat , ( red ) ."),
            ("the u.s. army 1,000 men", "the us army 1,000 men"),
            ("don't can't \"quoted\" e-mail", "don 't can 't \" quoted \" e mail"),
        ] {
            assert_eq!(n.normalise(line), expected, "{line}");
        }
    }

    #[test]
    fn non_breaking_prefixes() {
        let n = Normaliser::english(PREFIXES);
        assert_eq!(n.normalise("Mr. Smith"), "Mr. Smith");
        assert_eq!(n.normalise("No. 5"), "No. 5");
        assert_eq!(n.normalise("No. Five"), "No . Five");
        assert_eq!(n.normalise("End. Next"), "End . Next");
        assert_eq!(n.normalise("wait... what"), "wait ... what");
    }
}
