//! CIDEr-D (Vedantam et al. 2015) as pycocoevalcap computes it, reported there as "CIDEr".
//!
//! A [`CiderD`] is built once from a reference corpus: document frequencies and the
//! tf-idf vectors of every reference are computed up front, so scoring a hypothesis only
//! touches its own n-grams. `evaluate` builds one from the references of the scored
//! images (what the official tool does); reward computation builds one from the training
//! references and scores many batches against it.
//!
//! The document frequencies can also be given ([`DocumentFrequencies`]), as self-critical
//! training code does with a table precomputed on the training references: then the idf
//! is `log(number of documents of the table) - log(max(1, df))` with the table's df, and
//! an n-gram the table lacks has df 0, as a lookup in the official `defaultdict` gives.
//!
//! Floating-point order follows `cider_scorer.py`: n-gram dictionaries iterate in
//! first-occurrence order (unigrams, then bigrams, ...), squares go through `pow`, the
//! length penalty is `e ** x`, and the four n-gram scores are averaged with `numpy.mean`.

use crate::corpus::{order, NGram, NGramCounts, MAX_N};
use crate::numeric::{c_pow, numpy_mean};
use rayon::prelude::*;
use rustc_hash::FxHashMap;
use std::sync::Arc;

/// The official sigma of the Gaussian length penalty.
pub const SIGMA: f64 = 6.0;

/// Id of an n-gram that occurs in the reference corpus: its order in the top two bits,
/// a dense number within that order below.
type NGramId = u32;

const ORDER_SHIFT: u32 = 30;
const LOCAL_MASK: u32 = (1 << ORDER_SHIFT) - 1;

/// Document frequencies up to this one have their idf computed once, up front; larger
/// ones (only a given table can hold them) are computed when met.
const IDF_CACHE_LIMIT: usize = 1 << 20;

/// The reference n-grams of one order, numbered densely, with their document frequencies.
#[derive(Debug, Clone, Default)]
struct OrderTable {
    /// The n-gram's number within its order (not yet an [`NGramId`]).
    ids: FxHashMap<NGram, u32>,
    /// By local number: how many images have the n-gram in one of their references.
    document_frequency: Vec<u32>,
}

impl OrderTable {
    /// Number the n-grams of order `n` (0-based) of every reference, counting images.
    /// Returns the table and the ids of those n-grams in traversal order (image by image,
    /// reference by reference, first occurrence within each).
    fn build(counts: &[Vec<NGramCounts>], n: usize) -> (Self, Vec<NGramId>) {
        let occurrences: usize = counts
            .iter()
            .flatten()
            .map(|c| c.of_order(n + 1).len())
            .sum();
        // Sized up front: rehashing a table of millions of n-grams is slow.
        let mut table = OrderTable {
            ids: FxHashMap::with_capacity_and_hasher(occurrences / 2, Default::default()),
            document_frequency: Vec::with_capacity(occurrences / 2),
        };
        let mut last_image: Vec<u32> = Vec::with_capacity(occurrences / 2);
        let mut flat = Vec::with_capacity(occurrences);
        for (image, refs) in counts.iter().enumerate() {
            let image = image as u32;
            for c in refs {
                for &(g, _) in c.of_order(n + 1) {
                    let next = table.ids.len() as u32;
                    let local = *table.ids.entry(g).or_insert(next);
                    if local == next {
                        table.document_frequency.push(1);
                        last_image.push(image);
                    } else if last_image[local as usize] != image {
                        table.document_frequency[local as usize] += 1;
                        last_image[local as usize] = image;
                    }
                    flat.push(((n as u32) << ORDER_SHIFT) | local);
                }
            }
        }
        (table, flat)
    }

    /// Number the n-grams of order `n` (0-based) of every reference against this table:
    /// those it lacks are numbered after its own, in `unknown`. Returns `unknown` and the
    /// ids in traversal order, as [`OrderTable::build`] does.
    fn number_references(
        &self,
        counts: &[Vec<NGramCounts>],
        n: usize,
    ) -> (FxHashMap<NGram, u32>, Vec<NGramId>) {
        let known = self.document_frequency.len() as u32;
        let mut unknown: FxHashMap<NGram, u32> = FxHashMap::default();
        let mut flat = Vec::new();
        for c in counts.iter().flatten() {
            for &(g, _) in c.of_order(n + 1) {
                let local = match self.ids.get(&g) {
                    Some(&local) => local,
                    None => {
                        let next = known + unknown.len() as u32;
                        *unknown.entry(g).or_insert(next)
                    }
                };
                flat.push(((n as u32) << ORDER_SHIFT) | local);
            }
        }
        (unknown, flat)
    }

    /// The n-grams with their document frequencies, in numbering order.
    fn entries(&self) -> Vec<(NGram, u32)> {
        let mut by_local: Vec<(u32, NGram)> = self.ids.iter().map(|(&g, &l)| (l, g)).collect();
        by_local.sort_unstable_by_key(|&(l, _)| l);
        by_local
            .into_iter()
            .map(|(l, g)| (g, self.document_frequency[l as usize]))
            .collect()
    }
}

/// What is wrong with a given document-frequency table.
#[derive(Debug, Clone, PartialEq)]
pub enum TableError {
    /// The number of documents is not a positive number.
    Documents(f64),
    /// Entry k is an empty n-gram.
    Empty(usize),
    /// Entry k repeats an n-gram listed before it.
    Repeated(usize),
}

impl std::fmt::Display for TableError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TableError::Documents(n) => {
                write!(
                    f,
                    "the number of documents must be a positive number, not {n}"
                )
            }
            TableError::Empty(k) => write!(f, "entry {k} is an empty n-gram"),
            TableError::Repeated(k) => write!(f, "entry {k} repeats an n-gram listed before it"),
        }
    }
}

/// Document frequencies of n-grams (orders 1 to 4): per n-gram, the number of documents
/// (images) that have it in one of their references, and the number of documents counted.
#[derive(Debug, Clone)]
pub struct DocumentFrequencies {
    tables: Vec<OrderTable>,
    num_documents: f64,
}

impl DocumentFrequencies {
    /// A given table: `entries` are (n-gram, document frequency) pairs, each n-gram once;
    /// `num_documents` is how many documents they were counted over (`ref_len` of the
    /// self-critical pickle, before its log is taken).
    pub fn from_entries(entries: &[(NGram, u32)], num_documents: f64) -> Result<Self, TableError> {
        if !(num_documents.is_finite() && num_documents > 0.0) {
            return Err(TableError::Documents(num_documents));
        }
        let mut tables = vec![OrderTable::default(); MAX_N];
        for (k, &(g, df)) in entries.iter().enumerate() {
            let n = order(g);
            if n == 0 {
                return Err(TableError::Empty(k));
            }
            let table = &mut tables[n - 1];
            let next = table.ids.len() as u32;
            if table.ids.insert(g, next).is_some() {
                return Err(TableError::Repeated(k));
            }
            table.document_frequency.push(df);
        }
        Ok(DocumentFrequencies {
            tables,
            num_documents,
        })
    }

    /// Number of documents the frequencies were counted over.
    pub fn num_documents(&self) -> f64 {
        self.num_documents
    }

    /// Number of n-grams in the table.
    pub fn len(&self) -> usize {
        self.tables.iter().map(|t| t.document_frequency.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every n-gram with its document frequency: unigrams first, then bigrams, ...; within
    /// an order in the order they were first met.
    pub fn entries(&self) -> Vec<(NGram, u32)> {
        self.tables.iter().flat_map(OrderTable::entries).collect()
    }
}

/// A reference's tf-idf vector: weights sorted by n-gram id for lookups, and the per-order
/// norms and bigram count the similarity needs.
#[derive(Debug, Clone)]
struct ReferenceVector {
    weights: Vec<(NGramId, f64)>,
    norms: [f64; MAX_N],
    /// Number of bigrams: what the official length penalty compares.
    length: i64,
}

/// A hypothesis' tf-idf vector in first-occurrence order (as the official dicts iterate);
/// `None` marks an n-gram no reference has.
struct HypothesisVector {
    weights: Vec<(Option<NGramId>, f64)>,
    starts: [usize; MAX_N + 1],
    /// The known n-grams as (id, position in `weights`), sorted by id: merged against a
    /// reference's sorted weights instead of searching them one by one.
    known: Vec<(NGramId, u32)>,
    norms: [f64; MAX_N],
    length: i64,
}

/// A CIDEr-D scorer over a fixed reference corpus.
#[derive(Debug, Clone)]
pub struct CiderD {
    sigma: f64,
    /// Per order, the n-grams with a document frequency (the corpus' own, or a given table).
    frequencies: Arc<DocumentFrequencies>,
    /// Per order, the reference n-grams a given table lacks (df 0), numbered after its
    /// own; empty when the frequencies are the corpus' own.
    unknown: Vec<FxHashMap<NGram, u32>>,
    /// `log(N)`, N the number of documents: `ref_len` of the official code.
    log_documents: f64,
    /// By document frequency: the official idf `log(N) - log(max(1, df))` and its `pow(., 2)`.
    /// Index 0 (an n-gram no reference has) equals index 1, as `max(1, df)` makes it.
    idf_by_df: Vec<f64>,
    idf_squared_by_df: Vec<f64>,
    /// The length penalty by |length difference|, for the common small differences.
    penalty_by_delta: Vec<f64>,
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
        // The orders are independent: number them in parallel.
        let (tables, flat_ids): (Vec<OrderTable>, Vec<Vec<NGramId>>) = (0..MAX_N)
            .into_par_iter()
            .map(|n| OrderTable::build(counts, n))
            .unzip();
        // `ref_len = np.log(float(len(crefs)))`.
        let frequencies = DocumentFrequencies {
            tables,
            num_documents: counts.len() as f64,
        };
        let unknown = vec![FxHashMap::default(); MAX_N];
        Self::assemble(counts, Arc::new(frequencies), unknown, flat_ids, sigma)
    }

    /// Build from the references of each image (token ids, as for [`CiderD::new`]) with
    /// given document frequencies instead of the corpus' own.
    pub fn with_frequencies(
        references: &[Vec<Vec<u32>>],
        frequencies: Arc<DocumentFrequencies>,
        sigma: f64,
    ) -> Self {
        let counts: Vec<Vec<NGramCounts>> = references
            .par_iter()
            .map(|refs| refs.iter().map(|r| NGramCounts::new(r, MAX_N)).collect())
            .collect();
        Self::from_counts_with_frequencies(&counts, frequencies, sigma)
    }

    /// Build from the n-gram counts of each image's references with given frequencies.
    pub fn from_counts_with_frequencies(
        counts: &[Vec<NGramCounts>],
        frequencies: Arc<DocumentFrequencies>,
        sigma: f64,
    ) -> Self {
        let (unknown, flat_ids): (Vec<FxHashMap<NGram, u32>>, Vec<Vec<NGramId>>) = (0..MAX_N)
            .into_par_iter()
            .map(|n| frequencies.tables[n].number_references(counts, n))
            .unzip();
        Self::assemble(counts, frequencies, unknown, flat_ids, sigma)
    }

    /// The reference vectors, once every reference n-gram has its id (`flat_ids`, per
    /// order in traversal order).
    fn assemble(
        counts: &[Vec<NGramCounts>],
        frequencies: Arc<DocumentFrequencies>,
        unknown: Vec<FxHashMap<NGram, u32>>,
        flat_ids: Vec<Vec<NGramId>>,
        sigma: f64,
    ) -> Self {
        // Where each reference's ids start in each order's traversal.
        let mut offsets: Vec<[usize; MAX_N]> = Vec::with_capacity(counts.len() * 5);
        let mut at = [0usize; MAX_N];
        for c in counts.iter().flatten() {
            offsets.push(at);
            for (n, a) in at.iter_mut().enumerate() {
                *a += c.of_order(n + 1).len();
            }
        }
        // idf = ref_len - np.log(max(1.0, df)), ref_len = log(number of documents).
        let log_documents = frequencies.num_documents.ln();
        let cached = (frequencies.num_documents as usize).min(IDF_CACHE_LIMIT);
        let idf_by_df: Vec<f64> = (0..=cached).map(|df| idf(log_documents, df)).collect();
        let idf_squared_by_df = idf_by_df.iter().map(|&w| c_pow(w, 2.0)).collect();
        let penalty_by_delta = (0..64).map(|d| length_penalty(sigma, d)).collect();
        let mut scorer = CiderD {
            sigma,
            frequencies,
            unknown,
            log_documents,
            idf_by_df,
            idf_squared_by_df,
            penalty_by_delta,
            references: Vec::new(),
        };
        let first_ref: Vec<usize> = counts
            .iter()
            .scan(0, |k, refs| {
                let first = *k;
                *k += refs.len();
                Some(first)
            })
            .collect();
        scorer.references = counts
            .par_iter()
            .zip(first_ref.par_iter())
            .map(|(refs, &first)| {
                refs.iter()
                    .enumerate()
                    .map(|(j, c)| {
                        let start = offsets[first + j];
                        let ids: [&[NGramId]; MAX_N] = std::array::from_fn(|n| {
                            &flat_ids[n][start[n]..start[n] + c.of_order(n + 1).len()]
                        });
                        scorer.reference_vector(c, ids)
                    })
                    .collect()
            })
            .collect();
        scorer
    }

    /// Document frequency of an n-gram id: 0 for a reference n-gram a given table lacks.
    fn document_frequency(&self, id: NGramId) -> usize {
        let table = &self.frequencies.tables[(id >> ORDER_SHIFT) as usize];
        table
            .document_frequency
            .get((id & LOCAL_MASK) as usize)
            .map_or(0, |&df| df as usize)
    }

    /// Id of an n-gram of order `n` (0-based), if the frequencies or the references have it.
    fn lookup(&self, ngram: &NGram, n: usize) -> Option<NGramId> {
        let local = self.frequencies.tables[n]
            .ids
            .get(ngram)
            .or_else(|| self.unknown[n].get(ngram))?;
        Some(((n as u32) << ORDER_SHIFT) | *local)
    }

    /// The document frequencies the scorer uses (shared, not copied).
    pub fn frequencies(&self) -> &Arc<DocumentFrequencies> {
        &self.frequencies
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
        assert!(
            !refs.is_empty(),
            "CIDEr-D needs at least one reference for image {image}"
        );
        let hyp = self.hypothesis_vector(hypothesis);
        let mut matched = vec![0.0f64; hyp.weights.len()];
        let mut total = [0.0f64; MAX_N];
        for r in refs {
            let sim = self.similarity(&hyp, r, &mut matched);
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
        images
            .par_iter()
            .zip(hypotheses.par_iter())
            .map(|(&i, h)| self.score(i, h))
            .collect()
    }

    /// Weight `tf * idf` of an n-gram with document frequency `df`, and its `pow(., 2)`.
    fn weight_and_square(&self, tf: u32, df: usize) -> (f64, f64) {
        let (idf_of_df, idf_squared) = match self.idf_by_df.get(df) {
            Some(&w) => (w, self.idf_squared_by_df[df]),
            None => {
                let w = idf(self.log_documents, df);
                (w, c_pow(w, 2.0))
            }
        };
        if tf == 1 {
            (idf_of_df, idf_squared)
        } else {
            let w = tf as f64 * idf_of_df;
            (w, c_pow(w, 2.0)) // `pow(vec, 2)` in the official code
        }
    }

    fn reference_vector(&self, counts: &NGramCounts, ids: [&[NGramId]; MAX_N]) -> ReferenceVector {
        let mut weights = Vec::with_capacity(counts.by_first_occurrence.len());
        let mut norms = [0.0f64; MAX_N];
        let mut length = 0i64;
        for n in 0..MAX_N {
            for (&(_, tf), &id) in counts.of_order(n + 1).iter().zip(ids[n]) {
                let (weight, square) = self.weight_and_square(tf, self.document_frequency(id));
                norms[n] += square;
                if n == 1 {
                    length += tf as i64;
                }
                weights.push((id, weight));
            }
        }
        for norm in &mut norms {
            *norm = norm.sqrt();
        }
        weights.sort_unstable_by_key(|&(i, _)| i);
        ReferenceVector {
            weights,
            norms,
            length,
        }
    }

    fn hypothesis_vector(&self, counts: &NGramCounts) -> HypothesisVector {
        let mut weights = Vec::with_capacity(counts.by_first_occurrence.len());
        let mut norms = [0.0f64; MAX_N];
        let mut length = 0i64;
        for &(ngram, tf) in &counts.by_first_occurrence {
            let n = order(ngram) - 1;
            let id = self.lookup(&ngram, n);
            let df = id.map_or(0, |i| self.document_frequency(i));
            let (weight, square) = self.weight_and_square(tf, df);
            norms[n] += square;
            if n == 1 {
                length += tf as i64;
            }
            weights.push((id, weight));
        }
        for norm in &mut norms {
            *norm = norm.sqrt();
        }
        let mut known: Vec<(NGramId, u32)> = weights
            .iter()
            .enumerate()
            .filter_map(|(pos, &(id, _))| id.map(|i| (i, pos as u32)))
            .collect();
        known.sort_unstable();
        HypothesisVector {
            weights,
            starts: counts.starts,
            known,
            norms,
            length,
        }
    }

    /// The official `sim`: per order, the clipped dot product over the norms, times the
    /// length penalty. `matched` is scratch space, one slot per hypothesis n-gram.
    fn similarity(
        &self,
        hyp: &HypothesisVector,
        reference: &ReferenceVector,
        matched: &mut [f64],
    ) -> [f64; MAX_N] {
        // Each hypothesis n-gram's weight in the reference (0 where it has none).
        matched.fill(0.0);
        let (a, b) = (&hyp.known, &reference.weights);
        let (mut i, mut j) = (0, 0);
        while i < a.len() && j < b.len() {
            match a[i].0.cmp(&b[j].0) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    matched[a[i].1 as usize] = b[j].1;
                    i += 1;
                    j += 1;
                }
            }
        }
        let delta = hyp.length.abs_diff(reference.length) as usize;
        let penalty = match self.penalty_by_delta.get(delta) {
            Some(&p) => p,
            None => length_penalty(self.sigma, delta),
        };
        let mut val = [0.0f64; MAX_N];
        for (n, v) in val.iter_mut().enumerate() {
            // In first-occurrence order, as the official loop over the hypothesis dict.
            let block = hyp.starts[n]..hyp.starts[n + 1];
            for (&r, &(_, h)) in matched[block.clone()].iter().zip(&hyp.weights[block]) {
                if r == 0.0 {
                    continue; // min(h, 0) * 0 adds +0 to a non-negative sum: nothing
                }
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

/// The official idf `ref_len - np.log(max(1.0, df))`, `ref_len` = `log_documents`.
fn idf(log_documents: f64, df: usize) -> f64 {
    log_documents - (df.max(1) as f64).ln()
}

/// `np.e ** (-(delta**2) / (2 * sigma**2))`: pow, not exp (they differ in the last bit).
/// Depends on |delta| only, as the square is exact.
fn length_penalty(sigma: f64, delta: usize) -> f64 {
    let exponent = -c_pow(delta as f64, 2.0) / (2.0 * c_pow(sigma, 2.0));
    c_pow(std::f64::consts::E, exponent)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::corpus::{pack, Vocab};

    fn corpus(vocab: &mut Vocab, images: &[&[&str]]) -> Vec<Vec<Vec<u32>>> {
        images
            .iter()
            .map(|refs| refs.iter().map(|r| vocab.intern_caption(r)).collect())
            .collect()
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
            &[
                &["a man rides a horse"],
                &["two cats sleep on a bed"],
                &["a plate of food"],
            ],
        );
        let scorer = CiderD::new(&refs, SIGMA);
        let exact = scorer.score(0, &v.lookup_caption("a man rides a horse"));
        let partial = scorer.score(0, &v.lookup_caption("a man rides"));
        let padded = scorer.score(
            0,
            &v.lookup_caption("a man rides a horse a man rides a horse"),
        );
        assert!(exact > partial && partial > 0.0);
        assert!(exact > padded);
    }

    fn three_images(v: &mut Vocab) -> Vec<Vec<Vec<u32>>> {
        corpus(
            v,
            &[
                &["a man rides a horse", "a man on a horse"],
                &["two cats sleep on a bed"],
                &["a plate of food", "food on a plate"],
            ],
        )
    }

    #[test]
    fn a_corpus_table_given_back_gives_the_same_scores_bit_for_bit() {
        let mut v = Vocab::new();
        let refs = three_images(&mut v);
        let own = CiderD::new(&refs, SIGMA);
        let table = own.frequencies();
        let again =
            DocumentFrequencies::from_entries(&table.entries(), table.num_documents()).unwrap();
        assert_eq!(again.len(), table.len());
        let given = CiderD::with_frequencies(&refs, Arc::new(again), SIGMA);
        for hyp in [
            "a man rides a horse",
            "a cat on a bed",
            "food",
            "a plate of horse food",
        ] {
            let ids = v.lookup_caption(hyp);
            for image in 0..refs.len() {
                assert_eq!(
                    own.score(image, &ids).to_bits(),
                    given.score(image, &ids).to_bits()
                );
            }
        }
    }

    #[test]
    fn a_table_from_a_larger_corpus_scores_a_subset_as_that_corpus_does() {
        let mut v = Vocab::new();
        let refs = three_images(&mut v);
        let whole = CiderD::new(&refs, SIGMA);
        // Only the first image's references, with the whole corpus' frequencies.
        let subset = CiderD::with_frequencies(&refs[..1], whole.frequencies().clone(), SIGMA);
        let ids = v.lookup_caption("a man on a horse");
        assert_eq!(
            whole.score(0, &ids).to_bits(),
            subset.score(0, &ids).to_bits()
        );
    }

    #[test]
    fn reference_ngrams_missing_from_a_table_have_document_frequency_zero() {
        // A table over 4 documents that knows only "cat": "dog" in the references gets
        // df 0, so idf = ln 4 - ln max(1, 0) = ln 4, the same as df 1.
        let mut v = Vocab::new();
        let cat = v.intern("cat");
        let table = DocumentFrequencies::from_entries(&[(pack(&[cat]), 2)], 4.0).unwrap();
        let refs = corpus(&mut v, &[&["dog"], &["cat"]]);
        let scorer = CiderD::with_frequencies(&refs, Arc::new(table), SIGMA);
        // Identical one-word hypotheses: unigram cosine 1, mean over 4 orders, x10.
        assert!((scorer.score(0, &v.lookup_caption("dog")) - 2.5).abs() < 1e-15);
        assert!((scorer.score(1, &v.lookup_caption("cat")) - 2.5).abs() < 1e-15);
        assert_eq!(scorer.score(0, &v.lookup_caption("cat")), 0.0);
    }

    #[test]
    fn bad_tables_are_refused() {
        let mut v = Vocab::new();
        let cat = pack(&[v.intern("cat")]);
        let error =
            |entries: &[(NGram, u32)], n| DocumentFrequencies::from_entries(entries, n).err();
        assert_eq!(
            error(&[(cat, 1), (cat, 2)], 3.0),
            Some(TableError::Repeated(1))
        );
        assert_eq!(error(&[(cat, 1)], 0.0), Some(TableError::Documents(0.0)));
        assert!(matches!(
            error(&[(cat, 1)], f64::NAN),
            Some(TableError::Documents(_))
        ));
        assert_eq!(
            error(&[(NGram::default(), 1)], 3.0),
            Some(TableError::Empty(0))
        );
    }

    #[test]
    fn document_frequencies_above_the_cache_are_computed_alike() {
        let mut v = Vocab::new();
        let cat = v.intern("cat");
        // df 7 over "3 documents" is out of the cache (0..=3): computed when met.
        let table = DocumentFrequencies::from_entries(&[(pack(&[cat]), 7)], 3.0).unwrap();
        let refs = corpus(&mut v, &[&["cat dog"], &["cat"]]);
        let scorer = CiderD::with_frequencies(&refs, Arc::new(table), SIGMA);
        let (w, w2) = scorer.weight_and_square(1, 7);
        assert_eq!(w.to_bits(), (3f64.ln() - 7f64.ln()).to_bits());
        assert_eq!(w2.to_bits(), c_pow(w, 2.0).to_bits());
    }
}
