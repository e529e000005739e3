//! METEOR's synonym matcher: WordNet synonym sets, with WordNet's morphology for
//! inflected forms (an exception list, then suffix rules).
//!
//! Two words match when they are different words (by Java hash) that share a synonym
//! set, looking up each word both as it is and by its base form. Read from the jar's
//! `synonym/english.synsets` (word line, then a line of synset numbers) and
//! `synonym/english.exceptions` (base line, then a line of its irregular forms).

use rustc_hash::{FxHashMap, FxHashSet};

use super::align::{Match, Stage, SYNONYM};

/// WordNet 3's detachment rules (noun, verb, adjective), tried in this order.
const SUFFIXES: [(&str, &str); 20] = [
    ("s", ""), ("ses", "s"), ("xes", "x"), ("zes", "z"), ("ches", "ch"), ("shes", "sh"),
    ("men", "man"), ("ies", "y"),
    ("s", ""), ("ies", "y"), ("es", "e"), ("es", ""), ("ed", "e"), ("ed", ""), ("ing", "e"),
    ("ing", ""),
    ("er", ""), ("est", ""), ("er", "e"), ("est", "e"),
];

pub struct Synonyms {
    synsets: FxHashMap<String, Vec<u32>>,
    bases: FxHashMap<String, Vec<String>>,
}

fn lines_in_pairs(text: &str) -> impl Iterator<Item = (&str, &str)> {
    let mut lines = text.split('\n').map(|l| l.strip_suffix('\r').unwrap_or(l));
    std::iter::from_fn(move || {
        let first = lines.next()?;
        if first.is_empty() && lines.clone().next().is_none() {
            return None; // the final newline
        }
        Some((first, lines.next().unwrap_or("")))
    })
}

fn tokens(line: &str) -> impl Iterator<Item = &str> {
    line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty())
}

impl Synonyms {
    pub fn new(synsets: &str, exceptions: &str) -> Result<Self, String> {
        let mut by_word = FxHashMap::default();
        for (word, sets) in lines_in_pairs(synsets) {
            let ids = tokens(sets)
                .map(|t| t.parse::<u32>().map_err(|_| format!("synsets: bad set number {t:?}")))
                .collect::<Result<Vec<u32>, String>>()?;
            by_word.insert(word.to_string(), ids); // a later entry replaces, as the jar's put
        }
        let mut bases: FxHashMap<String, Vec<String>> = FxHashMap::default();
        for (base, forms) in lines_in_pairs(exceptions) {
            for form in tokens(forms) {
                bases.entry(form.to_string()).or_default().push(base.to_string());
            }
        }
        Ok(Synonyms { synsets: by_word, bases })
    }

    fn sets_of(&self, word: &str, into: &mut FxHashSet<u32>) {
        if let Some(ids) = self.synsets.get(word) {
            into.extend(ids);
        }
    }

    /// The synonym sets of `word` and of its base form.
    pub fn sets(&self, word: &str) -> FxHashSet<u32> {
        let mut sets = FxHashSet::default();
        self.sets_of(word, &mut sets);
        match self.bases.get(word) {
            Some(bases) => bases.iter().for_each(|b| self.sets_of(b, &mut sets)),
            None => self.sets_of(&self.morph(word), &mut sets),
        }
        sets
    }

    /// WordNet's base form by suffix rules: the first candidate that is a WordNet word,
    /// or "" (none); words ending in "ss" and words of up to 2 characters are their own.
    fn morph(&self, word: &str) -> String {
        if word.ends_with("ss") || word.encode_utf16().count() <= 2 {
            return word.to_string();
        }
        // The jar also keeps a "ful" ending to re-attach, but no rule's suffix can end a
        // "...ful" word, so it never comes into play.
        for (suffix, ending) in SUFFIXES {
            if let Some(stem) = word.strip_suffix(suffix) {
                let candidate = format!("{stem}{ending}");
                if self.synsets.contains_key(&candidate) {
                    return candidate;
                }
            }
        }
        String::new()
    }

    /// Add a synonym candidate for every pair of different words sharing a set.
    pub fn add_matches(&self, test: &[&str], reference: &[&str], stage: &mut Stage) {
        let sets1: Vec<FxHashSet<u32>> = test.iter().map(|w| self.sets(w)).collect();
        let sets2: Vec<FxHashSet<u32>> = reference.iter().map(|w| self.sets(w)).collect();
        for (j, s2) in sets2.iter().enumerate() {
            for (i, s1) in sets1.iter().enumerate() {
                if stage.keys1[i] != stage.keys2[j] && s1.iter().any(|id| s2.contains(id)) {
                    stage.add(Match { start: j, length: 1, match_start: i, match_length: 1,
                                      module: SYNONYM });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SYNSETS: &str = "car\n1 2\nauto\n2\nrun\n7\nbike\n9\nbicycle\n9\n";
    const EXCEPTIONS: &str = "run\nran\n";

    #[test]
    fn sets_by_word_exception_and_suffix_rule() {
        let s = Synonyms::new(SYNSETS, EXCEPTIONS).unwrap();
        assert_eq!(s.sets("auto"), [2].into_iter().collect());
        assert_eq!(s.sets("ran"), [7].into_iter().collect()); // exception list
        assert_eq!(s.sets("cars"), [1, 2].into_iter().collect()); // "s" -> ""
        assert_eq!(s.sets("running"), FxHashSet::default()); // "runn" is no word
        assert_eq!(s.sets("bikes"), [9].into_iter().collect());
        assert!(s.sets("ss").is_empty());
    }
}
