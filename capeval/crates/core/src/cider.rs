//! CIDEr-D (Vedantam et al. 2015) as pycocoevalcap computes it, reported there as "CIDEr".
//!
//! A [`CiderD`] is built once from a reference corpus: document frequencies and the
//! tf-idf vectors of every reference are computed up front, so scoring a hypothesis only
//! touches its own n-grams. `evaluate` builds one from the references of the scored
//! images (what the official tool does); reward computation builds one from the training
//! references and scores many batches against it.
//!
//! Floating-point order follows `cider_scorer.py`: n-gram dictionaries iterate in
//! first-occurrence order (unigrams, then bigrams, ...), squares go through `pow`, the
//! length penalty is `e ** x`, and the four n-gram scores are averaged with `numpy.mean`.

use crate::corpus::{order, NGram, NGramCounts, MAX_N};
use crate::numeric::{c_pow, numpy_mean};
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// The official sigma of the Gaussian length penalty.
pub const SIGMA: f64 = 6.0;

/// Dense id of an n-gram that occurs in the reference corpus.
type NGramId = u32;

/// A reference's tf-idf vector: weights sorted by n-gram id for lookups, and the per-order
/// norms and bigram count the similarity needs.
#[derive(Debug, Clone)]
struct ReferenceVector {
    weights: Vec<(NGramId, f64)>,
    norms: [f64; MAX_N],
    /// Number of bigrams: what the official length penalty compares.
    length: i64,
}

impl ReferenceVector {
    fn weight(&self, id: NGramId) -> f64 {
        match self.weights.binary_search_by_key(&id, |&(g, _)| g) {
            Ok(i) => self.weights[i].1,
            Err(_) => 0.0,
        }
    }
}

/// A hypothesis' tf-idf vector in first-occurrence order (as the official dicts iterate);
/// `None` marks an n-gram no reference has.
struct HypothesisVector {
    weights: Vec<(Option<NGramId>, f64)>,
    starts: [usize; MAX_N + 1],
    norms: [f64; MAX_N],
    length: i64,
}

impl HypothesisVector {
    fn of_order(&self, n: usize) -> &[(Option<NGramId>, f64)] {
        &self.weights[self.starts[n]..self.starts[n + 1]]
    }
}

/// A CIDEr-D scorer over a fixed reference corpus.
#[derive(Debug, Clone)]
pub struct CiderD {
    sigma: f64,
    /// Every reference n-gram, numbered densely.
    ngram_ids: FxHashMap<NGram, NGramId>,
    /// Document frequency by n-gram id: the number of images whose references have it.
    document_frequency: Vec<u32>,
    /// By document frequency: the official idf `log(N) - log(max(1, df))` and its `pow(., 2)`.
    /// Index 0 (an n-gram no reference has) equals index 1, as `max(1, df)` makes it.
    idf_by_df: Vec<f64>,
    idf_squared_by_df: Vec<f64>,
    /// Per image, the tf-idf vectors of its references.
    references: Vec<Vec<ReferenceVector>>,
}

impl CiderD {
    /// Build from the references of each image, as token ids (`references[i][j]` is the
    /// j-th reference of image i). Every image needs at least one reference.
    pub fn new(references: &[Vec<Vec<u32>>], sigma: f64) -> Self {
        let counts: Vec<Vec<NGramCounts>> = references
            .par_iter()
            .map(|refs| refs.iter().map(|r| NGramCounts::new(r, MAX_N)).collect())
            .collect();
        Self::from_counts(&counts, sigma)
    }

    /// Build from the n-gram counts of each image's references.
    pub fn from_counts(counts: &[Vec<NGramCounts>], sigma: f64) -> Self {
        // Number the n-grams and count, per n-gram, the images whose references have it.
        let mut ngram_ids: FxHashMap<NGram, NGramId> = FxHashMap::default();
        let mut document_frequency: Vec<u32> = Vec::new();
        let mut last_image: Vec<u32> = Vec::new();
        let ids: Vec<Vec<Vec<NGramId>>> = counts
            .iter()
            .enumerate()
            .map(|(image, refs)| {
                let image = image as u32;
                refs.iter()
                    .map(|c| {
                        c.by_first_occurrence
                            .iter()
                            .map(|&(g, _)| {
                                let next = ngram_ids.len() as NGramId;
                                let id = *ngram_ids.entry(g).or_insert(next);
                                if id == next {
                                    document_frequency.push(1);
                                    last_image.push(image);
                                } else if last_image[id as usize] != image {
                                    document_frequency[id as usize] += 1;
                                    last_image[id as usize] = image;
                                }
                                id
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        // `ref_len = np.log(float(len(crefs)))`; idf = ref_len - np.log(max(1.0, df)).
        let log_images = (counts.len() as f64).ln();
        let idf_by_df: Vec<f64> =
            (0..=counts.len()).map(|df| log_images - (df.max(1) as f64).ln()).collect();
        let idf_squared_by_df = idf_by_df.iter().map(|&w| c_pow(w, 2.0)).collect();
        let mut scorer = CiderD {
            sigma,
            ngram_ids,
            document_frequency,
            idf_by_df,
            idf_squared_by_df,
            references: Vec::new(),
        };
        scorer.references = counts
            .par_iter()
            .zip(ids.par_iter())
            .map(|(refs, ids)| {
                refs.iter().zip(ids).map(|(c, i)| scorer.reference_vector(c, i)).collect()
            })
            .collect();
        scorer
    }

    pub fn num_images(&self) -> usize {
        self.references.len()
    }

    /// CIDEr-D of one hypothesis (token ids) against the references of image `image`.
    pub fn score(&self, image: usize, hypothesis: &[u32]) -> f64 {
        self.score_counts(image, &NGramCounts::new(hypothesis, MAX_N))
    }

    /// CIDEr-D of one hypothesis, given its n-gram counts, against image `image`.
    pub fn score_counts(&self, image: usize, hypothesis: &NGramCounts) -> f64 {
        let refs = &self.references[image];
        assert!(!refs.is_empty(), "CIDEr-D needs at least one reference for image {image}");
        let hyp = self.hypothesis_vector(hypothesis);
        let mut total = [0.0f64; MAX_N];
        for r in refs {
            let sim = self.similarity(&hyp, r);
            for n in 0..MAX_N {
                total[n] += sim[n];
            }
        }
        let mut mean = numpy_mean(&total);
        mean /= refs.len() as f64;
        mean * 10.0
    }

    /// Scores of many (image, hypothesis) pairs, in parallel.
    pub fn score_many(&self, images: &[usize], hypotheses: &[Vec<u32>]) -> Vec<f64> {
        assert_eq!(images.len(), hypotheses.len());
        images.par_iter().zip(hypotheses.par_iter()).map(|(&i, h)| self.score(i, h)).collect()
    }

    /// Weight `tf * idf` of an n-gram with document frequency `df`, and its `pow(., 2)`.
    fn weight_and_square(&self, tf: u32, df: usize) -> (f64, f64) {
        if tf == 1 {
            (self.idf_by_df[df], self.idf_squared_by_df[df])
        } else {
            let w = tf as f64 * self.idf_by_df[df];
            (w, c_pow(w, 2.0)) // `pow(vec, 2)` in the official code
        }
    }

    fn reference_vector(&self, counts: &NGramCounts, ids: &[NGramId]) -> ReferenceVector {
        let mut weights = Vec::with_capacity(ids.len());
        let mut norms = [0.0f64; MAX_N];
        let mut length = 0i64;
        for (&(ngram, tf), &id) in counts.by_first_occurrence.iter().zip(ids) {
            let df = self.document_frequency[id as usize] as usize;
            let (weight, square) = self.weight_and_square(tf, df);
            let n = order(ngram) - 1;
            norms[n] += square;
            if n == 1 {
                length += tf as i64;
            }
            weights.push((id, weight));
        }
        for norm in &mut norms {
            *norm = norm.sqrt();
        }
        weights.sort_unstable_by_key(|&(i, _)| i);
        ReferenceVector { weights, norms, length }
    }

    fn hypothesis_vector(&self, counts: &NGramCounts) -> HypothesisVector {
        let mut weights = Vec::with_capacity(counts.by_first_occurrence.len());
        let mut norms = [0.0f64; MAX_N];
        let mut length = 0i64;
        for &(ngram, tf) in &counts.by_first_occurrence {
            let id = self.ngram_ids.get(&ngram).copied();
            let df = id.map_or(0, |i| self.document_frequency[i as usize] as usize);
            let (weight, square) = self.weight_and_square(tf, df);
            let n = order(ngram) - 1;
            norms[n] += square;
            if n == 1 {
                length += tf as i64;
            }
            weights.push((id, weight));
        }
        for norm in &mut norms {
            *norm = norm.sqrt();
        }
        HypothesisVector { weights, starts: counts.starts, norms, length }
    }

    fn similarity(&self, hyp: &HypothesisVector, reference: &ReferenceVector) -> [f64; MAX_N] {
        let delta = (hyp.length - reference.length) as f64;
        let exponent = -c_pow(delta, 2.0) / (2.0 * c_pow(self.sigma, 2.0));
        let penalty = c_pow(std::f64::consts::E, exponent); // `np.e ** x`, not exp(x)
        let mut val = [0.0f64; MAX_N];
        for (n, v) in val.iter_mut().enumerate() {
            for &(id, h) in hyp.of_order(n) {
                // An n-gram no reference has weighs 0 in every reference: adds +0.
                let Some(id) = id else { continue };
                let r = reference.weight(id);
                // Python's min(h, r): the first argument unless the second is smaller.
                *v += if r < h { r } else { h } * r;
            }
            if hyp.norms[n] != 0.0 && reference.norms[n] != 0.0 {
                *v /= hyp.norms[n] * reference.norms[n];
            }
            *v *= penalty;
        }
        val
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::corpus::Vocab;

    fn corpus(vocab: &mut Vocab, images: &[&[&str]]) -> Vec<Vec<Vec<u32>>> {
        images.iter().map(|refs| refs.iter().map(|r| vocab.intern_caption(r)).collect()).collect()
    }

    #[test]
    fn single_image_scores_zero_like_the_official_tool() {
        let mut v = Vocab::new();
        let refs = corpus(&mut v, &[&["a dog runs", "a dog is running"]]);
        let scorer = CiderD::new(&refs, SIGMA);
        assert_eq!(scorer.score(0, &v.lookup_caption("a dog runs")), 0.0);
    }

    #[test]
    fn unigram_only_case_matches_hand_computation() {
        // Two images, one reference each, one-word sentences: only unigrams exist, no
        // bigrams, so the length penalty is 1. "cat" appears in one image: idf = ln 2.
        let mut v = Vocab::new();
        let refs = corpus(&mut v, &[&["cat"], &["dog"]]);
        let scorer = CiderD::new(&refs, SIGMA);
        // Identical one-word hypothesis: unigram cosine = 1, other orders 0 -> mean 1/4, x10.
        assert!((scorer.score(0, &v.lookup_caption("cat")) - 2.5).abs() < 1e-15);
        assert_eq!(scorer.score(0, &v.lookup_caption("dog")), 0.0);
    }

    #[test]
    fn exact_match_beats_partial_and_length_is_penalised() {
        let mut v = Vocab::new();
        let refs = corpus(
            &mut v,
            &[&["a man rides a horse"], &["two cats sleep on a bed"], &["a plate of food"]],
        );
        let scorer = CiderD::new(&refs, SIGMA);
        let exact = scorer.score(0, &v.lookup_caption("a man rides a horse"));
        let partial = scorer.score(0, &v.lookup_caption("a man rides"));
        let padded =
            scorer.score(0, &v.lookup_caption("a man rides a horse a man rides a horse"));
        assert!(exact > partial && partial > 0.0);
        assert!(exact > padded);
    }
}
