//! One evaluation of a results file against references: tokenize, then every requested
//! metric, parallel over images. This is what `capeval.evaluate` calls.

use crate::bleu::{self, BleuStats};
use crate::cider::{CiderD, SIGMA};
use crate::corpus::{NGramCounts, Vocab, MAX_N};
use crate::meteor::score::Stats as MeteorStats;
use crate::meteor::{Meteor, Modules};
use crate::numeric::numpy_mean;
use crate::{ptb, rouge};
use rayon::prelude::*;

/// The metrics the core computes. Everything else in capeval knows a metric by what
/// [`Metric::info`] says of it: the bindings parse names with it, and the Python registry
/// (`capeval._core.METRICS`, read by `capeval.metric_registry`) gives compat and the
/// reports its keys and display names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Metric {
    Bleu,
    Meteor,
    RougeL,
    CiderD,
}

/// What capeval calls a metric and its results.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetricInfo {
    /// The name the core and `metrics=` arguments use.
    pub name: &'static str,
    /// The result keys, as pycocoevalcap reports them (one value per key and image).
    pub keys: &'static [&'static str],
    /// How reports show each key, in the order of `keys`.
    pub display_names: &'static [&'static str],
    /// The pycocoevalcap scorer class the metric reproduces (compat accepts its name).
    pub scorer: &'static str,
}

impl Metric {
    /// Every metric, in report order.
    pub const ALL: [Metric; 4] = [Metric::Bleu, Metric::Meteor, Metric::RougeL, Metric::CiderD];

    pub const fn info(self) -> MetricInfo {
        match self {
            Metric::Bleu => MetricInfo {
                name: "bleu",
                keys: &["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4"],
                display_names: &["BLEU-1", "BLEU-2", "BLEU-3", "BLEU-4"],
                scorer: "Bleu",
            },
            Metric::Meteor => MetricInfo {
                name: "meteor",
                keys: &["METEOR"],
                display_names: &["METEOR"],
                scorer: "Meteor",
            },
            Metric::RougeL => MetricInfo {
                name: "rouge_l",
                keys: &["ROUGE_L"],
                display_names: &["ROUGE-L"],
                scorer: "Rouge",
            },
            // Reported under the official key "CIDEr", though it is CIDEr-D.
            Metric::CiderD => MetricInfo {
                name: "cider_d",
                keys: &["CIDEr"],
                display_names: &["CIDEr-D"],
                scorer: "Cider",
            },
        }
    }

    pub const fn name(self) -> &'static str {
        self.info().name
    }

    /// The metric called `name` (exactly: the bindings' callers normalise names).
    pub fn from_name(name: &str) -> Option<Metric> {
        Metric::ALL.into_iter().find(|m| m.name() == name)
    }
}

/// Which metrics to compute (METEOR with the resources it is given).
#[derive(Clone, Copy, Default)]
pub struct Metrics<'a> {
    chosen: [bool; Metric::ALL.len()],
    meteor: Option<&'a Meteor>,
}

impl<'a> Metrics<'a> {
    /// The metrics of `chosen`, METEOR scoring with `meteor`. Err: a chosen metric whose
    /// resources are missing (METEOR without `meteor`).
    pub fn new(chosen: &[Metric], meteor: Option<&'a Meteor>) -> Result<Self, Metric> {
        let mut metrics = Metrics::default();
        for &metric in chosen {
            if metric == Metric::Meteor {
                metrics.meteor = Some(meteor.ok_or(Metric::Meteor)?);
            }
            metrics.chosen[metric as usize] = true;
        }
        Ok(metrics)
    }

    pub fn contains(&self, metric: Metric) -> bool {
        self.chosen[metric as usize]
    }
}

/// BLEU-1..4 of a corpus and of each image, with the statistics behind them.
#[derive(Debug, Clone)]
pub struct BleuResult {
    pub corpus: Vec<f64>,
    pub totals: BleuStats,
    /// `per_image[i][n]` is BLEU-(n+1) of image i.
    pub per_image: Vec<Vec<f64>>,
    pub per_image_stats: Vec<BleuStats>,
}

/// A corpus score (the `numpy.mean` of the per-image scores) and the per-image scores.
#[derive(Debug, Clone)]
pub struct MeanScore {
    pub corpus: f64,
    pub per_image: Vec<f64>,
}

impl MeanScore {
    pub fn of(per_image: Vec<f64>) -> Self {
        MeanScore { corpus: numpy_mean(&per_image), per_image }
    }
}

/// METEOR of a corpus (from the summed statistics, as the jar computes it) and of each
/// image, with each image's statistics.
#[derive(Debug, Clone)]
pub struct MeteorResult {
    pub corpus: f64,
    pub per_image: Vec<f64>,
    pub per_image_stats: Vec<MeteorStats>,
}

impl MeteorResult {
    pub fn of(per_image_stats: Vec<MeteorStats>) -> Self {
        let mut total = MeteorStats::default();
        per_image_stats.iter().for_each(|s| total.add(s));
        MeteorResult { corpus: total.score(),
                       per_image: per_image_stats.iter().map(MeteorStats::score).collect(),
                       per_image_stats }
    }
}

/// One metric's result.
#[derive(Debug, Clone)]
pub enum MetricResult {
    Bleu(BleuResult),
    Meteor(MeteorResult),
    /// A metric whose corpus value is the mean of its per-image values.
    Mean(MeanScore),
}

/// The results of the metrics computed, in report order (the order of [`Metric::ALL`]).
#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    pub results: Vec<(Metric, MetricResult)>,
}

impl Evaluation {
    pub fn get(&self, metric: Metric) -> Option<&MetricResult> {
        self.results.iter().find(|(m, _)| *m == metric).map(|(_, r)| r)
    }
}

/// Tokenize each image's references as one batch (image after image), as the official
/// wrapper does, and split the tokens back per image.
///
/// The official lexer looks past the end of a caption into the next one, so batches must
/// be in the wrapper's order: all references image after image, and separately all results.
pub fn tokenize_references(references: &[Vec<String>]) -> Vec<Vec<String>> {
    let flat: Vec<&str> = references.iter().flatten().map(String::as_str).collect();
    let mut tokens = ptb::tokenize_batch(&flat).into_iter();
    references
        .iter()
        .map(|refs| tokens.by_ref().take(refs.len()).collect())
        .collect()
}

/// Token ids of each image's references, interning their tokens into `vocab`.
pub fn intern_references(vocab: &mut Vocab, references: &[Vec<String>]) -> Vec<Vec<Vec<u32>>> {
    let flat: Vec<&str> = references.iter().flatten().map(String::as_str).collect();
    let mut ids = vocab.intern_all(&flat).into_iter();
    references
        .iter()
        .map(|refs| ids.by_ref().take(refs.len()).collect())
        .collect()
}

/// Score `hypotheses[i]` against `references[i]` for every image i.
///
/// With `tokenize` the captions go through the PTB clone first, as the official tool
/// does; without it they are taken as already tokenized (tokens separated by spaces).
pub fn evaluate(
    references: &[Vec<String>],
    hypotheses: &[String],
    metrics: Metrics,
    tokenize: bool,
) -> Evaluation {
    assert_eq!(
        references.len(),
        hypotheses.len(),
        "one hypothesis per image"
    );
    let (refs, hyps): (Vec<Vec<String>>, Vec<String>) = if tokenize {
        rayon::join(
            || tokenize_references(references),
            || ptb::tokenize_batch(hypotheses),
        )
    } else {
        (references.to_vec(), hypotheses.to_vec())
    };

    let mut vocab = Vocab::new();
    let ref_ids = intern_references(&mut vocab, &refs);
    let hyp_ids: Vec<Vec<u32>> = hyps.par_iter().map(|h| vocab.lookup_caption(h)).collect();

    // Counted once, shared by BLEU and CIDEr-D.
    let (ref_counts, hyp_counts): (Vec<Vec<NGramCounts>>, Vec<NGramCounts>) = rayon::join(
        || {
            ref_ids
                .par_iter()
                .map(|rs| rs.iter().map(|r| NGramCounts::new(r, MAX_N)).collect())
                .collect()
        },
        || {
            hyp_ids
                .par_iter()
                .map(|h| NGramCounts::new(h, MAX_N))
                .collect()
        },
    );

    let captions = Captions { refs: &refs, hyps: &hyps, ref_ids: &ref_ids, hyp_ids: &hyp_ids,
                              ref_counts: &ref_counts, hyp_counts: &hyp_counts };
    let results = Metric::ALL
        .into_iter()
        .filter(|&m| metrics.contains(m))
        .map(|m| (m, compute(m, &captions, &metrics)))
        .collect();
    Evaluation { results }
}

/// The tokenized captions of an evaluation, as token ids and as n-gram counts too.
struct Captions<'c> {
    refs: &'c [Vec<String>],
    hyps: &'c [String],
    ref_ids: &'c [Vec<Vec<u32>>],
    hyp_ids: &'c [Vec<u32>],
    ref_counts: &'c [Vec<NGramCounts>],
    hyp_counts: &'c [NGramCounts],
}

fn compute(metric: Metric, c: &Captions, metrics: &Metrics) -> MetricResult {
    match metric {
        Metric::Bleu => MetricResult::Bleu(bleu_result(c)),
        Metric::Meteor => {
            let meteor = metrics.meteor.expect("Metrics::new checks METEOR has its resources");
            MetricResult::Meteor(MeteorResult::of(meteor.segments(c.hyps, c.refs, Modules::ALL)))
        }
        Metric::RougeL => MetricResult::Mean(MeanScore::of(rouge_l(c))),
        Metric::CiderD => {
            let scorer = CiderD::from_counts(c.ref_counts, SIGMA);
            MetricResult::Mean(MeanScore::of(c.hyp_counts
                .par_iter()
                .enumerate()
                .map(|(image, h)| scorer.score_counts(image, h))
                .collect()))
        }
    }
}

fn bleu_result(c: &Captions) -> BleuResult {
    let per_image_stats: Vec<BleuStats> = c.hyp_counts
        .par_iter()
        .zip(c.ref_counts.par_iter())
        .map(|(h, rs)| BleuStats::of_counts(h, rs, MAX_N))
        .collect();
    let per_image = per_image_stats.iter().map(|s| s.scores(MAX_N)).collect();
    let (corpus, totals) = bleu::corpus(&per_image_stats, MAX_N);
    BleuResult { corpus, totals, per_image, per_image_stats }
}

fn rouge_l(c: &Captions) -> Vec<f64> {
    (0..c.hyps.len())
        .into_par_iter()
        .map(|i| {
            let (hyp, refs) = (&c.hyps[i], &c.refs[i]);
            // Token ids stand in for ROUGE-L's `split(" ")` tokens when they split alike.
            if rouge::splits_alike(hyp) && refs.iter().all(|r| rouge::splits_alike(r)) {
                rouge::score_tokens(&c.hyp_ids[i], &c.ref_ids[i])
            } else {
                let rs: Vec<&str> = refs.iter().map(String::as_str).collect();
                rouge::score(hyp, &rs)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_metric_has_a_unique_name_keys_and_one_display_name_per_key() {
        let mut names = Vec::new();
        let mut keys = Vec::new();
        for metric in Metric::ALL {
            let info = metric.info();
            assert_eq!(Metric::from_name(info.name), Some(metric));
            assert!(!info.keys.is_empty(), "{} has no result keys", info.name);
            assert_eq!(info.keys.len(), info.display_names.len(), "{}", info.name);
            names.push(info.name);
            keys.extend_from_slice(info.keys);
        }
        let (n, k) = (names.len(), keys.len());
        names.sort_unstable();
        names.dedup();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!((names.len(), keys.len()), (n, k), "a name or a key is repeated");
        assert_eq!(Metric::from_name("BLEU"), None);
    }

    #[test]
    fn results_come_in_report_order_whatever_order_they_were_chosen_in() {
        let refs = vec![vec!["a cat on a mat".to_string()], vec!["a dog".to_string()]];
        let hyps = vec!["a cat".to_string(), "the dog".to_string()];
        let chosen = [Metric::CiderD, Metric::Bleu, Metric::RougeL];
        let metrics = Metrics::new(&chosen, None).unwrap();
        let order: Vec<Metric> =
            evaluate(&refs, &hyps, metrics, true).results.iter().map(|(m, _)| *m).collect();
        assert_eq!(order, [Metric::Bleu, Metric::RougeL, Metric::CiderD]);
    }

    #[test]
    fn meteor_cannot_be_chosen_without_its_resources() {
        assert_eq!(Metrics::new(&[Metric::Bleu, Metric::Meteor], None).err(), Some(Metric::Meteor));
        assert!(!Metrics::new(&[Metric::Bleu], None).unwrap().contains(Metric::Meteor));
    }
}
