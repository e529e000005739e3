"""Paired bootstrap resampling: capeval's Rust core against the same resampling in numpy,
side by side in one run.

    uv run python capeval/benches/bench_bootstrap.py             # 40,504 images, 1,000 resamples
    uv run python capeval/benches/bench_bootstrap.py --quick     # fakecap1000, 200 resamples

Two systems on the same references (heldout_human and mismatched against refs4: 40,504
val2014 images) are scored once with every metric but SPICE (not timed), then resampled
together: `capeval.significance.paired_bootstrap` (draws, corpus BLEU / METEOR from summed
statistics, ROUGE-L / CIDEr-D means, intervals, p-values), and a plain numpy version of
the same resampling (the same draws; statistics gathered and summed per resample with
numpy, METEOR's sum scored by the core). Prints both times, their ratio, and whether the
intervals agree. The goal (issue 30): 1,000 resamples over 40,504 images under 2 s here.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from bench_common import DATA

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from bootstrap_reference import draws, reference_interval

GOAL_SECONDS = 2.0


def numpy_resamples(report, idx: np.ndarray) -> dict[str, np.ndarray]:
    """key -> resampled scores: the statistics of each resample gathered and summed in
    numpy, one resample at a time."""
    from bootstrap_reference import bleu_scores

    from capeval import _core

    out: dict[str, list[float]] = {}
    for keys, (kind, data) in report.resampling.values():
        if kind == "bleu":
            columns = np.column_stack([data["testlen"], data["reflen"],
                                       *data["guess"], *data["correct"]]).astype(np.int64)
            for row in idx:
                t = columns[row].sum(0)
                for key, v in zip(keys, bleu_scores(t[0], t[1], t[2:6], t[6:10]), strict=True):
                    out.setdefault(key, []).append(v)
        elif kind == "meteor":
            stats = np.asarray(data).reshape(-1, 23)
            # The jar adds no chunk for a perfectly matched segment: drop those up front.
            perfect = ((stats[:, 21] == stats[:, 0]) & (stats[:, 22] == stats[:, 1])
                       & (stats[:, 20] == 1.0))
            stats[perfect, 20] = 0.0
            out[keys[0]] = [_core.meteor_score(stats[row].sum(0).tolist()) for row in idx]
        else:
            values = np.asarray(data)
            out[keys[0]] = [values[row].mean() for row in idx]
    return {k: np.asarray(v) for k, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fakecap1000, 200 resamples")
    parser.add_argument("--resamples", type=int, default=None)
    args = parser.parse_args()

    import capeval
    from capeval import io, significance

    if args.quick:
        refs_file, systems = "captions_val2014.json", ["results_val2014_fakecap1000.json"]
    else:
        refs_file = "captions_val2014_refs4.json"
        systems = ["results_val2014_heldout_human.json", "results_val2014_mismatched.json"]
    resamples = args.resamples or (200 if args.quick else 1000)
    refs = io.load_references(DATA / refs_file)
    results = {name: io.load_results(DATA / name) for name in systems}
    ids = sorted(set.intersection(*(set(r) for r in results.values())))
    refs = {i: refs[i] for i in ids}
    if len(results) == 1:  # --quick: the sample against a perturbed copy of itself
        only = next(iter(results.values()))
        results["perturbed"] = {i: " ".join(c.split()[:-1]) or c for i, c in only.items()}
    t = time.perf_counter()
    reports = {name: capeval.evaluate(refs, {i: r[i] for i in ids})
               for name, r in results.items()}
    scoring = time.perf_counter() - t

    seed = significance.DEFAULT_SEED
    t = time.perf_counter()
    comparison = significance.paired_bootstrap(reports, resamples=resamples, seed=seed)
    ours = time.perf_counter() - t

    t = time.perf_counter()
    idx = draws(seed, resamples, len(ids))
    reference = {name: numpy_resamples(r, idx) for name, r in reports.items()}
    intervals = {name: {k: reference_interval(v) for k, v in by_key.items()}
                 for name, by_key in reference.items()}
    plain = time.perf_counter() - t

    worst = max(abs(np.array([e.mean, e.lower, e.upper]) - np.array(intervals[name][key])).max()
                for name in reports for key, e in comparison.estimates[name].items())
    print(f"{len(ids)} images, {len(reports)} systems, {resamples} paired resamples, "
          f"metrics {', '.join(comparison.keys)} (scoring them first: {scoring:.1f} s)")
    print(f"  capeval (Rust core)   {ours:8.3f} s   goal < {GOAL_SECONDS:.0f} s: "
          f"{'met' if ours < GOAL_SECONDS or args.quick else 'NOT met'}")
    print(f"  numpy, same draws     {plain:8.3f} s   ratio {plain / ours:.1f}x")
    print(f"  intervals agree to    {worst:.1e}")
    print(comparison.table())


if __name__ == "__main__":
    main()
