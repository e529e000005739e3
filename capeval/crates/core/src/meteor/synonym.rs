//! METEOR's synonym matcher: WordNet synonym sets, with WordNet's morphology for
//! inflected forms (an exception list, then suffix rules).
//!
//! Two words match when they are different words (by Java hash) that share a synonym
//! set, looking up each word both as it is and by its base form. Read from the jar's
//! `synonym/english.synsets` (word line, then a line of synset numbers) and
//! `synonym/english.exceptions` (base line, then a line of its irregular forms).

use rustc_hash::FxHashMap;

use super::tables::{Csr, Sections, StringTable, Writer};

/// WordNet 3's detachment rules (noun, verb, adjective), tried in this order.
const SUFFIXES: [(&str, &str); 20] = [
    ("s", ""), ("ses", "s"), ("xes", "x"), ("zes", "z"), ("ches", "ch"), ("shes", "sh"),
    ("men", "man"), ("ies", "y"),
    ("s", ""), ("ies", "y"), ("es", "e"), ("es", ""), ("ed", "e"), ("ed", ""), ("ing", "e"),
    ("ing", ""),
    ("er", ""), ("est", ""), ("er", "e"), ("est", "e"),
];

/// The synonym tables, as kept in the resource cache: WordNet words with their synonym
/// sets, and irregular forms with their base words (ids of `words`).
#[derive(Clone, Copy)]
pub struct Synonyms<'a> {
    words: StringTable<'a>,
    sets: Csr<'a>,
    forms: StringTable<'a>,
    bases: Csr<'a>,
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

/// Write the tables of the jar's `english.synsets` and `english.exceptions` texts.
pub fn write(writer: &mut Writer, synsets: &str, exceptions: &str) -> Result<(), String> {
    let mut by_word: FxHashMap<&str, Vec<u32>> = FxHashMap::default();
    for (word, sets) in lines_in_pairs(synsets) {
        let ids = tokens(sets)
            .map(|t| t.parse::<u32>().map_err(|_| format!("english.synsets: bad set number {t:?} \
                                                          for {word:?}")))
            .collect::<Result<Vec<u32>, String>>()?;
        by_word.insert(word, ids); // a later entry replaces, as the jar's put
    }
    let ids = StringTable::write(writer, "synonym.words", by_word.keys().copied());
    let mut rows = vec![Vec::new(); ids.len()];
    for (word, sets) in by_word {
        rows[ids[word] as usize] = sets;
    }
    Csr::write(writer, "synonym.sets", &rows);

    let mut bases: FxHashMap<&str, Vec<u32>> = FxHashMap::default();
    for (base, forms) in lines_in_pairs(exceptions) {
        for form in tokens(forms) {
            // A base outside WordNet's words has no sets: the form keeps no base, but it
            // stays an exception (it is not sent through the suffix rules).
            let row = bases.entry(form).or_default();
            row.extend(ids.get(base));
        }
    }
    let form_ids = StringTable::write(writer, "synonym.forms", bases.keys().copied());
    let mut rows = vec![Vec::new(); form_ids.len()];
    for (form, base_ids) in bases {
        rows[form_ids[form] as usize] = base_ids;
    }
    Csr::write(writer, "synonym.bases", &rows);
    Ok(())
}

impl<'a> Synonyms<'a> {
    pub fn read(sections: &Sections<'a>) -> Result<Self, String> {
        let s = Synonyms { words: sections.string_table("synonym.words")?,
                           sets: sections.csr("synonym.sets")?,
                           forms: sections.string_table("synonym.forms")?,
                           bases: sections.csr("synonym.bases")? };
        let fits = s.sets.rows() == s.words.len() && s.bases.rows() == s.forms.len()
            && s.bases.max_value().is_none_or(|m| (m as usize) < s.words.len());
        if fits { Ok(s) } else { Err("synonym tables do not fit together".into()) }
    }

    /// The synonym sets of `word` and of its base form, sorted.
    pub fn sets(&self, word: &str) -> Vec<u32> {
        let mut sets = Vec::new();
        let mut add = |id: u32| sets.extend_from_slice(self.sets.row(id as usize));
        if let Some(id) = self.words.find(word) {
            add(id);
        }
        match self.forms.find(word) {
            Some(form) => self.bases.row(form as usize).iter().for_each(|&b| add(b)),
            None => {
                if let Some(base) = self.morph(word) {
                    add(base);
                }
            }
        }
        sets.sort_unstable();
        sets.dedup();
        sets
    }

    /// WordNet's base form by suffix rules: the first candidate that is a WordNet word;
    /// words ending in "ss" and words of up to 2 characters are their own.
    fn morph(&self, word: &str) -> Option<u32> {
        if word.ends_with("ss") || word.encode_utf16().count() <= 2 {
            return self.words.find(word);
        }
        // The jar also keeps a "ful" ending to re-attach, but no rule's suffix can end a
        // "...ful" word, so it never comes into play.
        SUFFIXES.iter().find_map(|(suffix, ending)| {
            let stem = word.strip_suffix(suffix)?;
            self.words.find(&format!("{stem}{ending}"))
        })
    }
}

/// For each word (given by its synonym sets), the sorted ids of the words sharing a set
/// with it, itself included when it has a set.
pub fn neighbours(sets_of_words: &[Vec<u32>]) -> Vec<Vec<u32>> {
    let mut by_set: Vec<(u32, u32)> = sets_of_words.iter().enumerate()
        .flat_map(|(w, sets)| sets.iter().map(move |&set| (set, w as u32)))
        .collect();
    by_set.sort_unstable();
    let mut out = vec![Vec::new(); sets_of_words.len()];
    for group in by_set.chunk_by(|a, b| a.0 == b.0) {
        for &(_, w) in group {
            out[w as usize].extend(group.iter().map(|&(_, v)| v));
        }
    }
    for row in &mut out {
        row.sort_unstable();
        row.dedup();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::meteor::tables::AlignedBytes;

    const SYNSETS: &str = "car\n1 2\nauto\n2\nrun\n7\nbike\n9\nbicycle\n9\n";
    const EXCEPTIONS: &str = "run\nran\nrunned\nrunnned\n";

    #[test]
    fn sets_by_word_exception_and_suffix_rule() {
        let mut w = Writer::default();
        write(&mut w, SYNSETS, EXCEPTIONS).unwrap();
        let file = AlignedBytes::new(&w.finish());
        let s = Synonyms::read(&Sections::parse(file.as_bytes()).unwrap()).unwrap();
        assert_eq!(s.sets("auto"), [2]);
        assert_eq!(s.sets("ran"), [7]); // exception list
        assert_eq!(s.sets("cars"), [1, 2]); // "s" -> ""
        assert!(s.sets("running").is_empty()); // "runn" is no word
        assert!(s.sets("runnned").is_empty()); // an exception whose base is no word
        assert_eq!(s.sets("bikes"), [9]);
        assert!(s.sets("ss").is_empty());
        assert_eq!(s.sets("bicycles"), [9]);
        let words = ["bike", "car", "bicycles", "auto", "the"].map(|w| s.sets(w));
        assert_eq!(neighbours(&words), vec![vec![0, 2], vec![1, 3], vec![0, 2], vec![1, 3], vec![]]);
    }
}
