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

/// Which metrics to compute (METEOR with the resources it is given).
#[derive(Clone, Copy, Default)]
pub struct Metrics<'a> {
    pub bleu: bool,
    pub rouge_l: bool,
    pub cider_d: bool,
    pub meteor: Option<&'a Meteor>,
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

#[derive(Debug, Clone, Default)]
pub struct Evaluation {
    pub bleu: Option<BleuResult>,
    pub meteor: Option<MeteorResult>,
    pub rouge_l: Option<MeanScore>,
    pub cider_d: Option<MeanScore>,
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

    let mut out = Evaluation::default();
    if let Some(meteor) = metrics.meteor {
        out.meteor = Some(MeteorResult::of(meteor.segments(&hyps, &refs, Modules::ALL)));
    }
    if metrics.bleu {
        let per_image_stats: Vec<BleuStats> = hyp_counts
            .par_iter()
            .zip(ref_counts.par_iter())
            .map(|(h, rs)| BleuStats::of_counts(h, rs, MAX_N))
            .collect();
        let per_image = per_image_stats.iter().map(|s| s.scores(MAX_N)).collect();
        let (corpus, totals) = bleu::corpus(&per_image_stats, MAX_N);
        out.bleu = Some(BleuResult {
            corpus,
            totals,
            per_image,
            per_image_stats,
        });
    }
    if metrics.rouge_l {
        let per_image: Vec<f64> = (0..hyps.len())
            .into_par_iter()
            .map(|i| {
                // Token ids stand in for ROUGE-L's `split(" ")` tokens when they split alike.
                if rouge::splits_alike(&hyps[i]) && refs[i].iter().all(|r| rouge::splits_alike(r)) {
                    rouge::score_tokens(&hyp_ids[i], &ref_ids[i])
                } else {
                    let rs: Vec<&str> = refs[i].iter().map(String::as_str).collect();
                    rouge::score(&hyps[i], &rs)
                }
            })
            .collect();
        out.rouge_l = Some(MeanScore {
            corpus: numpy_mean(&per_image),
            per_image,
        });
    }
    if metrics.cider_d {
        let scorer = CiderD::from_counts(&ref_counts, SIGMA);
        let per_image: Vec<f64> = hyp_counts
            .par_iter()
            .enumerate()
            .map(|(image, h)| scorer.score_counts(image, h))
            .collect();
        out.cider_d = Some(MeanScore {
            corpus: numpy_mean(&per_image),
            per_image,
        });
    }
    out
}
