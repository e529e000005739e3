//! METEOR's aligner: candidate matches by module, then a beam search for the alignment
//! with the most matched words, the fewest chunks and the smallest distance.
//!
//! Follows meteor-1.5.jar's behaviour exactly, quirks included (each is marked):
//! words are compared by their Java `String.hashCode` (colliding words match); the search
//! ranks with integer match counters (a fractional module weight truncates); a candidate
//! path inherits the distances of the matches tried before it at the same position; chunks
//! are recounted on the final alignment.

use rustc_hash::FxHashSet;

use super::paraphrase::Paraphrases;
use super::stem::EnglishStemmer;
use super::synonym::Synonyms;

/// Module numbers, in the order the jar runs them for English.
pub const EXACT: usize = 0;
pub const STEM: usize = 1;
pub const SYNONYM: usize = 2;
pub const PARAPHRASE: usize = 3;
pub const MODULES: usize = 4;

/// Weights the search ranks partial alignments with (the scorer's own weights differ).
const SEARCH_WEIGHTS: [f64; MODULES] = [1.0, 0.5, 0.5, 0.5];
pub const BEAM_SIZE: usize = 40;

/// Java's `String.hashCode`: over UTF-16 code units, wrapping.
pub fn java_hash(word: &str) -> i32 {
    let mut h: i32 = 0;
    for unit in word.encode_utf16() {
        h = h.wrapping_mul(31).wrapping_add(unit as i32);
    }
    h
}

/// `length` words of the reference from `start` match `match_length` words of the
/// hypothesis from `match_start`, found by `module`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Match {
    pub start: usize,
    pub length: usize,
    pub match_start: usize,
    pub match_length: usize,
    pub module: usize,
}

/// Candidate matches by reference position, and how many cover each word.
pub struct Stage {
    pub keys1: Vec<i32>,
    pub keys2: Vec<i32>,
    pub matches: Vec<Vec<Match>>,
    pub coverage1: Vec<u32>,
    pub coverage2: Vec<u32>,
}

impl Stage {
    /// The empty stage of a test and a reference sentence.
    pub fn for_words(words1: &[&str], words2: &[&str]) -> Self {
        Stage {
            keys1: words1.iter().map(|w| java_hash(w)).collect(),
            keys2: words2.iter().map(|w| java_hash(w)).collect(),
            matches: vec![Vec::new(); words2.len()],
            coverage1: vec![0; words1.len()],
            coverage2: vec![0; words2.len()],
        }
    }

    pub fn add(&mut self, m: Match) {
        self.matches[m.start].push(m);
        for c in &mut self.coverage1[m.match_start..m.match_start + m.match_length] {
            *c += 1;
        }
        for c in &mut self.coverage2[m.start..m.start + m.length] {
            *c += 1;
        }
    }

    fn word_pairs(&mut self, module: usize, key1: &[i32], key2: &[i32], skip_equal_words: bool) {
        for j in 0..key2.len() {
            for i in 0..key1.len() {
                if key1[i] == key2[j] && !(skip_equal_words && self.keys1[i] == self.keys2[j]) {
                    self.add(Match { start: j, length: 1, match_start: i, match_length: 1, module });
                }
            }
        }
    }
}

/// The words an alignment matched, per module, split into content and function words.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Alignment {
    pub test_length: usize,
    pub reference_length: usize,
    pub test_function_words: usize,
    pub reference_function_words: usize,
    /// [module] -> matched words of the test (hypothesis) / reference.
    pub test_content: [usize; MODULES],
    pub reference_content: [usize; MODULES],
    pub test_function: [usize; MODULES],
    pub reference_function: [usize; MODULES],
    pub chunks: usize,
    pub matches: Vec<Match>,
}

#[derive(Clone)]
struct Path {
    matches: Vec<Option<Match>>,
    matches1: i64,
    matches2: i64,
    chunks: i64,
    idx: usize,
    last_match_end: Option<usize>,
    distance: i64,
    used1: Vec<bool>,
    used2: Vec<bool>,
}

impl Path {
    fn is_used(&self, m: &Match) -> bool {
        self.used2[m.start..m.start + m.length].iter().any(|&u| u)
            || self.used1[m.match_start..m.match_start + m.match_length].iter().any(|&u| u)
    }

    fn set_used(&mut self, m: &Match) {
        self.used2[m.start..m.start + m.length].iter_mut().for_each(|u| *u = true);
        self.used1[m.match_start..m.match_start + m.match_length].iter_mut().for_each(|u| *u = true);
    }

    /// Count `m` into the search statistics (the jar's int fields: `x += len * weight`
    /// truncates the sum).
    fn take(&mut self, m: &Match) {
        let w = SEARCH_WEIGHTS[m.module];
        self.matches1 = (self.matches1 as f64 + m.match_length as f64 * w) as i64;
        self.matches2 = (self.matches2 as f64 + m.length as f64 * w) as i64;
        if self.last_match_end.is_some_and(|end| m.match_start != end) {
            self.chunks += 1;
        }
        self.idx = m.start + m.length;
        self.last_match_end = Some(m.match_start + m.match_length);
    }

    /// The jar's ranking: more weighted matches, then fewer chunks, then less distance.
    fn rank(&self, other: &Path) -> std::cmp::Ordering {
        (other.matches1 + other.matches2)
            .cmp(&(self.matches1 + self.matches2))
            .then(self.chunks.cmp(&other.chunks))
            .then(self.distance.cmp(&other.distance))
    }
}

/// What the aligner needs besides the words: function words and the matchers' resources.
pub struct Aligner<'a> {
    pub function_words: &'a FxHashSet<String>,
    pub stemmer: &'a EnglishStemmer,
    /// The matchers after exact and stem; `None` switches one off.
    pub synonyms: Option<&'a Synonyms>,
    pub paraphrases: Option<&'a Paraphrases>,
}

impl Aligner<'_> {
    /// Align `test` (the hypothesis words) with `reference`, both lower case.
    pub fn align(&self, test: &[&str], reference: &[&str]) -> Alignment {
        let mut stage = Stage::for_words(test, reference);
        // Identical sentences need exact matches only (avoids beam search errors).
        let identical = stage.keys1 == stage.keys2;
        let (k1, k2) = (stage.keys1.clone(), stage.keys2.clone());
        stage.word_pairs(EXACT, &k1, &k2, false);
        if !identical {
            let s1: Vec<i32> = test.iter().map(|w| java_hash(&self.stemmer.stem(w))).collect();
            let s2: Vec<i32> = reference.iter().map(|w| java_hash(&self.stemmer.stem(w))).collect();
            stage.word_pairs(STEM, &s1, &s2, true);
            if let Some(synonyms) = self.synonyms {
                synonyms.add_matches(test, reference, &mut stage);
            }
            if let Some(paraphrases) = self.paraphrases {
                paraphrases.add_matches(test, reference, &mut stage);
            }
        }
        let best = resolve(&stage, initial_path(&stage, test.len(), reference.len()));
        self.count(test, reference, best.matches)
    }

    fn count(&self, test: &[&str], reference: &[&str], matches: Vec<Option<Match>>) -> Alignment {
        let function1: Vec<bool> = test.iter().map(|w| self.is_function_word(w)).collect();
        let function2: Vec<bool> = reference.iter().map(|w| self.is_function_word(w)).collect();
        let mut a = Alignment {
            test_length: test.len(),
            reference_length: reference.len(),
            test_function_words: function1.iter().filter(|&&f| f).count(),
            reference_function_words: function2.iter().filter(|&&f| f).count(),
            ..Alignment::default()
        };
        for m in matches.iter().flatten() {
            for &f in &function1[m.match_start..m.match_start + m.match_length] {
                if f { a.test_function[m.module] += 1 } else { a.test_content[m.module] += 1 }
            }
            for &f in &function2[m.start..m.start + m.length] {
                if f {
                    a.reference_function[m.module] += 1
                } else {
                    a.reference_content[m.module] += 1
                }
            }
        }
        a.chunks = count_chunks(&matches);
        a.matches = matches.into_iter().flatten().collect();
        a
    }

    fn is_function_word(&self, word: &str) -> bool {
        // The jar lower-cases before the look-up; `Meteor::prepare` has lower-cased the
        // words already, so one look-up without a new string per word does.
        self.function_words.contains(word)
    }
}

/// One-to-one candidates that overlap no other candidate are fixed before the search.
fn initial_path(stage: &Stage, len1: usize, len2: usize) -> Path {
    let mut path = Path {
        matches: vec![None; len2],
        matches1: 0,
        matches2: 0,
        chunks: 0,
        idx: 0,
        last_match_end: None,
        distance: 0,
        used1: vec![false; len1],
        used2: vec![false; len2],
    };
    for (i, candidates) in stage.matches.iter().enumerate() {
        if let [m] = candidates.as_slice() {
            let overlap = (0..m.length).any(|j| stage.coverage2[i + j] != 1)
                || (0..m.match_length).any(|j| stage.coverage1[m.match_start + j] != 1);
            if !overlap {
                path.matches[i] = Some(*m);
                path.set_used(m);
            }
        }
    }
    path
}

/// The beam search, left to right over the reference words.
fn resolve(stage: &Stage, start: Path) -> Path {
    let n = stage.matches.len();
    let mut next = vec![start];
    for current in 0..=n {
        let mut paths = std::mem::take(&mut next);
        paths.sort_by(|a, b| a.rank(b)); // stable, as Java's Collections.sort
        for mut path in paths.iter().take(BEAM_SIZE).cloned() {
            if current == n {
                if path.last_match_end.is_some() {
                    path.chunks += 1; // close the last chunk
                }
                next.push(path);
                continue;
            }
            if path.used2[current] {
                if current < path.idx {
                    next.push(path); // inside a match taken earlier
                } else if let Some(m) = path.matches[path.idx] {
                    // A match fixed before the search starts here.
                    path.take(&m);
                    path.distance += (m.start as i64 - m.match_start as i64).abs();
                    next.push(path);
                }
                continue;
            }
            for m in &stage.matches[current] {
                if path.is_used(m) {
                    continue;
                }
                let mut taken = path.clone();
                taken.set_used(m);
                taken.matches[current] = Some(*m);
                taken.take(m);
                // Quirk: the jar adds the distance to the path it branched from, so later
                // candidates (and the skipping path) inherit the distances of earlier ones.
                path.distance += (m.start as i64 - m.match_start as i64).abs();
                next.push(taken);
            }
            // Or leave this reference word unmatched.
            if path.last_match_end.is_some() {
                path.chunks += 1;
                path.last_match_end = None;
            }
            path.idx += 1;
            next.push(path);
        }
        if next.is_empty() {
            // The jar warns and goes on with its best path (never seen on real captions).
            next.push(paths.swap_remove(0));
        }
    }
    next.sort_by(|a, b| a.rank(b));
    next.swap_remove(0)
}

/// Chunks of the final alignment: runs of matches contiguous in both sentences.
fn count_chunks(matches: &[Option<Match>]) -> usize {
    let mut chunks = 0;
    let mut idx = 0;
    let mut last_match_end: Option<usize> = None;
    while idx < matches.len() {
        match matches[idx] {
            None => {
                if last_match_end.take().is_some() {
                    chunks += 1;
                }
                idx += 1;
            }
            Some(m) => {
                if last_match_end.is_some_and(|end| m.match_start != end) {
                    chunks += 1;
                }
                idx = m.start + m.length;
                last_match_end = Some(m.match_start + m.match_length);
            }
        }
    }
    if last_match_end.is_some() {
        chunks += 1;
    }
    chunks
}

#[cfg(test)]
mod tests {
    use super::*;

    fn align(test: &str, reference: &str) -> Alignment {
        let function_words: FxHashSet<String> =
            ["a", "the", "on", "of"].iter().map(|w| w.to_string()).collect();
        let stemmer = EnglishStemmer::new();
        let aligner = Aligner { function_words: &function_words, stemmer: &stemmer,
                                synonyms: None, paraphrases: None };
        let t: Vec<&str> = test.split(' ').collect();
        let r: Vec<&str> = reference.split(' ').collect();
        aligner.align(&t, &r)
    }

    #[test]
    fn identical_sentences_are_one_chunk_of_exact_matches() {
        let a = align("a dog on the grass", "a dog on the grass");
        assert_eq!(a.chunks, 1);
        assert_eq!(a.test_content[EXACT], 2);
        assert_eq!(a.test_function[EXACT], 3);
        assert_eq!((a.test_function_words, a.reference_function_words), (3, 3));
    }

    #[test]
    fn chunks_break_at_gaps_and_reorderings() {
        // "dog runs" and "grass" are matched in two runs: 2 chunks.
        let a = align("dog runs on grass", "dog runs in the grass");
        assert_eq!(a.chunks, 2);
        assert_eq!(a.matches.len(), 3);
        // Swapped halves: each half is contiguous in both sentences, in the other order.
        let b = align("black cat white dog", "white dog black cat");
        assert_eq!(b.chunks, 2);
        assert_eq!(b.matches.len(), 4);
    }

    #[test]
    fn stems_match_different_forms_but_exact_wins_for_equal_words() {
        let a = align("dogs running", "dog runs");
        assert_eq!(a.test_content[STEM], 2);
        assert_eq!(a.test_content[EXACT], 0);
        assert_eq!(a.chunks, 1);
        let b = align("dogs dog", "dog");
        // "dog" = "dog" exactly; the search prefers it (weight 1) over dogs~dog (0.5).
        assert_eq!(b.matches, vec![Match { start: 0, length: 1, match_start: 1,
                                           match_length: 1, module: EXACT }]);
    }

    #[test]
    fn java_hash_codes() {
        assert_eq!(java_hash(""), 0);
        assert_eq!(java_hash("a"), 97);
        assert_eq!(java_hash("dog"), 99644);
        // "Aa" and "BB" collide in Java, so the jar's exact matcher matches them.
        assert_eq!(java_hash("Aa"), java_hash("BB"));
        assert_eq!(java_hash("hello world, this is long"), "hello world, this is long"
            .encode_utf16().fold(0i32, |h, u| h.wrapping_mul(31).wrapping_add(u as i32)));
    }
}
