"""capeval's METEOR against the official one (meteor-1.5.jar through pycocoevalcap's
wrapper), side by side in one run, on the same tokenized captions.

    uv run python capeval/benches/bench_meteor.py            # heldout_human vs refs4
    uv run python capeval/benches/bench_meteor.py --quick    # fakecap1000, a smoke run
    uv run python capeval/benches/bench_meteor.py --dataset mismatched

Both sides get the captions PTB-tokenized (by capeval's tokenizer, identical to the
official one on these files) and each runs in a fresh subprocess:
- official: `pycocoevalcap.meteor.meteor.Meteor()` (starts the JVM and loads the
  jar's resources and paraphrase table) then `compute_score`; the time includes both;
- capeval: `capeval.Meteor(tokenize=False)` (finds the resources, checks their checksum
  and memory-maps the compiled cache) then `score`; the time includes both.
Prints both times, the ratio, the largest corpus and per-image differences, and, for
information, how long compiling the cache takes the first time (once per machine).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from bench_common import DATA, DATASETS, run_child, serve_child


def _tokenized(name: str) -> tuple[list[int], dict[int, list[str]], dict[int, list[str]]]:
    """Image ids, references and hypotheses, tokenized as pycocoevalcap's PTBTokenizer
    does (references image after image in one batch, results in another)."""
    import capeval
    from capeval import io

    refs_file, res_file = DATASETS[name]
    refs = io.load_references(DATA / refs_file)
    res = io.load_results(DATA / res_file)
    ids = io.match(refs, res, allow_missing=True)
    flat = iter(capeval.tokenize([c for i in ids for c in refs[i]]))
    gts = {i: [next(flat) for _ in refs[i]] for i in ids}
    hyps = dict(zip(ids, ([h] for h in capeval.tokenize([res[i] for i in ids])), strict=True))
    return ids, gts, hyps


def child_official(name: str) -> dict:
    _, gts, hyps = _tokenized(name)
    from pycocoevalcap.meteor.meteor import Meteor

    start = time.perf_counter()
    meteor = Meteor()
    corpus, per_image = meteor.compute_score(gts, hyps)
    return {"seconds": time.perf_counter() - start, "corpus": corpus,
            "per_image": list(per_image)}


def child_capeval(name: str) -> dict:
    ids, gts, hyps = _tokenized(name)
    import capeval

    start = time.perf_counter()
    meteor = capeval.Meteor(tokenize=False)
    loaded = time.perf_counter() - start
    result = meteor.score([gts[i] for i in ids], [hyps[i][0] for i in ids])
    return {"seconds": time.perf_counter() - start, "load_seconds": loaded,
            "corpus": result.corpus["METEOR"], "per_image": result.per_image["METEOR"]}


def child_build() -> dict:
    import capeval

    with tempfile.TemporaryDirectory() as cache:
        start = time.perf_counter()
        capeval.Meteor(cache_dir=cache)
        seconds = time.perf_counter() - start
        size = sum(p.stat().st_size for p in Path(cache).iterdir())
    return {"seconds": seconds, "bytes": size}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fakecap1000 instead of val2014")
    parser.add_argument("--dataset", choices=DATASETS, default="heldout_human",
                        help="which corpus (default: heldout_human vs refs4)")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        serve_child(args.child, {"official": child_official, "capeval": child_capeval,
                                 "build": child_build})
        return

    name = "fakecap1000" if args.quick else args.dataset
    print(f"METEOR: capeval vs pycocoevalcap 1.2 (meteor-1.5.jar) on {name} "
          f"({platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"{time.strftime('%Y-%m-%d')})")
    build = run_child(__file__, "build")  # also leaves nothing behind: its own cache directory
    run_child(__file__, "capeval", name)  # make sure the default cache exists before timing
    official = run_child(__file__, "official", name)
    ours = run_child(__file__, "capeval", name)
    per_image = max(abs(a - b) for a, b in zip(ours["per_image"], official["per_image"],
                                               strict=True))
    print("| | pycocoevalcap 1.2 | capeval | ratio |")
    print("| --- | ---: | ---: | ---: |")
    print(f"| METEOR, start-up included | {official['seconds']:.2f} s | "
          f"{ours['seconds']:.2f} s | {official['seconds'] / ours['seconds']:.0f}x faster |")
    print(f"corpus METEOR: official {official['corpus']!r}, capeval {ours['corpus']!r}; "
          f"difference {abs(ours['corpus'] - official['corpus']):.1e}")
    print(f"largest per-image difference: {per_image:.1e} over {len(ours['per_image'])} images")
    print(f"capeval start-up (resources found, checksummed, cache mapped): "
          f"{ours['load_seconds']:.3f} s; compiling the cache the first time: "
          f"{build['seconds']:.1f} s ({build['bytes'] / 2**20:.0f} MiB)")


if __name__ == "__main__":
    main()
