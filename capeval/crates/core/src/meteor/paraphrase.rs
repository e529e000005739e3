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

pub struct Paraphrases {
    vocab: FxHashMap<String, u32>,
    /// Pair p: phrase words[phrase_at[p]..phrase_at[p + 1]], paraphrase likewise.
    phrase_at: Vec<u32>,
    phrase_words: Vec<u32>,
    paraphrase_at: Vec<u32>,
    paraphrase_words: Vec<u32>,
    /// Pair numbers sorted by phrase (ties in file order).
    by_phrase: Vec<u32>,
}

/// Words of a phrase line (Java's StringTokenizer delimiters).
fn tokens(line: &str) -> impl Iterator<Item = &str> {
    line.split([' ', '\t', '\n', '\r', '\x0C']).filter(|w| !w.is_empty())
}

impl Paraphrases {
    /// Read the table from its gzip-compressed text.
    pub fn from_gzip(reader: impl Read) -> std::io::Result<Self> {
        Self::from_text(BufReader::with_capacity(1 << 20, flate2::read::GzDecoder::new(reader)))
    }

    pub fn from_text(mut reader: impl BufRead) -> std::io::Result<Self> {
        let mut table = Paraphrases {
            vocab: FxHashMap::default(),
            phrase_at: vec![0],
            phrase_words: Vec::new(),
            paraphrase_at: vec![0],
            paraphrase_words: Vec::new(),
            by_phrase: Vec::new(),
        };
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
            let [phrase, paraphrase] = &lines;
            for w in tokens(phrase) {
                let id = table.id(w);
                table.phrase_words.push(id);
            }
            for w in tokens(paraphrase) {
                let id = table.id(w);
                table.paraphrase_words.push(id);
            }
            table.phrase_at.push(table.phrase_words.len() as u32);
            table.paraphrase_at.push(table.paraphrase_words.len() as u32);
        }
        let n = table.phrase_at.len() - 1;
        let mut order: Vec<u32> = (0..n as u32).collect();
        order.sort_by(|&a, &b| table.phrase(a).cmp(table.phrase(b))); // stable: file order
        table.by_phrase = order;
        Ok(table)
    }

    fn id(&mut self, word: &str) -> u32 {
        let next = self.vocab.len() as u32;
        *self.vocab.entry(word.to_string()).or_insert(next)
    }

    pub fn len(&self) -> usize {
        self.phrase_at.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn phrase(&self, p: u32) -> &[u32] {
        &self.phrase_words[self.phrase_at[p as usize] as usize..self.phrase_at[p as usize + 1] as usize]
    }

    fn paraphrase(&self, p: u32) -> &[u32] {
        &self.paraphrase_words
            [self.paraphrase_at[p as usize] as usize..self.paraphrase_at[p as usize + 1] as usize]
    }

    /// Word ids of a sentence (`None`: not in the table).
    fn ids(&self, words: &[&str]) -> Vec<Option<u32>> {
        words.iter().map(|w| self.vocab.get(*w).copied()).collect()
    }

    /// (phrase length, pair) of every phrase that starts at `words[start]`, shortest
    /// first, pairs of one phrase in file order.
    fn phrases_at(&self, words: &[Option<u32>], start: usize) -> Vec<(usize, u32)> {
        let mut found = Vec::new();
        let (mut lo, mut hi) = (0, self.by_phrase.len());
        for len in 1..=words.len() - start {
            let Some(word) = words[start + len - 1] else { break };
            // Narrow [lo, hi) to phrases whose word len-1 is `word` (all share the
            // first len-1 words already; shorter ones sort first).
            let slice = &self.by_phrase[lo..hi];
            let first = slice.partition_point(|&p| {
                let ph = self.phrase(p);
                ph.len() < len || ph[len - 1] < word
            });
            let last = slice.partition_point(|&p| {
                let ph = self.phrase(p);
                ph.len() < len || ph[len - 1] <= word
            });
            if first == last {
                break;
            }
            (lo, hi) = (lo + first, lo + last);
            for &p in &self.by_phrase[lo..hi] {
                if self.phrase(p).len() != len {
                    break; // exact-length phrases come first
                }
                found.push((len, p));
            }
        }
        found
    }

    fn occurs_at(sentence: &[Option<u32>], at: usize, words: &[u32]) -> bool {
        words.iter().enumerate().all(|(k, &w)| sentence.get(at + k).copied().flatten() == Some(w))
    }

    /// Add every paraphrase candidate: phrases of the reference found as their paraphrase
    /// in the test, then phrases of the test found in the reference.
    pub fn add_matches(&self, test: &[&str], reference: &[&str], stage: &mut Stage) {
        let (line1, line2) = (self.ids(test), self.ids(reference));
        for j in 0..line2.len() {
            for (len, p) in self.phrases_at(&line2, j) {
                let par = self.paraphrase(p);
                for i in 0..line1.len() {
                    if Self::occurs_at(&line1, i, par) {
                        stage.add(Match { start: j, length: len, match_start: i,
                                          match_length: par.len(), module: PARAPHRASE });
                    }
                }
            }
        }
        for i in 0..line1.len() {
            for (len, p) in self.phrases_at(&line1, i) {
                let par = self.paraphrase(p);
                for j in 0..line2.len() {
                    if Self::occurs_at(&line2, j, par) {
                        stage.add(Match { start: j, length: par.len(), match_start: i,
                                          match_length: len, module: PARAPHRASE });
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE: &str = "0.1\na man\na guy\n0.2\nman\nguy\n0.3\na man\nsomeone\n0.4\nbike\nbicycle\n";

    #[test]
    fn phrases_in_file_order_shortest_first() {
        let t = Paraphrases::from_text(TABLE.as_bytes()).unwrap();
        assert_eq!(t.len(), 4);
        let words = t.ids(&["a", "man", "rides"]);
        let found: Vec<(usize, u32)> = t.phrases_at(&words, 0);
        assert_eq!(found, vec![(2, 0), (2, 2)]);
        assert_eq!(t.phrases_at(&words, 1), vec![(1, 1)]);
        assert!(t.phrases_at(&words, 2).is_empty()); // "rides" is not in the table
    }

    #[test]
    fn both_directions() {
        let t = Paraphrases::from_text(TABLE.as_bytes()).unwrap();
        let test = ["someone", "on", "a", "bicycle"];
        let reference = ["a", "man", "on", "a", "bike"];
        let mut stage = Stage::for_words(&test, &reference);
        t.add_matches(&test, &reference, &mut stage);
        // "a man" (reference 0..2) = "someone" (test 0); "bike" (reference 4) = "bicycle".
        assert_eq!(stage.matches[0], vec![Match { start: 0, length: 2, match_start: 0,
                                                  match_length: 1, module: PARAPHRASE }]);
        assert_eq!(stage.matches[4].len(), 1);
    }
}
