//! METEOR's paraphrase matcher: phrase pairs of the paraphrase table, both directions.
//!
//! The table (the jar's `data/paraphrase-en.gz`: groups of three lines, a probability
//! that is never used, a phrase, its paraphrase; 5.27 million pairs) is kept as word-id
//! arrays sorted by phrase, so that "every phrase starting at word j of the sentence" is
//! a few binary searches, and the pairs of one phrase come out in file order, as from
//! the jar's transducer.

use std::io::{BufRead, BufReader, Read};

use rustc_hash::FxHashMap;

use super::align::{Match, Stage, PARAPHRASE};
use super::tables::{Csr, Sections, StringTable, Writer};

/// The table as kept in the resource cache: its words (a phrase word's id is its rank),
/// its distinct phrases sorted as word-id sequences, and each phrase's paraphrases in
/// file order.
#[derive(Clone, Copy)]
pub struct Paraphrases<'a> {
    words: StringTable<'a>,
    phrases: Csr<'a>,
    /// Phrases starting with word w: `first[w]..first[w + 1]`.
    first: &'a [u32],
    /// Paraphrases of phrase p: rows `pairs[p]..pairs[p + 1]` of `paraphrases`.
    pairs: &'a [u32],
    paraphrases: Csr<'a>,
}

/// Where a sentence's phrases start: per word, (phrase length, phrase) of every phrase of
/// the table starting there, shortest first.
pub type PhraseStarts = Vec<Vec<(usize, u32)>>;

/// A memo of the phrases starting with two given words (a range of `phrases`): the
/// longest of the look-ups, and the same few thousand word pairs come back in every
/// caption. One per worker thread.
pub type TwoWordRanges = FxHashMap<(u32, u32), (usize, usize)>;

/// Words of a phrase line (Java's StringTokenizer delimiters).
fn tokens(line: &str) -> impl Iterator<Item = &str> {
    line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty())
}

/// Write the tables of the gzip-compressed paraphrase text (`paraphrase-en.gz`).
pub fn write_gzip(writer: &mut Writer, reader: impl Read) -> std::io::Result<()> {
    write(writer, BufReader::with_capacity(1 << 20, flate2::read::GzDecoder::new(reader)))
}

/// Write the tables of the paraphrase text: groups of three lines, a probability (never
/// used), a phrase, its paraphrase.
pub fn write(writer: &mut Writer, mut reader: impl BufRead) -> std::io::Result<()> {
    // Words get first-seen ids while reading, their ranks afterwards.
    let mut vocab: FxHashMap<String, u32> = FxHashMap::default();
    let mut intern = |w: &str, into: &mut Vec<u32>| {
        let next = vocab.len() as u32;
        into.push(*vocab.entry(w.to_string()).or_insert(next));
    };
    let (mut phrase_at, mut phrase_words) = (vec![0u32], Vec::new());
    let (mut target_at, mut target_words) = (vec![0u32], Vec::new());
    let mut line = String::new();
    let mut lines = [String::new(), String::new()];
    loop {
        line.clear();
        if reader.read_line(&mut line)? == 0 {
            break; // the probability line of the next pair, or the end
        }
        for l in &mut lines {
            l.clear();
            reader.read_line(l)?;
        }
        tokens(&lines[0]).for_each(|w| intern(w, &mut phrase_words));
        tokens(&lines[1]).for_each(|w| intern(w, &mut target_words));
        phrase_at.push(phrase_words.len() as u32);
        target_at.push(target_words.len() as u32);
    }
    let ranks = StringTable::write(writer, "paraphrase.words", vocab.keys().map(String::as_str));
    let mut rank_of = vec![0u32; vocab.len()];
    for (word, &id) in &vocab {
        rank_of[id as usize] = ranks[word.as_str()];
    }
    for w in phrase_words.iter_mut().chain(target_words.iter_mut()) {
        *w = rank_of[*w as usize];
    }
    let range = |at: &[u32], p: u32| at[p as usize] as usize..at[p as usize + 1] as usize;
    let phrase = |p: u32| &phrase_words[range(&phrase_at, p)];
    // An empty phrase can match nothing: it is left out.
    let mut order: Vec<u32> = (0..phrase_at.len() as u32 - 1)
        .filter(|&p| !phrase(p).is_empty()).collect();
    order.sort_by(|&a, &b| phrase(a).cmp(phrase(b))); // stable: file order within a phrase

    // Distinct phrases, and where each one's pairs start in `order`.
    let mut distinct: Vec<&[u32]> = Vec::new();
    let mut pairs = Vec::new();
    for (k, &p) in order.iter().enumerate() {
        if distinct.last() != Some(&phrase(p)) {
            distinct.push(phrase(p));
            pairs.push(k as u32);
        }
    }
    pairs.push(order.len() as u32);
    let first: Vec<u32> = (0..=vocab.len())
        .map(|w| distinct.partition_point(|ph| (ph[0] as usize) < w) as u32).collect();
    Csr::write(writer, "paraphrase.phrases", &distinct);
    writer.u32s("paraphrase.first", &first);
    writer.u32s("paraphrase.pairs", &pairs);
    Csr::write(writer, "paraphrase.targets",
               order.iter().map(|&p| &target_words[range(&target_at, p)]));
    Ok(())
}

/// The first position in `lo..hi` where `before` turns false (it is true, then false).
fn partition(mut lo: usize, mut hi: usize, before: impl Fn(usize) -> bool) -> usize {
    while lo < hi {
        let mid = (lo + hi) / 2;
        if before(mid) { lo = mid + 1 } else { hi = mid }
    }
    lo
}

impl<'a> Paraphrases<'a> {
    pub fn read(sections: &Sections<'a>) -> Result<Self, String> {
        let t = Paraphrases { words: sections.string_table("paraphrase.words")?,
                              phrases: sections.csr("paraphrase.phrases")?,
                              first: sections.u32s("paraphrase.first")?,
                              pairs: sections.u32s("paraphrase.pairs")?,
                              paraphrases: sections.csr("paraphrase.targets")? };
        let monotone = |a: &[u32], len: usize| a.first() == Some(&0)
            && a.last() == Some(&(len as u32)) && a.windows(2).all(|w| w[0] <= w[1]);
        let fits = t.first.len() == t.words.len() + 1 && monotone(t.first, t.phrases.rows())
            && t.pairs.len() == t.phrases.rows() + 1 && monotone(t.pairs, t.paraphrases.rows());
        if fits { Ok(t) } else { Err("paraphrase tables do not fit together".into()) }
    }

    /// Number of phrase pairs.
    pub fn len(&self) -> usize {
        self.paraphrases.rows()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The table's id of `word`, if it is in a phrase.
    pub fn word_id(&self, word: &str) -> Option<u32> {
        self.words.find(word)
    }

    /// Every phrase of the table starting at each word of a sentence (its word ids).
    pub fn phrase_starts(&self, sentence: &[Option<u32>], memo: &mut TwoWordRanges) -> PhraseStarts {
        (0..sentence.len()).map(|start| self.phrases_at(sentence, start, memo)).collect()
    }

    /// The phrases in `lo..hi` (which share their first len-1 words) whose word len-1 is
    /// `word`: shorter phrases sort first, then by that word.
    fn narrow(&self, (lo, hi): (usize, usize), len: usize, word: u32) -> (usize, usize) {
        let key = |p: usize| {
            let ph = self.phrases.row(p);
            (ph.len() >= len).then(|| ph[len - 1])
        };
        let from = partition(lo, hi, |p| key(p).is_none_or(|w| w < word));
        (from, partition(from, hi, |p| key(p).is_none_or(|w| w <= word)))
    }

    /// (phrase length, phrase) of every phrase starting at `sentence[start]`.
    fn phrases_at(&self, sentence: &[Option<u32>], start: usize,
                  memo: &mut TwoWordRanges) -> Vec<(usize, u32)> {
        let mut found = Vec::new();
        let Some(w0) = sentence[start] else { return found };
        let (mut lo, mut hi) = (self.first[w0 as usize] as usize,
                                self.first[w0 as usize + 1] as usize);
        for len in 1..=sentence.len() - start {
            if len > 1 {
                let Some(word) = sentence[start + len - 1] else { break };
                (lo, hi) = if len == 2 {
                    *memo.entry((w0, word)).or_insert_with(|| self.narrow((lo, hi), 2, word))
                } else {
                    self.narrow((lo, hi), len, word)
                };
            }
            if lo == hi {
                break;
            }
            if self.phrases.row(lo).len() == len {
                found.push((len, lo as u32)); // the phrase itself sorts before longer ones
            }
        }
        found
    }

    fn paraphrases_of(&self, phrase: u32) -> impl Iterator<Item = &'a [u32]> + '_ {
        let (from, to) = (self.pairs[phrase as usize], self.pairs[phrase as usize + 1]);
        (from..to).map(|pair| self.paraphrases.row(pair as usize))
    }

    fn occurs_at(sentence: &[Option<u32>], at: usize, words: &[u32]) -> bool {
        words.iter().enumerate().all(|(k, &w)| sentence.get(at + k).copied().flatten() == Some(w))
    }

    /// Add every paraphrase candidate: phrases of the reference found as their paraphrase
    /// in the test, then phrases of the test found in the reference.
    pub fn add_matches(&self, test: (&[Option<u32>], &PhraseStarts),
                       reference: (&[Option<u32>], &PhraseStarts), stage: &mut Stage) {
        let ((line1, starts1), (line2, starts2)) = (test, reference);
        // Bit `id % 64` of each word: most paraphrases start with a word the other
        // sentence lacks, and one test of the mask says so.
        let mask = |line: &[Option<u32>]| line.iter().flatten().fold(0u64, |m, w| m | 1 << (w % 64));
        let may_occur = |mask: u64, par: &[u32]| par.first().is_some_and(|w| mask >> (w % 64) & 1 == 1);
        let (mask1, mask2) = (mask(line1), mask(line2));
        for (j, starts) in starts2.iter().enumerate() {
            for &(len, phrase) in starts {
                for par in self.paraphrases_of(phrase).filter(|par| may_occur(mask1, par)) {
                    for i in 0..line1.len() {
                        if Self::occurs_at(line1, i, par) {
                            stage.add(Match { start: j, length: len, match_start: i,
                                              match_length: par.len(), module: PARAPHRASE });
                        }
                    }
                }
            }
        }
        for (i, starts) in starts1.iter().enumerate() {
            for &(len, phrase) in starts {
                for par in self.paraphrases_of(phrase).filter(|par| may_occur(mask2, par)) {
                    for j in 0..line2.len() {
                        if Self::occurs_at(line2, j, par) {
                            stage.add(Match { start: j, length: par.len(), match_start: i,
                                              match_length: len, module: PARAPHRASE });
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::meteor::tables::AlignedBytes;

    const TABLE: &str = "0.1\na man\na guy\n0.2\nman\nguy\n0.3\na man\nsomeone\n0.4\nbike\nbicycle\n";

    fn table() -> AlignedBytes {
        let mut w = Writer::default();
        write(&mut w, TABLE.as_bytes()).unwrap();
        AlignedBytes::new(&w.finish())
    }

    fn ids(t: &Paraphrases, words: &[&str]) -> Vec<Option<u32>> {
        words.iter().map(|w| t.word_id(w)).collect()
    }

    #[test]
    fn phrases_shortest_first_paraphrases_in_file_order() {
        let file = table();
        let t = Paraphrases::read(&Sections::parse(file.as_bytes()).unwrap()).unwrap();
        assert_eq!(t.len(), 4);
        let words = ids(&t, &["a", "man", "rides"]);
        let starts = t.phrase_starts(&words, &mut TwoWordRanges::default());
        assert_eq!(starts[0].len(), 1); // "a man" (there is no phrase "a")
        assert_eq!(starts[0][0].0, 2);
        let targets: Vec<Vec<Option<u32>>> = t.paraphrases_of(starts[0][0].1)
            .map(|p| p.iter().map(|&w| Some(w)).collect()).collect();
        assert_eq!(targets, vec![ids(&t, &["a", "guy"]), ids(&t, &["someone"])]);
        assert_eq!(starts[1].iter().map(|s| s.0).collect::<Vec<_>>(), vec![1]); // "man"
        assert!(starts[2].is_empty()); // "rides" is not in the table
    }

    #[test]
    fn both_directions() {
        let file = table();
        let t = Paraphrases::read(&Sections::parse(file.as_bytes()).unwrap()).unwrap();
        let test = ["someone", "on", "a", "bicycle"];
        let reference = ["a", "man", "on", "a", "bike"];
        let (l1, l2) = (ids(&t, &test), ids(&t, &reference));
        let mut memo = TwoWordRanges::default();
        let (s1, s2) = (t.phrase_starts(&l1, &mut memo), t.phrase_starts(&l2, &mut memo));
        let mut stage = Stage::for_keys(vec![0; 4], vec![1; 5]);
        t.add_matches((&l1, &s1), (&l2, &s2), &mut stage);
        // "a man" (reference 0..2) = "someone" (test 0); "bike" (reference 4) = "bicycle".
        assert_eq!(stage.matches[0], vec![Match { start: 0, length: 2, match_start: 0,
                                                  match_length: 1, module: PARAPHRASE }]);
        assert_eq!(stage.matches[4].len(), 1);
    }
}
