//! `capeval._core`: thin PyO3 bindings over `capeval-core`.
//!
//! Inputs are converted to Rust strings while holding the GIL; all the work then runs
//! with the GIL released (`py.detach`), parallel over images on rayon's pool.

use capeval_core::bleu::BleuStats;
use capeval_core::bootstrap::{self, Interval, Statistics};
use capeval_core::cider::{CiderD, DocumentFrequencies, TableError, SIGMA};
use capeval_core::corpus::{pack, Vocab, MAX_N};
use capeval_core::evaluate::{self as core, BleuResult, Metric, MetricResult, Metrics};
use capeval_core::numeric;
use capeval_core::meteor::normalise::Normaliser;
use capeval_core::meteor::score::Stats;
use capeval_core::meteor::stem::EnglishStemmer;
use capeval_core::meteor::{self, Meteor, Modules, ResourceTexts};
use capeval_core::ptb;
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rustc_hash::FxHashMap;
use std::path::PathBuf;
use std::sync::Arc;

// The core allocates many small vectors per caption from several threads at once.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Tokens of each caption as the official PTB tokenizer wrapper returns them, joined by
/// spaces, for the captions as one batch (the official lexer looks across captions).
#[pyfunction]
fn tokenize(py: Python<'_>, captions: Vec<String>) -> Vec<String> {
    py.detach(|| ptb::tokenize_batch(&captions))
}

/// METEOR's English stems of `words` (the stem matcher's stemmer).
#[pyfunction]
fn meteor_stem(py: Python<'_>, words: Vec<String>) -> Vec<String> {
    py.detach(|| {
        let stemmer = EnglishStemmer::new();
        words.iter().map(|w| stemmer.stem(w)).collect()
    })
}

/// METEOR's `-norm` normalisation (English, punctuation kept) of each line, with the
/// non-breaking prefixes of `prefixes` (the text of the jar's english.prefixes).
#[pyfunction]
fn meteor_normalise(py: Python<'_>, lines: Vec<String>, prefixes: &str) -> Vec<String> {
    let normaliser = Normaliser::english(prefixes);
    py.detach(|| lines.par_iter().map(|l| normaliser.normalise(l)).collect())
}

/// Compile METEOR's resources (the jar's texts and the paraphrase table at
/// `paraphrases`, gzip-compressed) into a cache file at `out`.
#[pyfunction]
#[pyo3(signature = (prefixes, function_words, synsets, exceptions, paraphrases, out))]
fn meteor_build_cache(py: Python<'_>, prefixes: &str, function_words: &str, synsets: &str,
                      exceptions: &str, paraphrases: PathBuf, out: PathBuf) -> PyResult<()> {
    let texts = ResourceTexts { prefixes, function_words, synsets, exceptions };
    py.detach(|| {
        let file = std::fs::File::open(&paraphrases)
            .map_err(|e| format!("{}: {e}", paraphrases.display()))?;
        let bytes = meteor::build(&texts, file)?;
        std::fs::write(&out, bytes).map_err(|e| format!("{}: {e}", out.display()))
    }).map_err(PyValueError::new_err)
}

/// METEOR with its resources memory-mapped from a cache file.
#[pyclass(frozen, module = "capeval._core")]
struct MeteorScorer {
    meteor: Meteor,
}

#[pymethods]
impl MeteorScorer {
    #[new]
    fn new(py: Python<'_>, cache: PathBuf) -> PyResult<Self> {
        let meteor = py.detach(|| Meteor::open(&cache)).map_err(PyValueError::new_err)?;
        Ok(MeteorScorer { meteor })
    }

    /// Number of phrase pairs in the paraphrase table.
    #[getter]
    fn paraphrase_pairs(&self) -> usize {
        self.meteor.paraphrase_pairs()
    }

    /// Each line as the aligner sees it (normalised, lower-cased).
    fn prepare(&self, py: Python<'_>, lines: Vec<String>) -> Vec<String> {
        py.detach(|| lines.par_iter().map(|l| self.meteor.prepare(l)).collect())
    }

    /// METEOR statistics (the jar's 23 numbers) of each hypothesis against its best
    /// reference; `synonym` / `paraphrase` switch those matchers off for tests.
    #[pyo3(signature = (hypotheses, references, synonym=true, paraphrase=true))]
    fn segment_stats(&self, py: Python<'_>, hypotheses: Vec<String>,
                     references: Vec<Vec<String>>, synonym: bool,
                     paraphrase: bool) -> PyResult<Vec<Vec<f64>>> {
        check_pairs(&references, &hypotheses)?;
        let modules = Modules { synonym, paraphrase };
        Ok(py.detach(|| {
            self.meteor.segments(&hypotheses, &references, modules)
                .iter().map(Stats::to_vec).collect()
        }))
    }
}

/// The METEOR score of one segment's statistics (23 numbers).
#[pyfunction]
fn meteor_score(stats: Vec<f64>) -> PyResult<f64> {
    Stats::from_slice(&stats).map(|s| s.score())
        .ok_or_else(|| PyValueError::new_err("METEOR statistics are 23 numbers"))
}

/// The corpus METEOR of segments' statistics (summed as the jar sums them).
#[pyfunction]
fn meteor_corpus_score(stats: Vec<Vec<f64>>) -> PyResult<f64> {
    let mut total = Stats::default();
    for s in &stats {
        total.add(&Stats::from_slice(s)
            .ok_or_else(|| PyValueError::new_err("METEOR statistics are 23 numbers"))?);
    }
    Ok(total.score())
}

fn stats_dict<'py>(py: Python<'py>, s: &BleuStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("testlen", s.testlen)?;
    d.set_item("reflen", s.reflen)?;
    d.set_item("guess", s.guess.to_vec())?;
    d.set_item("correct", s.correct.to_vec())?;
    Ok(d)
}

/// One list of references, not empty, per hypothesis.
fn check_pairs(references: &[Vec<String>], hypotheses: &[String]) -> PyResult<()> {
    if references.len() != hypotheses.len() {
        return Err(PyValueError::new_err(format!(
            "{} reference lists but {} hypotheses: need one hypothesis per image",
            references.len(),
            hypotheses.len()
        )));
    }
    if let Some(i) = references.iter().position(Vec::is_empty) {
        return Err(PyValueError::new_err(format!(
            "image at position {i} has no references"
        )));
    }
    Ok(())
}

/// Score `hypotheses[i]` against `references[i]`; returns a dict keyed by metric.
/// `meteor`: the scorer the "meteor" metric runs with.
#[pyfunction]
#[pyo3(signature = (references, hypotheses, metrics, tokenize=true, meteor=None))]
fn evaluate<'py>(
    py: Python<'py>,
    references: Vec<Vec<String>>,
    hypotheses: Vec<String>,
    metrics: Vec<String>,
    tokenize: bool,
    meteor: Option<&MeteorScorer>,
) -> PyResult<Bound<'py, PyDict>> {
    check_pairs(&references, &hypotheses)?;
    let chosen = metrics
        .iter()
        .map(|name| Metric::from_name(name).ok_or_else(|| unknown_metric(name)))
        .collect::<PyResult<Vec<Metric>>>()?;
    let wanted = Metrics::new(&chosen, meteor.map(|s| &s.meteor)).map_err(|_| {
        PyValueError::new_err("the meteor metric needs a MeteorScorer (meteor=...)")
    })?;
    let result = py.detach(|| core::evaluate(&references, &hypotheses, wanted, tokenize));

    let out = PyDict::new(py);
    for (metric, scores) in &result.results {
        let d = match scores {
            MetricResult::Bleu(b) => bleu_dict(py, b)?,
            MetricResult::Meteor(m) => {
                let d = single_dict(py, m.corpus, &m.per_image)?;
                // The jar's 23 statistics of each image, flat (what resampling sums).
                let flat: Vec<f64> = m.per_image_stats.iter().flat_map(Stats::to_vec).collect();
                d.set_item("per_image_stats", flat)?;
                d
            }
            MetricResult::Mean(s) => single_dict(py, s.corpus, &s.per_image)?,
        };
        out.set_item(metric.name(), d)?;
    }
    Ok(out)
}

fn unknown_metric(name: &str) -> PyErr {
    let names: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
    PyValueError::new_err(format!(
        "unknown metric {name:?}; the core computes {}", names.join(", ")))
}

/// A metric with one value per image: `{"corpus": float, "per_image": [float]}`.
fn single_dict<'py>(py: Python<'py>, corpus: f64, per_image: &[f64])
                    -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("corpus", corpus)?;
    d.set_item("per_image", per_image)?;
    Ok(d)
}

/// BLEU-1..4 with its statistics: corpus totals, and per image as columns.
fn bleu_dict<'py>(py: Python<'py>, b: &BleuResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("corpus", &b.corpus)?;
    d.set_item("totals", stats_dict(py, &b.totals)?)?;
    // Per-image values as columns (one list per n-gram order): cheap to hand over.
    let column = |n: usize| b.per_image.iter().map(|s| s[n]).collect::<Vec<f64>>();
    d.set_item("per_image", (0..4).map(column).collect::<Vec<_>>())?;
    let stats = PyDict::new(py);
    let ps = &b.per_image_stats;
    stats.set_item("testlen", ps.iter().map(|s| s.testlen).collect::<Vec<_>>())?;
    stats.set_item("reflen", ps.iter().map(|s| s.reflen).collect::<Vec<_>>())?;
    let by_order = |f: fn(&BleuStats) -> [u64; 4]| {
        (0..4)
            .map(|n| ps.iter().map(|s| f(s)[n]).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    stats.set_item("guess", by_order(|s| s.guess))?;
    stats.set_item("correct", by_order(|s| s.correct))?;
    d.set_item("per_image_stats", stats)?;
    Ok(d)
}

/// `capeval._core.METRICS`: what `Metric::info` says of each metric, in report order, as
/// `(name, keys, display_names, scorer)` tuples.
fn metric_table(py: Python<'_>) -> PyResult<Bound<'_, PyTuple>> {
    let rows = Metric::ALL.iter().map(|m| {
        let info = m.info();
        let keys = PyTuple::new(py, info.keys)?;
        let display_names = PyTuple::new(py, info.display_names)?;
        (info.name, keys, display_names, info.scorer).into_pyobject(py)
    }).collect::<PyResult<Vec<_>>>()?;
    PyTuple::new(py, rows)
}

/// `numpy.mean` of `values` (pairwise summation), as the official corpus means are taken.
#[pyfunction]
fn numpy_mean(values: Vec<f64>) -> f64 {
    numeric::numpy_mean(&values)
}

/// Document frequencies of CIDEr-D n-grams over a number of documents (images): the table
/// self-critical training code precomputes on its training references.
#[pyclass(frozen, module = "capeval._core")]
struct CiderDocumentFrequencies {
    /// The tokens of the n-grams (a corpus using the table interns into a copy of it).
    vocab: Vocab,
    frequencies: Arc<DocumentFrequencies>,
}

/// An n-gram as Python writes its tuple key: `('a', 'man')`, `('a',)`.
fn python_tuple(ngram: &[String]) -> String {
    let items: Vec<String> = ngram.iter().map(|t| format!("'{t}'")).collect();
    let comma = if items.len() == 1 { "," } else { "" };
    format!("({}{comma})", items.join(", "))
}

/// A document frequency as a count: a non-negative whole number (the pickles store floats).
fn as_count(df: f64, ngram: &[String]) -> PyResult<u32> {
    if df.is_finite() && df >= 0.0 && df.fract() == 0.0 && df <= u32::MAX as f64 {
        Ok(df as u32)
    } else {
        Err(PyValueError::new_err(format!(
            "the document frequency of {} is {df}, not a whole number of documents",
            python_tuple(ngram)
        )))
    }
}

#[pymethods]
impl CiderDocumentFrequencies {
    /// `ngrams[k]` (1 to 4 tokens) is in `counts[k]` of the `num_documents` documents.
    #[new]
    fn new(py: Python<'_>, ngrams: Vec<Vec<String>>, counts: Vec<f64>,
           num_documents: f64) -> PyResult<Self> {
        if ngrams.len() != counts.len() {
            return Err(PyValueError::new_err(format!(
                "{} n-grams but {} document frequencies", ngrams.len(), counts.len())));
        }
        let mut vocab = Vocab::new();
        let mut entries = Vec::with_capacity(ngrams.len());
        for (ngram, &df) in ngrams.iter().zip(&counts) {
            if ngram.is_empty() || ngram.len() > MAX_N {
                return Err(PyValueError::new_err(format!(
                    "the n-gram {} has {} tokens: CIDEr-D counts n-grams of 1 to {MAX_N}",
                    python_tuple(ngram), ngram.len())));
            }
            let ids: Vec<u32> = ngram.iter().map(|t| vocab.intern(t)).collect();
            entries.push((pack(&ids), as_count(df, ngram)?));
        }
        let frequencies = py
            .detach(|| DocumentFrequencies::from_entries(&entries, num_documents))
            .map_err(|e| PyValueError::new_err(match e {
                TableError::Repeated(k) => format!(
                    "the n-gram {} is listed twice (two keys spell the same tokens)",
                    python_tuple(&ngrams[k])),
                other => other.to_string(),
            }))?;
        Ok(CiderDocumentFrequencies { vocab, frequencies: Arc::new(frequencies) })
    }

    /// Number of documents the frequencies were counted over (`ref_len` of the pickle).
    #[getter]
    fn num_documents(&self) -> f64 {
        self.frequencies.num_documents()
    }

    /// Number of n-grams.
    fn __len__(&self) -> usize {
        self.frequencies.len()
    }

    /// The n-grams as tuples of tokens, and their document frequencies (floats, as the
    /// self-critical pickles hold them): unigrams first, then bigrams, trigrams, 4-grams.
    fn entries<'py>(&self, py: Python<'py>)
                    -> PyResult<(Vec<Bound<'py, PyTuple>>, Vec<f64>)> {
        let mut tokens: Vec<&str> = vec![""; self.vocab.len() + 1];
        for (token, id) in self.vocab.tokens() {
            tokens[id as usize] = token;
        }
        let entries = self.frequencies.entries();
        let mut ngrams = Vec::with_capacity(entries.len());
        for (g, _) in &entries {
            ngrams.push(PyTuple::new(py, g.ids().iter().map(|&id| tokens[id as usize]))?);
        }
        Ok((ngrams, entries.iter().map(|&(_, df)| df as f64).collect()))
    }
}

/// CIDEr-D against a fixed reference corpus: document frequencies and reference vectors
/// are computed once, then batches of hypotheses are scored fast.
#[pyclass(frozen, module = "capeval._core")]
struct CiderDCorpus {
    vocab: Vocab,
    index: FxHashMap<i64, usize>,
    scorer: CiderD,
    tokenize: bool,
}

#[pymethods]
impl CiderDCorpus {
    /// `document_frequencies`: a table to take the idf from instead of these references.
    #[new]
    #[pyo3(signature = (image_ids, references, tokenize=true, sigma=SIGMA,
                        document_frequencies=None))]
    fn new(
        py: Python<'_>,
        image_ids: Vec<i64>,
        references: Vec<Vec<String>>,
        tokenize: bool,
        sigma: f64,
        document_frequencies: Option<&CiderDocumentFrequencies>,
    ) -> PyResult<Self> {
        if image_ids.len() != references.len() {
            return Err(PyValueError::new_err(
                "need one list of references per image id",
            ));
        }
        let mut index = FxHashMap::default();
        for (i, &id) in image_ids.iter().enumerate() {
            if index.insert(id, i).is_some() {
                return Err(PyValueError::new_err(format!(
                    "image id {id} appears twice"
                )));
            }
            if references[i].is_empty() {
                return Err(PyValueError::new_err(format!(
                    "image {id} has no references"
                )));
            }
        }
        let given = document_frequencies.map(|d| (d.vocab.clone(), d.frequencies.clone()));
        let (vocab, scorer) = py.detach(|| {
            let refs: Vec<Vec<String>> = if tokenize {
                core::tokenize_references(&references)
            } else {
                references
            };
            match given {
                // The table's tokens keep their ids, so its n-gram keys stay valid.
                Some((mut vocab, frequencies)) => {
                    let ids = core::intern_references(&mut vocab, &refs);
                    (vocab, CiderD::with_frequencies(&ids, frequencies, sigma))
                }
                None => {
                    let mut vocab = Vocab::new();
                    let ids = core::intern_references(&mut vocab, &refs);
                    (vocab, CiderD::new(&ids, sigma))
                }
            }
        });
        Ok(CiderDCorpus {
            vocab,
            index,
            scorer,
            tokenize,
        })
    }

    /// Number of images in the corpus.
    fn __len__(&self) -> usize {
        self.scorer.num_images()
    }

    /// The document frequencies the corpus scores with: its own, or the table it was given.
    fn document_frequencies(&self) -> CiderDocumentFrequencies {
        CiderDocumentFrequencies {
            vocab: self.vocab.clone(),
            frequencies: self.scorer.frequencies().clone(),
        }
    }

    /// CIDEr-D of `hypotheses[i]` against the references of `image_ids[i]`.
    fn score(
        &self,
        py: Python<'_>,
        image_ids: Vec<i64>,
        hypotheses: Vec<String>,
    ) -> PyResult<Vec<f64>> {
        if image_ids.len() != hypotheses.len() {
            return Err(PyValueError::new_err(format!(
                "{} image ids but {} hypotheses",
                image_ids.len(),
                hypotheses.len()
            )));
        }
        let images = image_ids
            .iter()
            .map(|id| {
                self.index.get(id).copied().ok_or_else(|| {
                    PyKeyError::new_err(format!("image id {id} is not in the reference corpus"))
                })
            })
            .collect::<PyResult<Vec<usize>>>()?;
        Ok(py.detach(|| {
            let hyps = if self.tokenize {
                ptb::tokenize_batch(&hypotheses)
            } else {
                hypotheses
            };
            let ids: Vec<Vec<u32>> = hyps.iter().map(|h| self.vocab.lookup_caption(h)).collect();
            self.scorer.score_many(&images, &ids)
        }))
    }
}

/// One metric's per-image statistics as Python hands them over for resampling:
/// `("bleu", stats)` with the columns of `evaluate`'s BLEU `per_image_stats`,
/// `("meteor", flat)` with METEOR's flat `per_image_stats` (23 per image), or
/// `("mean", values)` for a metric whose corpus score is the mean of its per-image values.
fn statistics(kind: &str, data: &Bound<'_, PyAny>) -> PyResult<Statistics> {
    match kind {
        "bleu" => {
            let testlen: Vec<u64> = data.get_item("testlen")?.extract()?;
            let reflen: Vec<u64> = data.get_item("reflen")?.extract()?;
            let guess: Vec<Vec<u64>> = data.get_item("guess")?.extract()?;
            let correct: Vec<Vec<u64>> = data.get_item("correct")?.extract()?;
            let n = testlen.len();
            if reflen.len() != n || guess.len() != MAX_N || correct.len() != MAX_N
                || guess.iter().chain(&correct).any(|c| c.len() != n) {
                return Err(PyValueError::new_err(format!(
                    "bleu statistics need testlen, reflen and {MAX_N} guess and correct \
                     columns of one length")));
            }
            Ok(Statistics::Bleu((0..n).map(|i| BleuStats {
                testlen: testlen[i], reflen: reflen[i],
                guess: std::array::from_fn(|k| guess[k][i]),
                correct: std::array::from_fn(|k| correct[k][i]),
            }).collect()))
        }
        "meteor" => {
            let flat: Vec<f64> = data.extract()?;
            if flat.len() % 23 != 0 {
                return Err(PyValueError::new_err(
                    "meteor statistics are 23 numbers per image, flat"));
            }
            Ok(Statistics::Meteor(flat.chunks(23).map(|c| Stats::from_slice(c)
                .expect("chunks of 23")).collect()))
        }
        "mean" => Ok(Statistics::Mean(data.extract()?)),
        other => Err(PyValueError::new_err(format!(
            "unknown statistics kind {other:?}: use bleu, meteor or mean"))),
    }
}

/// Paired bootstrap resamples: `systems[s]` is a list of `(kind, data)` (see
/// `statistics`); returns `samples[s][k][r]`, corpus value k of system s on resample r.
#[pyfunction]
fn bootstrap_resample(py: Python<'_>, systems: Vec<Vec<(String, Bound<'_, PyAny>)>>,
                      resamples: usize, seed: u64) -> PyResult<Vec<Vec<Vec<f64>>>> {
    let systems = systems
        .iter()
        .map(|metrics| metrics.iter().map(|(kind, data)| statistics(kind, data)).collect())
        .collect::<PyResult<Vec<Vec<Statistics>>>>()?;
    let n = systems.first().and_then(|s| s.first()).map_or(0, Statistics::len);
    if n == 0 || systems.iter().flatten().any(|m| m.len() != n) {
        return Err(PyValueError::new_err(
            "every system needs statistics of the same images, at least one"));
    }
    if resamples == 0 {
        return Err(PyValueError::new_err("resamples must be at least 1"));
    }
    Ok(py.detach(|| bootstrap::resample(&systems, resamples, seed)))
}

/// `(mean, lower, upper)` of resampled scores: their mean and 95 % percentile interval.
#[pyfunction]
fn bootstrap_interval(samples: Vec<f64>) -> PyResult<(f64, f64, f64)> {
    if samples.is_empty() {
        return Err(PyValueError::new_err("an interval needs at least one resample"));
    }
    let Interval { mean, lower, upper } = Interval::of(&samples);
    Ok((mean, lower, upper))
}

/// The paired bootstrap p-value of a system's resampled scores against the baseline's.
#[pyfunction]
fn paired_p_value(system: Vec<f64>, baseline: Vec<f64>, observed: f64) -> PyResult<f64> {
    if system.len() != baseline.len() || system.is_empty() {
        return Err(PyValueError::new_err("paired resamples: the same number, at least one"));
    }
    Ok(bootstrap::paired_p_value(&system, &baseline, observed))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Cargo.toml's version is the package's one version (`capeval.__version__` reads it).
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(tokenize, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(meteor_stem, m)?)?;
    m.add_function(wrap_pyfunction!(meteor_normalise, m)?)?;
    m.add_function(wrap_pyfunction!(meteor_build_cache, m)?)?;
    m.add_class::<MeteorScorer>()?;
    m.add_function(wrap_pyfunction!(meteor_score, m)?)?;
    m.add_function(wrap_pyfunction!(meteor_corpus_score, m)?)?;
    m.add_class::<CiderDCorpus>()?;
    m.add_class::<CiderDocumentFrequencies>()?;
    m.add_function(wrap_pyfunction!(numpy_mean, m)?)?;
    m.add_function(wrap_pyfunction!(bootstrap_resample, m)?)?;
    m.add_function(wrap_pyfunction!(bootstrap_interval, m)?)?;
    m.add_function(wrap_pyfunction!(paired_p_value, m)?)?;
    m.add("METRICS", metric_table(m.py())?)?;
    m.add("CIDER_SIGMA", SIGMA)?;
    m.add("METEOR_CACHE_FORMAT", meteor::tables::FORMAT_VERSION)?;
    Ok(())
}
