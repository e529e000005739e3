"""A plain numpy implementation of capeval's bootstrap resampling, for the tests
(test_significance.py) and the benchmark (benches/bench_bootstrap.py) to check the Rust
core against: the same random stream (capeval-core's `bootstrap` module documents it),
BLEU recomputed from summed statistics with pycocoevalcap's formula, the mean metrics
with `numpy.mean`, METEOR's summed statistics scored by `_core.meteor_corpus_score`
(tested against the jar elsewhere), intervals and p-values as sacrebleu defines them but
for ties (>=, so that a system against itself gets p = 1).
"""

from __future__ import annotations

import numpy as np

import capeval


def splitmix64(seed: int, counters: np.ndarray) -> np.ndarray:
    """SplitMix64's outputs number `counters` (uint64 arithmetic wraps in numpy arrays)."""
    z = np.uint64(seed) + (counters + np.uint64(1)) * np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def draws(seed: int, resamples: int, n: int) -> np.ndarray:
    """[resample, j] -> image index: floor(z * n / 2^64), by 32-bit halves."""
    z = splitmix64(seed, np.arange(resamples * n, dtype=np.uint64)).reshape(resamples, n)
    high = (z >> np.uint64(32)) * np.uint64(n)
    low = (z & np.uint64(0xFFFFFFFF)) * np.uint64(n)
    return ((high + (low >> np.uint64(32))) >> np.uint64(32)).astype(np.int64)


def bleu_scores(testlen, reflen, guess, correct) -> list[float]:
    """BLEU-1..4 of summed statistics, as pycocoevalcap's BleuScorer computes them."""
    tiny, small = 1e-15, 1e-9
    scores, product = [], 1.0
    for k in range(4):
        product *= (float(correct[k]) + tiny) / (float(guess[k]) + small)
        scores.append(product ** (1.0 / (k + 1)))
    ratio = (testlen + tiny) / (reflen + small)
    if ratio < 1:
        scores = [s * np.exp(1 - 1 / ratio) for s in scores]
    return scores


def reference_resamples(report: capeval.Report, idx: np.ndarray) -> dict[str, np.ndarray]:
    """key -> resampled corpus scores, recomputed from the drawn images in numpy."""
    out: dict[str, list[float]] = {}
    for keys, (kind, data) in report.resampling.values():
        if kind == "bleu":
            testlen, reflen = np.asarray(data["testlen"]), np.asarray(data["reflen"])
            guess, correct = np.asarray(data["guess"]), np.asarray(data["correct"])
            for row in idx:
                values = bleu_scores(testlen[row].sum(), reflen[row].sum(),
                                     guess[:, row].sum(1), correct[:, row].sum(1))
                for key, v in zip(keys, values, strict=True):
                    out.setdefault(key, []).append(v)
        elif kind == "meteor":
            stats = np.asarray(data).reshape(-1, 23)
            out[keys[0]] = [capeval._core.meteor_corpus_score(stats[row].tolist())
                            for row in idx]
        else:
            values = np.asarray(data)
            out[keys[0]] = [values[row].mean() for row in idx]
    return {k: np.asarray(v) for k, v in out.items()}


def reference_interval(samples: np.ndarray) -> tuple[float, float, float]:
    ordered = np.sort(samples)
    cut = len(ordered) // 40
    return samples.mean(), ordered[cut], ordered[len(ordered) - 1 - cut]


def reference_p_value(system: np.ndarray, baseline: np.ndarray, observed: float) -> float:
    differences = np.abs(system - baseline)
    centred = differences - differences.mean()
    return (np.sum(centred >= abs(observed)) + 1) / (len(differences) + 1)
