"""capeval against pycocoevalcap 1.2, side by side in one run, on the same data.

    uv run python capeval/benches/bench_evaluate.py            # heldout_human vs refs4
    uv run python capeval/benches/bench_evaluate.py --quick    # fakecap1000, a smoke run

Measures, each side in a fresh subprocess (so peak memory is its own):
- the official pipeline: PTBTokenizer (Java) on references and results, then Bleu(4),
  Rouge, Cider `compute_score` — what COCOEvalCap runs, minus METEOR and SPICE;
- capeval: `capeval.evaluate` on the same loaded references and results (tokenize, BLEU,
  ROUGE-L, CIDEr-D; METEOR has its own benchmark, bench_meteor.py);
and prints both times, their ratio, peak resident memory (the official's Java tokenizer
counted separately, as it is a second process) and whether the scores agree.
Then the reward path: a CiderD prepared from all val2014 references scores batches of
5,000 hypotheses; prints batches per second.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time

from bench_common import DATA, DATASETS, run_child, serve_child

KEYS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "ROUGE_L", "CIDEr")
METRICS = ("bleu", "rouge_l", "cider_d")  # what the official side runs here


def _load(name: str):
    from capeval import io

    refs_file, res_file = DATASETS[name]
    refs = io.load_references(DATA / refs_file)
    res = io.load_results(DATA / res_file)
    ids = io.match(refs, res, allow_missing=True)
    return {i: refs[i] for i in ids}, {i: res[i] for i in ids}


def _peak_mib(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024  # Linux reports KiB


def child_official(name: str) -> dict:
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    refs, res = _load(name)
    gts = {i: [{"caption": c} for c in caps] for i, caps in refs.items()}
    hyp = {i: [{"caption": c}] for i, c in res.items()}
    stages = {}
    start = time.perf_counter()
    tokenizer = PTBTokenizer()
    gts, hyp = tokenizer.tokenize(gts), tokenizer.tokenize(hyp)
    stages["tokenize"] = time.perf_counter() - start
    scores = {}
    t = time.perf_counter()
    b, _ = Bleu(4).compute_score(gts, hyp, verbose=0)
    stages["BLEU"] = time.perf_counter() - t
    scores.update(zip(KEYS[:4], b, strict=True))
    t = time.perf_counter()
    scores["ROUGE_L"], _ = Rouge().compute_score(gts, hyp)
    stages["ROUGE-L"] = time.perf_counter() - t
    t = time.perf_counter()
    scores["CIDEr"], _ = Cider().compute_score(gts, hyp)
    stages["CIDEr-D"] = time.perf_counter() - t
    seconds = time.perf_counter() - start
    return {"seconds": seconds, "stages": stages,
            "scores": {k: float(v) for k, v in scores.items()},
            "peak_mib": _peak_mib(resource.RUSAGE_SELF),
            "java_peak_mib": _peak_mib(resource.RUSAGE_CHILDREN)}


def child_capeval(name: str, repeats: int) -> dict:
    import capeval

    refs, res = _load(name)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        report = capeval.evaluate(refs, res, METRICS)
        times.append(time.perf_counter() - start)
    refs_file, res_file = DATASETS[name]
    start = time.perf_counter()
    capeval.evaluate(DATA / refs_file, DATA / res_file, METRICS, allow_missing=True)
    from_files = time.perf_counter() - start
    return {"seconds": min(times), "all_seconds": times, "from_files_seconds": from_files,
            "scores": {k: report.scores[k] for k in KEYS},
            "peak_mib": _peak_mib(resource.RUSAGE_SELF)}


def child_reward(batch: int, batches: int) -> dict:
    import capeval
    from capeval import io

    refs = io.load_references(DATA / "captions_val2014.json")
    res = io.load_results(DATA / "results_val2014_mismatched.json")
    start = time.perf_counter()
    scorer = capeval.CiderD(refs)
    build = time.perf_counter() - start
    ids = list(refs)[:batch]
    hyps = [res[i] for i in ids]
    scorer.score_batch(ids, hyps)  # warm-up
    start = time.perf_counter()
    for _ in range(batches):
        scorer.score_batch(ids, hyps)
    seconds = time.perf_counter() - start
    return {"build_seconds": build, "batch": batch, "batches_per_second": batches / seconds,
            "peak_mib": _peak_mib(resource.RUSAGE_SELF)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fakecap1000 and fewer repeats")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        serve_child(args.child, {
            "official": child_official,
            "capeval": lambda name, repeats: child_capeval(name, int(repeats)),
            "reward": lambda batch, batches: child_reward(int(batch), int(batches))})
        return

    name = "fakecap1000" if args.quick else "heldout_human"
    print(f"capeval vs pycocoevalcap 1.2 on {name} ({platform.processor() or platform.machine()},"
          f" {os.cpu_count()} cores, {time.strftime('%Y-%m-%d')})")
    official = run_child(__file__, "official", name)
    ours = run_child(__file__, "capeval", name, "1" if args.quick else "5")
    worst = max(abs(ours["scores"][k] - official["scores"][k]) for k in KEYS)
    print("| | pycocoevalcap 1.2 | capeval | ratio |")
    print("| --- | ---: | ---: | ---: |")
    print(f"| tokenize + BLEU + ROUGE-L + CIDEr-D | {official['seconds']:.2f} s | "
          f"{ours['seconds']:.3f} s | {official['seconds'] / ours['seconds']:.0f}x faster |")
    print(f"| peak memory (Python process) | {official['peak_mib']:.0f} MiB | "
          f"{ours['peak_mib']:.0f} MiB | {official['peak_mib'] / ours['peak_mib']:.2f}x |")
    print(f"| peak memory (official Java tokenizer, a second process) | "
          f"{official['java_peak_mib']:.0f} MiB | none | |")
    print(f"largest corpus-score difference: {worst:.1e}")
    stages = ", ".join(f"{k} {v:.2f} s" for k, v in official["stages"].items())
    print(f"official stages: {stages}")
    print(f"capeval from the JSON files (loading and validation included): "
          f"{ours['from_files_seconds']:.2f} s; repeats {ours['all_seconds']}")
    reward = run_child(__file__, "reward", "5000", "5" if args.quick else "50")
    print(f"reward path: CiderD prepared from 202,654 val2014 references in "
          f"{reward['build_seconds']:.2f} s; batches of {reward['batch']} hypotheses: "
          f"{reward['batches_per_second']:.1f} batches/s "
          f"({reward['batches_per_second'] * reward['batch']:,.0f} captions/s)")


if __name__ == "__main__":
    main()
