//! Bootstrap resampling over images: confidence intervals of corpus scores, and the
//! paired test of two systems (Koehn 2004; the statistic sacrebleu's paired bootstrap
//! reports).
//!
//! A resample draws n images with replacement out of the n scored, and recomputes every
//! corpus score from the drawn images' statistics exactly as the full corpus score is
//! computed: BLEU and METEOR from summed sufficient statistics, the mean metrics
//! (ROUGE-L, CIDEr-D, SPICE) as the `numpy.mean` of the drawn per-image values. CIDEr-D's
//! document frequencies stay those of the whole reference set (resampling them would
//! change the metric, not just its sample). Paired: every system is resampled with the
//! same draws.
//!
//! The draws are a counter-based stream so that any implementation can redraw them:
//! draw j of resample r is `splitmix64(seed, r * n + j)` mapped onto 0..n by
//! multiply-high (`(z * n) >> 64`, Lemire 2019, without rejection: the bias is below
//! n / 2^64).

use crate::bleu::BleuStats;
use crate::corpus::MAX_N;
use crate::meteor::score::Stats as MeteorStats;
use crate::numeric::numpy_mean;
use rayon::prelude::*;

const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// Output `counter` of SplitMix64 started at `seed` (Steele, Lea & Flood 2014): the
/// `counter`-th value the generator returns, counting from 0.
pub fn splitmix64(seed: u64, counter: u64) -> u64 {
    let mut z = seed.wrapping_add(counter.wrapping_add(1).wrapping_mul(GOLDEN_GAMMA));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The images drawn by resample `r` of `n` images: n indices into 0..n.
pub fn draws(seed: u64, r: u64, n: usize) -> Vec<u32> {
    assert!(n > 0 && n <= u32::MAX as usize, "between 1 and 2^32 - 1 images");
    let start = r.wrapping_mul(n as u64);
    (0..n as u64)
        .map(|j| ((splitmix64(seed, start.wrapping_add(j)) as u128 * n as u128) >> 64) as u32)
        .collect()
}

/// How many times resample `r` draws each of the `n` images (they sum to n).
pub fn counts(seed: u64, r: u64, n: usize) -> Vec<u32> {
    let mut counts = vec![0; n];
    count_draws(seed, r, &mut counts);
    counts
}

/// `counts` into a buffer of n (reused: fresh pages cost more than the draws).
fn count_draws(seed: u64, r: u64, counts: &mut [u32]) {
    let n = counts.len();
    assert!(n > 0 && n <= u32::MAX as usize, "between 1 and 2^32 - 1 images");
    counts.fill(0);
    let start = r.wrapping_mul(n as u64);
    for j in 0..n as u64 {
        counts[((splitmix64(seed, start.wrapping_add(j)) as u128 * n as u128) >> 64) as usize] += 1;
    }
}

/// What one metric's corpus score is recomputed from, image by image.
#[derive(Debug, Clone)]
pub enum Statistics {
    /// BLEU-1..4 from summed statistics (four values).
    Bleu(Vec<BleuStats>),
    /// METEOR from summed statistics (one value).
    Meteor(Vec<MeteorStats>),
    /// A corpus score that is the mean of the per-image values (one value).
    Mean(Vec<f64>),
}

impl Statistics {
    pub fn len(&self) -> usize {
        match self {
            Statistics::Bleu(s) => s.len(),
            Statistics::Meteor(s) => s.len(),
            Statistics::Mean(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many corpus values the metric has (BLEU's four orders, else one).
    pub fn values(&self) -> usize {
        match self {
            Statistics::Bleu(_) => MAX_N,
            _ => 1,
        }
    }

    /// The per-image numbers a corpus score sums, row after row (`width` per image).
    /// Counts are exact in f64 (integers far below 2^53), so summing them in any order
    /// gives the same total.
    fn rows(&self) -> Rows {
        match self {
            Statistics::Bleu(stats) => Rows::of(stats.iter().map(|s| {
                let mut row = vec![s.testlen as f64, s.reflen as f64];
                row.extend(s.guess.iter().chain(&s.correct).map(|&c| c as f64));
                row
            })),
            // What `MeteorStats::add` adds of each image (no chunk for a perfect one).
            Statistics::Meteor(stats) => Rows::of(stats.iter().map(|s| {
                let mut added = MeteorStats::default();
                added.add(s);
                added.to_vec()
            })),
            Statistics::Mean(values) => Rows { width: 1, values: values.clone() },
        }
    }

    /// The corpus values from the sums of `rows()` over `images` drawn images.
    fn finish(&self, sums: &[f64], images: f64) -> Vec<f64> {
        match self {
            Statistics::Bleu(_) => {
                let count = |k: usize| sums[k] as u64;
                BleuStats {
                    testlen: count(0),
                    reflen: count(1),
                    guess: std::array::from_fn(|n| count(2 + n)),
                    correct: std::array::from_fn(|n| count(2 + MAX_N + n)),
                }.scores(MAX_N)
            }
            Statistics::Meteor(_) => {
                vec![MeteorStats::from_slice(sums).expect("23 numbers").score()]
            }
            Statistics::Mean(_) => vec![sums[0] / images],
        }
    }

    /// The corpus values of the images drawn `counts[i]` times each.
    pub fn score(&self, counts: &[u32]) -> Vec<f64> {
        let sums = self.rows().weighted_sums::<1>([counts]);
        self.finish(&sums, counts.iter().map(|&c| c as f64).sum())
    }
}

/// Per-image numbers, `width` per image, image after image.
struct Rows {
    width: usize,
    values: Vec<f64>,
}

impl Rows {
    fn of(rows: impl Iterator<Item = Vec<f64>>) -> Rows {
        let mut width = 0;
        let mut values = Vec::new();
        for row in rows {
            width = row.len();
            values.extend(row);
        }
        Rows { width, values }
    }

    /// For B resamples at once: `counts[b][i]` is how often resample b drew image i;
    /// returns `sums[b * width + k]`, column k summed over resample b's draws. One pass
    /// over the rows serves B resamples (the rows of 40,000 images do not fit in cache).
    fn weighted_sums<const B: usize>(&self, counts: [&[u32]; B]) -> Vec<f64> {
        let w = self.width;
        let mut acc = vec![0.0f64; w * B];
        for (i, row) in self.values.chunks_exact(w).enumerate() {
            let wi: [f64; B] = std::array::from_fn(|b| counts[b][i] as f64);
            for (k, &v) in row.iter().enumerate() {
                let a: &mut [f64] = &mut acc[k * B..(k + 1) * B];
                for b in 0..B {
                    a[b] += v * wi[b];
                }
            }
        }
        // [k][b] -> [b][k]
        let acc = &acc;
        (0..B).flat_map(|b| (0..w).map(move |k| acc[k * B + b])).collect()
    }
}

/// Resamples drawn together (see `Rows::weighted_sums`).
const BLOCK: usize = 8;

/// `samples[s][k][r]`: corpus value k (metric after metric, in the order given) of system
/// s on resample r. Every system must have the same metrics over the same n images.
pub fn resample(systems: &[Vec<Statistics>], resamples: usize, seed: u64) -> Vec<Vec<Vec<f64>>> {
    let n = systems.first().and_then(|s| s.first()).map_or(0, Statistics::len);
    assert!(systems.iter().flatten().all(|m| m.len() == n), "every system scores the same images");
    let rows: Vec<Vec<Rows>> =
        systems.iter().map(|s| s.iter().map(Statistics::rows).collect()).collect();
    // [resample][system] -> values, then transposed.
    let blocks = resamples.div_ceil(BLOCK);
    let by_resample: Vec<Vec<Vec<f64>>> = (0..blocks)
        .into_par_iter()
        .map_init(|| vec![0u32; BLOCK * n], |buffer, block| {
            // Past the last resample the counts are drawn anyway and their sums ignored.
            for (b, counts) in buffer.chunks_exact_mut(n).enumerate() {
                count_draws(seed, (block * BLOCK + b) as u64, counts);
            }
            let counts: [&[u32]; BLOCK] = std::array::from_fn(|b| &buffer[b * n..(b + 1) * n]);
            let sums: Vec<Vec<Vec<f64>>> = rows.iter().map(|metrics| {
                metrics.iter().map(|r| r.weighted_sums::<BLOCK>(counts)).collect()
            }).collect();
            let live = BLOCK.min(resamples - block * BLOCK);
            (0..live).map(move |b| {
                systems.iter().zip(&sums).map(|(metrics, metric_sums)| {
                    metrics.iter().zip(metric_sums).flat_map(|(m, s)| {
                        let width = s.len() / BLOCK;
                        m.finish(&s[b * width..(b + 1) * width], n as f64)
                    }).collect()
                }).collect::<Vec<Vec<f64>>>()
            }).collect::<Vec<_>>()
        })
        .flatten_iter()
        .collect();
    let values = systems.iter().map(|s| s.iter().map(Statistics::values).sum::<usize>());
    values
        .enumerate()
        .map(|(s, k)| (0..k).map(|v| by_resample.iter().map(|row| row[s][v]).collect()).collect())
        .collect()
}

/// A corpus score with its bootstrap distribution summarised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The mean of the resampled scores.
    pub mean: f64,
    /// The 2.5th and 97.5th percentiles: sorted resample `R / 40` and `R - 1 - R / 40`
    /// (R resamples), as sacrebleu takes them.
    pub lower: f64,
    pub upper: f64,
}

impl Interval {
    pub fn of(samples: &[f64]) -> Interval {
        assert!(!samples.is_empty(), "an interval needs resamples");
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        let cut = sorted.len() / 40;
        Interval { mean: numpy_mean(samples), lower: sorted[cut], upper: sorted[sorted.len() - 1 - cut] }
    }
}

/// The paired bootstrap p-value of `system` against `baseline` whose full-corpus scores
/// differ by `observed`: the share of resamples whose absolute difference, centred on its
/// mean (the null hypothesis of no difference), reaches |observed|, with the +1 that keeps
/// the test's false-rejection rate at most its level: (c + 1) / (R + 1). sacrebleu counts
/// only differences that exceed it (`>`), so a system against itself gets p = 1 / (R + 1)
/// there; here it gets 1.
pub fn paired_p_value(system: &[f64], baseline: &[f64], observed: f64) -> f64 {
    assert_eq!(system.len(), baseline.len(), "paired resamples");
    let differences: Vec<f64> = system.iter().zip(baseline).map(|(s, b)| (s - b).abs()).collect();
    let centre = numpy_mean(&differences);
    let exceeding = differences.iter().filter(|&&d| d - centre >= observed.abs()).count();
    (exceeding + 1) as f64 / (differences.len() + 1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_stream() {
        // The first outputs of SplitMix64 seeded with 0 (the reference C implementation).
        assert_eq!(splitmix64(0, 0), 0xE220_A839_7B1D_CDAF);
        assert_eq!(splitmix64(0, 1), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(splitmix64(0, 2), 0x06C4_5D18_8009_454F);
    }

    #[test]
    fn draws_cover_the_images_about_evenly_and_depend_on_seed_and_resample() {
        let n = 1000;
        let mut counts = vec![0u32; n];
        for r in 0..200 {
            for i in draws(7, r, n) {
                counts[i as usize] += 1;
            }
        }
        // 200 draws per image on average; binomial sd ~ 14.
        assert!(counts.iter().all(|&c| (120..=280).contains(&c)), "{counts:?}");
        assert_ne!(draws(7, 0, n), draws(8, 0, n));
        assert_ne!(draws(7, 0, n), draws(7, 1, n));
        assert_eq!(draws(7, 3, n), draws(7, 3, n));
    }

    #[test]
    fn drawing_every_image_once_gives_the_corpus_score() {
        let values = vec![0.25, 0.5, 1.0, 0.0];
        let once = vec![1; 4];
        assert_eq!(Statistics::Mean(values.clone()).score(&once), vec![numpy_mean(&values)]);
        let bleu = vec![
            BleuStats { testlen: 3, reflen: 4, guess: [3, 2, 1, 0], correct: [2, 1, 0, 0] },
            BleuStats { testlen: 5, reflen: 5, guess: [5, 4, 3, 2], correct: [5, 3, 2, 1] },
        ];
        let (corpus, _) = crate::bleu::corpus(&bleu, MAX_N);
        assert_eq!(Statistics::Bleu(bleu).score(&[1, 1]), corpus);
    }

    #[test]
    fn a_repeated_image_counts_as_often_as_it_is_drawn() {
        let values = vec![0.0, 1.0];
        assert_eq!(Statistics::Mean(values).score(&[1, 3]), vec![0.75]);
    }

    #[test]
    fn counts_say_how_often_each_image_is_drawn() {
        let drawn = draws(11, 2, 50);
        let counts = counts(11, 2, 50);
        assert_eq!(counts.iter().sum::<u32>(), 50);
        for (i, &c) in counts.iter().enumerate() {
            assert_eq!(c as usize, drawn.iter().filter(|&&d| d as usize == i).count());
        }
    }

    #[test]
    fn meteor_resampled_sums_add_no_chunk_for_perfect_segments_as_the_corpus_sum_does() {
        let mut perfect = MeteorStats { test_length: 3.0, reference_length: 3.0, chunks: 1.0,
                                        test_matches: 3.0, reference_matches: 3.0,
                                        ..Default::default() };
        perfect.stage[0] = [3.0, 3.0, 0.0, 0.0];
        let mut partial = MeteorStats { test_length: 4.0, reference_length: 5.0, chunks: 2.0,
                                        test_matches: 3.0, reference_matches: 3.0,
                                        ..Default::default() };
        partial.stage[0] = [3.0, 3.0, 0.0, 0.0];
        let mut total = MeteorStats::default();
        for s in [&perfect, &partial, &partial] {
            total.add(s);
        }
        let meteor = Statistics::Meteor(vec![perfect, partial]);
        assert_eq!(meteor.score(&[1, 2]), vec![total.score()]);
    }

    #[test]
    fn a_block_of_resamples_sums_each_resample_alone() {
        let rows = Rows { width: 2, values: vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0] };
        // Resample 0 draws image 0 twice and image 2 once; resample 1 image 1 three times.
        let counts: [&[u32]; 2] = [&[2, 0, 1], &[0, 3, 0]];
        assert_eq!(rows.weighted_sums::<2>(counts), vec![5.0, 50.0, 6.0, 60.0]);
    }

    #[test]
    fn resamples_drawn_in_blocks_are_those_drawn_one_by_one() {
        let values: Vec<f64> = (0..37).map(|i| ((i * 7) % 11) as f64 / 10.0).collect();
        let samples = resample(&[vec![Statistics::Mean(values.clone())]], 13, 9);
        for r in 0..13 {
            let alone = Statistics::Mean(values.clone()).score(&counts(9, r, 37))[0];
            assert!((samples[0][0][r as usize] - alone).abs() < 1e-15, "resample {r}");
        }
    }

    #[test]
    fn intervals_take_the_sorted_2_5_and_97_5_percentiles() {
        let samples: Vec<f64> = (0..1000).rev().map(f64::from).collect();
        let interval = Interval::of(&samples);
        assert_eq!((interval.lower, interval.upper, interval.mean), (25.0, 974.0, 499.5));
    }

    #[test]
    fn a_system_against_itself_is_never_significant() {
        let samples = vec![0.1, 0.3, 0.2, 0.4];
        assert_eq!(paired_p_value(&samples, &samples, 0.0), 1.0);
    }

    #[test]
    fn a_large_consistent_gain_is_significant_and_a_small_noisy_one_is_not() {
        let baseline: Vec<f64> = (0..999).map(|r| 0.5 + 0.01 * ((r % 7) as f64 - 3.0)).collect();
        let better: Vec<f64> = baseline.iter().map(|b| b + 0.05).collect();
        assert!(paired_p_value(&better, &baseline, 0.05) < 0.01);
        let noisy: Vec<f64> =
            baseline.iter().enumerate().map(|(r, b)| b + 0.03 * ((r % 5) as f64 - 2.0)).collect();
        assert!(paired_p_value(&noisy, &baseline, 0.001) > 0.2);
    }

    #[test]
    fn resample_gives_every_system_and_value_its_own_row() {
        let a = vec![Statistics::Mean(vec![0.0, 1.0, 0.5])];
        let b = vec![Statistics::Mean(vec![1.0, 1.0, 1.0])];
        let samples = resample(&[a, b], 50, 1);
        assert_eq!((samples.len(), samples[0].len(), samples[0][0].len()), (2, 1, 50));
        assert!(samples[1][0].iter().all(|&v| v == 1.0));
        assert!(samples[0][0].iter().any(|&v| v != samples[0][0][0]));
    }
}
