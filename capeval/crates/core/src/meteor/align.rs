//! METEOR's aligner: candidate matches by module, then a beam search for the alignment
//! with the most matched words, the fewest chunks and the smallest distance.
//!
//! Follows meteor-1.5.jar's behaviour exactly, quirks included (each is marked):
//! words are compared by their Java `String.hashCode` (colliding words match); the search
//! ranks with integer match counters (a fractional module weight truncates); a candidate
//! path inherits the distances of the matches tried before it at the same position; chunks
//! are recounted on the final alignment.

use std::collections::BinaryHeap;

use super::paraphrase::{Paraphrases, PhraseStarts, TwoWordRanges};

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
    /// The empty stage of a test and a reference sentence, from their words' hashes.
    pub fn for_keys(keys1: Vec<i32>, keys2: Vec<i32>) -> Self {
        Stage {
            matches: vec![Vec::new(); keys2.len()],
            coverage1: vec![0; keys1.len()],
            coverage2: vec![0; keys2.len()],
            keys1,
            keys2,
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

    /// A one-word candidate for every pair of words (test i, reference j) that `matches`.
    fn word_pairs(&mut self, module: usize, matches: impl Fn(usize, usize) -> bool) {
        for j in 0..self.keys2.len() {
            for i in 0..self.keys1.len() {
                if matches(i, j) {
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

/// The words of a sentence a path has used.
pub trait WordSet: Clone {
    fn empty(len: usize) -> Self;
    fn contains(&self, i: usize) -> bool;
    fn insert(&mut self, i: usize);
}

/// Sentences of up to 64 words (nearly all captions): a set that copies without allocating.
impl WordSet for u64 {
    fn empty(len: usize) -> Self {
        assert!(len <= 64);
        0
    }
    fn contains(&self, i: usize) -> bool {
        self >> i & 1 == 1
    }
    fn insert(&mut self, i: usize) {
        *self |= 1 << i;
    }
}

/// Longer sentences.
impl WordSet for Vec<u64> {
    fn empty(len: usize) -> Self {
        vec![0; len.div_ceil(64)]
    }
    fn contains(&self, i: usize) -> bool {
        self[i / 64] >> (i % 64) & 1 == 1
    }
    fn insert(&mut self, i: usize) {
        self[i / 64] |= 1 << (i % 64);
    }
}

/// No match (the end of a path's chain of matches).
const NO_MATCH: u32 = u32::MAX;

/// Where a partial alignment of the search stands: what it ranks by, and the last match
/// it took. The matches it took are a chain through the search's arena (each node points
/// to the one taken before it), so that branching a path copies a few numbers instead of
/// a list.
#[derive(Clone, Copy)]
struct Progress {
    last_taken: u32,
    matches1: u32,
    matches2: u32,
    chunks: u32,
    idx: usize,
    last_match_end: Option<usize>,
    distance: u32,
}

impl Progress {
    const START: Progress = Progress { last_taken: NO_MATCH, matches1: 0, matches2: 0, chunks: 0,
                                       idx: 0, last_match_end: None, distance: 0 };

    /// Count `m` into the search statistics (the jar's int fields: `x += len * weight`
    /// truncates the sum).
    fn take(&mut self, m: &Match) {
        let w = SEARCH_WEIGHTS[m.module];
        self.matches1 = (self.matches1 as f64 + m.match_length as f64 * w) as u32;
        self.matches2 = (self.matches2 as f64 + m.length as f64 * w) as u32;
        if self.last_match_end.is_some_and(|end| m.match_start != end) {
            self.chunks += 1;
        }
        self.idx = m.start + m.length;
        self.last_match_end = Some(m.match_start + m.match_length);
    }

    /// Add a match's distance. It saturates where the jar's int would wrap, which takes
    /// 2^31 summed word offsets: captions of about a million characters, which the jar
    /// does not finish in hours.
    fn add_distance(&mut self, m: &Match) {
        self.distance = self.distance.saturating_add(m.start.abs_diff(m.match_start) as u32);
    }

    /// The jar's ranking as one number, smallest first: more weighted matches, then fewer
    /// chunks, then less distance; `order` (the path's place) breaks ties.
    fn rank(&self, order: u32) -> u128 {
        let unmatched = u32::MAX - (self.matches1 + self.matches2);
        (unmatched as u128) << 96 | (self.chunks as u128) << 64 | (self.distance as u128) << 32
            | order as u128
    }
}

/// A partial alignment of the search: its progress and the words of each sentence it
/// has used.
#[derive(Clone)]
struct Path<S> {
    progress: Progress,
    used1: S,
    used2: S,
}

impl<S: WordSet> Path<S> {
    fn is_used(&self, m: &Match) -> bool {
        (m.start..m.start + m.length).any(|i| self.used2.contains(i))
            || (m.match_start..m.match_start + m.match_length).any(|i| self.used1.contains(i))
    }

    fn set_used(&mut self, m: &Match) {
        (m.start..m.start + m.length).for_each(|i| self.used2.insert(i));
        (m.match_start..m.match_start + m.match_length).for_each(|i| self.used1.insert(i));
    }

    /// Every path this one can become at reference word `current`, in the jar's order
    /// (each candidate match, then leaving the word unmatched), as (match taken, progress).
    fn successors(&self, stage: &Stage, fixed: &[Option<Match>], current: usize,
                  mut emit: impl FnMut(Option<Match>, Progress)) {
        let mut p = self.progress;
        if current == stage.matches.len() {
            if p.last_match_end.is_some() {
                p.chunks += 1; // close the last chunk
            }
            return emit(None, p);
        }
        if self.used2.contains(current) {
            if current < p.idx {
                emit(None, p); // inside a match taken earlier
            } else if let Some(m) = fixed[p.idx] {
                // A match fixed before the search starts here.
                p.take(&m);
                p.add_distance(&m);
                emit(None, p);
            }
            return;
        }
        for m in &stage.matches[current] {
            if self.is_used(m) {
                continue;
            }
            let mut taken = p;
            taken.take(m);
            emit(Some(*m), taken);
            // Quirk: the jar adds the distance to the path it branched from, so later
            // candidates (and the skipping path) inherit the distances of earlier ones.
            p.add_distance(m);
        }
        // Or leave this reference word unmatched.
        if p.last_match_end.is_some() {
            p.chunks += 1;
            p.last_match_end = None;
        }
        p.idx += 1;
        emit(None, p);
    }
}

/// What the matchers need of one word: found once per distinct word of a corpus.
#[derive(Clone, Debug, Default)]
pub struct Word {
    /// Java hash of the word, and of its stem.
    pub hash: i32,
    pub stem_hash: i32,
    pub function: bool,
    /// The words of the corpus sharing a WordNet synonym set with this one (looking up
    /// each word and its base form), as sorted ids of the corpus's words.
    pub synonyms: Vec<u32>,
    /// The paraphrase table's id of the word.
    pub phrase_id: Option<u32>,
}

/// A sentence as the aligner sees it: its words (and their ids in the corpus), and the
/// paraphrase table's phrases starting at each of them (empty without that matcher).
pub struct Sentence<'w> {
    pub ids: &'w [u32],
    pub words: Vec<&'w Word>,
    pub phrase_ids: Vec<Option<u32>>,
    pub phrase_starts: PhraseStarts,
}

impl<'w> Sentence<'w> {
    /// The sentence of word ids `ids` into the corpus's `words`.
    /// `paraphrases`: the table and this worker's memo of its look-ups.
    pub fn new(ids: &'w [u32], words: &'w [Word],
               paraphrases: Option<(&Paraphrases, &mut TwoWordRanges)>) -> Self {
        let words: Vec<&Word> = ids.iter().map(|&i| &words[i as usize]).collect();
        let phrase_ids: Vec<Option<u32>> = words.iter().map(|w| w.phrase_id).collect();
        let phrase_starts = paraphrases.map(|(t, memo)| t.phrase_starts(&phrase_ids, memo))
            .unwrap_or_default();
        Sentence { ids, words, phrase_ids, phrase_starts }
    }

    fn keys(&self) -> Vec<i32> {
        self.words.iter().map(|w| w.hash).collect()
    }
}

/// Which matchers run after exact and stem.
pub struct Aligner<'a> {
    pub synonyms: bool,
    pub paraphrases: Option<&'a Paraphrases<'a>>,
}

impl Aligner<'_> {
    /// Align `test` (the hypothesis) with `reference`.
    pub fn align(&self, test: &Sentence, reference: &Sentence) -> Alignment {
        let (w1, w2) = (&test.words, &reference.words);
        let mut stage = Stage::for_keys(test.keys(), reference.keys());
        // Identical sentences need exact matches only (avoids beam search errors).
        let identical = stage.keys1 == stage.keys2;
        stage.word_pairs(EXACT, |i, j| w1[i].hash == w2[j].hash);
        if !identical {
            stage.word_pairs(STEM, |i, j| w1[i].stem_hash == w2[j].stem_hash
                                          && w1[i].hash != w2[j].hash);
            if self.synonyms {
                stage.word_pairs(SYNONYM, |i, j| w1[i].hash != w2[j].hash
                                                 && w1[i].synonyms.binary_search(&reference.ids[j]).is_ok());
            }
            if let Some(paraphrases) = self.paraphrases {
                paraphrases.add_matches((&test.phrase_ids, &test.phrase_starts),
                                        (&reference.phrase_ids, &reference.phrase_starts),
                                        &mut stage);
            }
        }
        count(w1, w2, best_alignment(&stage))
    }
}

fn count(test: &[&Word], reference: &[&Word], matches: Vec<Option<Match>>) -> Alignment {
    let mut a = Alignment {
        test_length: test.len(),
        reference_length: reference.len(),
        test_function_words: test.iter().filter(|w| w.function).count(),
        reference_function_words: reference.iter().filter(|w| w.function).count(),
        ..Alignment::default()
    };
    for m in matches.iter().flatten() {
        for w in &test[m.match_start..m.match_start + m.match_length] {
            if w.function { a.test_function[m.module] += 1 } else { a.test_content[m.module] += 1 }
        }
        for w in &reference[m.start..m.start + m.length] {
            if w.function {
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

/// One-to-one candidates that overlap no other candidate are fixed before the search.
fn fixed_matches(stage: &Stage) -> Vec<Option<Match>> {
    stage.matches.iter().enumerate().map(|(i, candidates)| match candidates.as_slice() {
        [m] if (0..m.length).all(|j| stage.coverage2[i + j] == 1)
            && (0..m.match_length).all(|j| stage.coverage1[m.match_start + j] == 1) => Some(*m),
        _ => None,
    }).collect()
}

/// The search's best alignment: for each reference word, the match starting there.
fn best_alignment(stage: &Stage) -> Vec<Option<Match>> {
    let fixed = fixed_matches(stage);
    if stage.keys1.len().max(stage.keys2.len()) <= 64 {
        resolve::<u64>(stage, fixed)
    } else {
        resolve::<Vec<u64>>(stage, fixed)
    }
}

/// A path of the next step before it is built: its rank, the current path it comes
/// from, the match it takes there, and its progress.
struct Successor {
    rank: u128,
    parent: usize,
    taken: Option<Match>,
    progress: Progress,
}

impl PartialEq for Successor {
    fn eq(&self, other: &Self) -> bool {
        self.rank == other.rank
    }
}

impl Eq for Successor {}

impl PartialOrd for Successor {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Successor {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.rank.cmp(&other.rank)
    }
}

/// The `BEAM_SIZE` best successors of one step, chosen as they are generated.
///
/// The jar lists every successor, sorts the list (stably) and keeps the first 40. With a
/// long hypothesis a common reference word has thousands of candidate matches, so that
/// list, and each path's copy of the words it used, grew with the caption. A successor's
/// rank needs only its progress, so only the kept ones are built; its place in the
/// generation order breaks ties, which makes the choice the stable sort's.
struct Beam {
    best: BinaryHeap<Successor>,
    generated: u32,
}

impl Beam {
    fn new() -> Self {
        Beam { best: BinaryHeap::with_capacity(BEAM_SIZE + 1), generated: 0 }
    }

    fn offer(&mut self, parent: usize, taken: Option<Match>, progress: Progress) {
        let rank = progress.rank(self.generated);
        self.generated += 1;
        if self.best.len() == BEAM_SIZE {
            if self.best.peek().is_some_and(|worst| worst.rank < rank) {
                return;
            }
            self.best.pop();
        }
        self.best.push(Successor { rank, parent, taken, progress });
    }

    /// The kept successors, best first, built from the `paths` they come from; the
    /// matches they take go into the arena. Empties the beam for the next step.
    fn build<S: WordSet>(&mut self, paths: &[Path<S>], arena: &mut Vec<(Match, u32)>)
                         -> Vec<Path<S>> {
        self.generated = 0;
        std::mem::take(&mut self.best).into_sorted_vec().into_iter().map(|s| {
            let parent = &paths[s.parent];
            let mut path = Path { progress: s.progress, used1: parent.used1.clone(),
                                  used2: parent.used2.clone() };
            if let Some(m) = s.taken {
                path.set_used(&m);
                arena.push((m, parent.progress.last_taken));
                path.progress.last_taken = arena.len() as u32 - 1;
            }
            path
        }).collect()
    }
}

/// The beam search, left to right over the reference words. Its memory is the kept
/// paths' used-word sets and at most `BEAM_SIZE` arena nodes per reference word, however
/// many candidates there are.
fn resolve<S: WordSet>(stage: &Stage, fixed: Vec<Option<Match>>) -> Vec<Option<Match>> {
    let n = stage.matches.len();
    let mut start = Path { progress: Progress::START, used1: S::empty(stage.keys1.len()),
                           used2: S::empty(n) };
    fixed.iter().flatten().for_each(|m| start.set_used(m));
    // Taken matches: (match, the node taken before it).
    let mut arena: Vec<(Match, u32)> = Vec::new();
    let mut paths = vec![start];
    let mut beam = Beam::new();
    for current in 0..=n {
        for (parent, path) in paths.iter().enumerate() {
            path.successors(stage, &fixed, current,
                            |taken, progress| beam.offer(parent, taken, progress));
        }
        let next = beam.build(&paths, &mut arena);
        if next.is_empty() {
            // The jar warns and goes on with its best path (never seen on real captions).
            paths.truncate(1);
        } else {
            paths = next;
        }
    }
    let mut matches = fixed;
    let mut node = paths[0].progress.last_taken;
    while node != NO_MATCH {
        let (m, before) = arena[node as usize];
        matches[m.start] = Some(m);
        node = before;
    }
    matches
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

    use crate::meteor::stem::EnglishStemmer;

    /// Exact and stem matching, with a few function words.
    fn align(test: &str, reference: &str) -> Alignment {
        let stemmer = EnglishStemmer::new();
        let word = |w: &str| Word { hash: java_hash(w), stem_hash: java_hash(&stemmer.stem(w)),
                                    function: ["a", "the", "on", "of"].contains(&w),
                                    ..Word::default() };
        let words: Vec<Word> = test.split(' ').chain(reference.split(' ')).map(word).collect();
        let ids: Vec<u32> = (0..words.len() as u32).collect();
        let n = test.split(' ').count();
        let (t, r) = (Sentence::new(&ids[..n], &words, None), Sentence::new(&ids[n..], &words, None));
        Aligner { synonyms: false, paraphrases: None }.align(&t, &r)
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
