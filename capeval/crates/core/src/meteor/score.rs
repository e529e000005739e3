//! METEOR's statistics and score: precision and recall weighted by module and by
//! content / function word, their harmonic mean weighted towards recall, and the
//! fragmentation penalty from the number of chunks (Denkowski & Lavie 2014; the
//! parameters of meteor-1.5.jar for English, "rank" task).

use super::align::{Alignment, MODULES};

pub const ALPHA: f64 = 0.85;
pub const BETA: f64 = 0.20;
pub const GAMMA: f64 = 0.60;
pub const DELTA: f64 = 0.75;
/// Scoring weights of exact, stem, synonym, paraphrase matches.
pub const WEIGHTS: [f64; MODULES] = [1.0, 0.6, 0.8, 0.6];

/// The sufficient statistics of one segment, or summed over a corpus, in the order of
/// the jar's 23-number stats lines.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    pub test_length: f64,
    pub reference_length: f64,
    pub test_function_words: f64,
    pub reference_function_words: f64,
    /// [module] -> [test content, reference content, test function, reference function]
    pub stage: [[f64; 4]; MODULES],
    pub chunks: f64,
    pub test_matches: f64,
    pub reference_matches: f64,
}

impl Stats {
    pub fn of(a: &Alignment) -> Self {
        let mut stage = [[0.0; 4]; MODULES];
        for (m, s) in stage.iter_mut().enumerate() {
            *s = [a.test_content[m] as f64, a.reference_content[m] as f64,
                  a.test_function[m] as f64, a.reference_function[m] as f64];
        }
        let test_matches: usize = (0..MODULES).map(|m| a.test_content[m] + a.test_function[m]).sum();
        let reference_matches: usize =
            (0..MODULES).map(|m| a.reference_content[m] + a.reference_function[m]).sum();
        Stats {
            test_length: a.test_length as f64,
            reference_length: a.reference_length as f64,
            test_function_words: a.test_function_words as f64,
            reference_function_words: a.reference_function_words as f64,
            stage,
            chunks: a.chunks as f64,
            test_matches: test_matches as f64,
            reference_matches: reference_matches as f64,
        }
    }

    /// The 23 numbers of the jar's stats line.
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = vec![self.test_length, self.reference_length, self.test_function_words,
                         self.reference_function_words];
        for s in &self.stage {
            v.extend_from_slice(s);
        }
        v.extend([self.chunks, self.test_matches, self.reference_matches]);
        v
    }

    /// From the jar's 23 numbers (see `to_vec`).
    pub fn from_slice(v: &[f64]) -> Option<Self> {
        if v.len() != 23 {
            return None;
        }
        let mut stage = [[0.0; 4]; MODULES];
        for (m, s) in stage.iter_mut().enumerate() {
            s.copy_from_slice(&v[4 + 4 * m..8 + 4 * m]);
        }
        Some(Stats { test_length: v[0], reference_length: v[1], test_function_words: v[2],
                     reference_function_words: v[3], stage, chunks: v[20],
                     test_matches: v[21], reference_matches: v[22] })
    }

    pub fn add(&mut self, other: &Stats) {
        self.test_length += other.test_length;
        self.reference_length += other.reference_length;
        self.test_function_words += other.test_function_words;
        self.reference_function_words += other.reference_function_words;
        for (s, o) in self.stage.iter_mut().zip(&other.stage) {
            for (x, y) in s.iter_mut().zip(o) {
                *x += y;
            }
        }
        // The jar adds no chunk for a segment that matches its reference perfectly (the
        // same case in which `score` sets the fragmentation to zero).
        if !other.is_perfect() {
            self.chunks += other.chunks;
        }
        self.test_matches += other.test_matches;
        self.reference_matches += other.reference_matches;
    }

    /// Every word of both sentences matched, in one chunk.
    fn is_perfect(&self) -> bool {
        self.test_matches == self.test_length
            && self.reference_matches == self.reference_length
            && self.chunks == 1.0
    }

    /// The METEOR score of these statistics (the jar's `computeMetrics`, same order of
    /// operations).
    pub fn score(&self) -> f64 {
        let test_weighted_length = DELTA * (self.test_length - self.test_function_words)
            + (1.0 - DELTA) * self.test_function_words;
        let reference_weighted_length = DELTA
            * (self.reference_length - self.reference_function_words)
            + (1.0 - DELTA) * self.reference_function_words;
        let mut test_weighted = 0.0;
        let mut reference_weighted = 0.0;
        for m in 0..MODULES {
            test_weighted += self.stage[m][0] * WEIGHTS[m] * DELTA;
        }
        for m in 0..MODULES {
            reference_weighted += self.stage[m][1] * WEIGHTS[m] * DELTA;
        }
        for m in 0..MODULES {
            test_weighted += self.stage[m][2] * WEIGHTS[m] * (1.0 - DELTA);
        }
        for m in 0..MODULES {
            reference_weighted += self.stage[m][3] * WEIGHTS[m] * (1.0 - DELTA);
        }
        let precision = test_weighted / test_weighted_length;
        let recall = reference_weighted / reference_weighted_length;
        let f_mean = 1.0 / (((1.0 - ALPHA) / precision) + (ALPHA / recall));
        let frag = if self.is_perfect() {
            0.0
        } else {
            self.chunks / ((self.test_matches + self.reference_matches) / 2.0)
        };
        let frag_penalty = GAMMA * frag.powf(BETA);
        let score = f_mean * (1.0 - frag_penalty);
        if score.is_nan() { 0.0 } else { score.max(0.0) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn score_of_a_hand_checked_segment() {
        // "a dog running on grass" against "a dog runs on the grass": all 5 test words
        // matched (running~runs by stem), 2 chunks; the jar's stats line is
        // 5 6 2 3 | 2 2 2 2 | 1 1 0 0 | 0.. | 2 5 5 and its score 0.7738...
        let mut s = Stats { test_length: 5.0, reference_length: 6.0, test_function_words: 2.0,
                            reference_function_words: 3.0, chunks: 2.0, test_matches: 5.0,
                            reference_matches: 5.0, ..Stats::default() };
        s.stage[0] = [2.0, 2.0, 2.0, 2.0];
        s.stage[1] = [1.0, 1.0, 0.0, 0.0];
        // By hand: P = (2*.75 + .6*.75 + 2*.25) / (3*.75 + 2*.25) = 2.45/2.75;
        // R = 2.45 / (3*.75 + 3*.25) = 2.45/3; frag = 2/5; pen = .6 * .4^.2.
        let p: f64 = 2.45 / 2.75;
        let r: f64 = 2.45 / 3.0;
        let f = 1.0 / ((1.0 - ALPHA) / p + ALPHA / r);
        let expected = f * (1.0 - 0.6 * 0.4f64.powf(0.2));
        assert!((s.score() - expected).abs() < 1e-15, "{} vs {expected}", s.score());
    }

    #[test]
    fn perfect_segments_add_no_chunk_to_a_corpus() {
        let mut perfect = Stats { test_length: 3.0, reference_length: 3.0, chunks: 1.0,
                                  test_matches: 3.0, reference_matches: 3.0, ..Stats::default() };
        perfect.stage[0] = [3.0, 3.0, 0.0, 0.0];
        let mut other = perfect;
        other.chunks = 2.0;
        let mut corpus = Stats::default();
        corpus.add(&perfect);
        corpus.add(&other);
        assert_eq!(corpus.chunks, 2.0);
        assert_eq!(corpus.test_matches, 6.0);
    }

    #[test]
    fn a_perfect_match_has_no_fragmentation_penalty() {
        let mut s = Stats { test_length: 3.0, reference_length: 3.0, chunks: 1.0,
                            test_matches: 3.0, reference_matches: 3.0, ..Stats::default() };
        s.stage[0] = [3.0, 3.0, 0.0, 0.0];
        assert_eq!(s.score(), 1.0);
    }
}
