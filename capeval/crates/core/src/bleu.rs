//! BLEU-1..4 as pycocoevalcap computes it (Papineni et al. 2002, "closest" reference length).
//!
//! Everything derives from per-image sufficient statistics ([`BleuStats`]); corpus and
//! per-image scores apply the same smoothed formula (`tiny`, `small`) the official tool does.

use crate::corpus::{NGram, NGramCounts, MAX_N};
use crate::numeric::c_pow;
use rustc_hash::FxHashMap;

const TINY: f64 = 1e-15;
const SMALL: f64 = 1e-9;

/// Sufficient statistics of one image (or, summed, of a corpus).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BleuStats {
    /// Hypothesis length in tokens.
    pub testlen: u64,
    /// Effective reference length: the reference length closest to `testlen`, ties to the shorter.
    pub reflen: u64,
    /// Hypothesis n-grams of each order, `max(0, testlen - n + 1)`.
    pub guess: [u64; MAX_N],
    /// Hypothesis n-grams of each order matched, clipped by the maximum reference count.
    pub correct: [u64; MAX_N],
}

impl BleuStats {
    /// Statistics of one hypothesis against its references, all as token id sequences.
    pub fn of_image(hyp: &[u32], refs: &[Vec<u32>], max_n: usize) -> Self {
        let refs: Vec<NGramCounts> = refs.iter().map(|r| NGramCounts::new(r, max_n)).collect();
        Self::of_counts(&NGramCounts::new(hyp, max_n), &refs, max_n)
    }

    /// Statistics of one hypothesis against its references, from their n-gram counts.
    pub fn of_counts(hyp: &NGramCounts, refs: &[NGramCounts], max_n: usize) -> Self {
        let testlen = hyp.num_tokens() as u64;
        let reflen = refs
            .iter()
            .map(|r| r.num_tokens() as u64)
            .min_by_key(|&l| (l.abs_diff(testlen), l))
            .expect("BLEU needs at least one reference");
        let mut stats = BleuStats {
            testlen,
            reflen,
            ..Default::default()
        };
        for n in 1..=max_n {
            stats.guess[n - 1] = (testlen + 1).saturating_sub(n as u64);
        }
        // Captions are short: scanning each reference's n-grams of the same order is
        // cheaper than building a table of maximum counts. Long ones get the table.
        let long = refs
            .iter()
            .any(|r| r.by_first_occurrence.len() > 4 * LINEAR_LIMIT);
        let table: FxHashMap<NGram, u32> = if long {
            max_counts(refs)
        } else {
            FxHashMap::default()
        };
        for n in 1..=max_n {
            for &(ngram, count) in hyp.of_order(n) {
                let clip = if long {
                    table.get(&ngram).copied().unwrap_or(0)
                } else {
                    refs.iter()
                        .filter_map(|r| r.of_order(n).iter().find(|&&(g, _)| g == ngram))
                        .map(|&(_, c)| c)
                        .max()
                        .unwrap_or(0)
                };
                stats.correct[n - 1] += count.min(clip) as u64;
            }
        }
        stats
    }

    /// Add another image's statistics (corpus BLEU sums them).
    pub fn add(&mut self, other: &BleuStats) {
        self.testlen += other.testlen;
        self.reflen += other.reflen;
        for n in 0..MAX_N {
            self.guess[n] += other.guess[n];
            self.correct[n] += other.correct[n];
        }
    }

    /// BLEU-1..max_n from these statistics, as `BleuScorer.compute_score` computes them.
    pub fn scores(&self, max_n: usize) -> Vec<f64> {
        let mut scores = Vec::with_capacity(max_n);
        let mut product = 1.0f64;
        for n in 0..max_n {
            product *= (self.correct[n] as f64 + TINY) / (self.guess[n] as f64 + SMALL);
            scores.push(c_pow(product, 1.0 / (n as f64 + 1.0)));
        }
        let ratio = (self.testlen as f64 + TINY) / (self.reflen as f64 + SMALL);
        if ratio < 1.0 {
            let brevity = (1.0 - 1.0 / ratio).exp();
            for s in &mut scores {
                *s *= brevity;
            }
        }
        scores
    }
}

/// References longer than this many tokens (n-grams / 4) are matched through a table.
const LINEAR_LIMIT: usize = 32;

/// For each reference n-gram, its maximum count over the references (the clip).
fn max_counts(refs: &[NGramCounts]) -> FxHashMap<NGram, u32> {
    let mut max: FxHashMap<NGram, u32> = FxHashMap::default();
    for r in refs {
        for &(ngram, count) in &r.by_first_occurrence {
            let slot = max.entry(ngram).or_insert(0);
            *slot = (*slot).max(count);
        }
    }
    max
}

/// Corpus BLEU-1..max_n and the summed statistics of per-image statistics.
pub fn corpus(per_image: &[BleuStats], max_n: usize) -> (Vec<f64>, BleuStats) {
    let mut total = BleuStats::default();
    for s in per_image {
        total.add(s);
    }
    (total.scores(max_n), total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::corpus::Vocab;

    fn stats(hyp: &str, refs: &[&str]) -> BleuStats {
        let mut v = Vocab::new();
        let refs: Vec<Vec<u32>> = refs.iter().map(|r| v.intern_caption(r)).collect();
        let hyp = v.intern_caption(hyp);
        BleuStats::of_image(&hyp, &refs, 4)
    }

    #[test]
    fn clipping_uses_the_max_count_over_references() {
        // "the the the": one ref has "the" twice, so at most 2 count.
        let s = stats("the the the", &["the cat the", "the dog"]);
        assert_eq!(s.correct, [2, 0, 0, 0]);
        assert_eq!(s.guess, [3, 2, 1, 0]);
    }

    #[test]
    fn closest_reference_length_ties_go_to_the_shorter() {
        assert_eq!(stats("a b c d", &["a b c", "a b c d e"]).reflen, 3);
        assert_eq!(stats("a b c d", &["a b c d e f", "a b c d e"]).reflen, 5);
    }

    #[test]
    fn hand_computed_bleu() {
        // hyp "a b c" vs ref "a b d": p1 = 2/3, p2 = 1/2, no brevity penalty.
        let s = stats("a b c", &["a b d"]);
        let b = s.scores(2);
        assert!((b[0] - 2.0 / 3.0).abs() < 1e-8);
        assert!((b[1] - (2.0f64 / 3.0 * 0.5).sqrt()).abs() < 1e-8);
    }

    #[test]
    fn brevity_penalty_applies_when_shorter() {
        let s = stats("a b", &["a b c d"]);
        let b = s.scores(1)[0];
        assert!((b - (1.0f64 - 2.0).exp()).abs() < 1e-8);
    }
}
