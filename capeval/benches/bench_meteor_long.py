"""METEOR on one very long caption: capeval's time and peak memory against the official
jar's, for hypotheses of 1 k, 10 k, 100 k and 1 M characters against one 5-reference image.

    uv run python capeval/benches/bench_meteor_long.py                 # 1k..1M, jar up to 10 min
    uv run python capeval/benches/bench_meteor_long.py --lengths 1000 10000 --jar-timeout 60

A caption that long is what a hostile or broken submission sends; the server refuses it
(`CAPEVAL_MAX_CAPTION_CHARS`), but the metric itself must stay bounded: memory
O(length x beam) per segment. Two kinds of hypothesis, PTB-tokenized: real text
(val2014 captions of other images, joined until the length is reached), whose common
words ("a", "on", "of") match the references thousands of times over: the case that made
the beam search's candidate list, and with it the memory, grow with the caption; and
distinct made-up words, whose vocabulary (and every per-word table) grows with the length.

Each side runs in a fresh subprocess on the same tokenized captions:
- official: pycocoevalcap 1.2 `Meteor().compute_score` (meteor-1.5.jar, the wrapper's
  -Xmx2G), peak memory of the JVM child (ru_maxrss of the waited-for child), given
  `--jar-timeout` seconds (default 600) before it counts as not finishing;
- capeval: `capeval.Meteor(tokenize=False).score`, peak resident memory of the process
  (the peak is reset after loading the resources and scoring a short caption), and the
  memory the long segment allocated (that peak less the resident pages of the
  memory-mapped resources and less the allocations before it).
Both run with transparent huge pages off (`--huge-pages` keeps them), so that resident
memory counts the pages written, not the 2 MB regions around them. Prints one row per
length, whether the scores are identical, and the ratio of the memory allocated at the
two largest lengths (linear growth: about their length ratio, 10x; a little less on
real text, whose vocabulary grows slower than its length).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import resource
import signal
import subprocess
import sys
import time

from bench_common import DATA

LENGTHS = (1_000, 10_000, 100_000, 1_000_000)
#: The image whose five references every hypothesis is scored against (val2014).
IMAGE_ID = 391895
TEXTS = {
    "real": "Real text: val2014 captions of other images, joined (common words match the "
            "references thousands of times; the vocabulary grows slower than the length)",
    "distinct": "Distinct words (zqa zqb ...): the vocabulary grows with the length, few "
                "matches",
}


def _real_words(refs: dict[int, list[str]]):
    """Val2014 captions of other images, one after another."""
    return (c for i, caps in refs.items() if i != IMAGE_ID for c in caps)


def _distinct_words():
    """Words no two alike and in no word list ("zqa", "zqb", ...): the vocabulary, and
    with it every per-word table, grows with the caption."""
    for i in itertools.count():
        letters = ""
        while True:
            i, r = divmod(i, 26)
            letters += chr(ord("a") + r)
            if i == 0:
                break
        yield "zq" + letters


def _captions(text: str, length: int) -> tuple[list[str], str]:
    """The image's 5 tokenized references and a tokenized hypothesis of `length`
    characters of `text` ("real" or "distinct")."""
    import capeval
    from capeval import io

    refs = io.load_references(DATA / "captions_val2014.json")
    references = capeval.tokenize(refs[IMAGE_ID][:5])
    words = _real_words(refs) if text == "real" else _distinct_words()
    pieces, total = [], 0
    while total < length:
        pieces.append(next(words))
        total += len(pieces[-1]) + 1
    hypothesis = " ".join(capeval.tokenize([" ".join(pieces)]))[:length].rsplit(" ", 1)[0]
    return references, hypothesis


def _small_pages() -> None:
    """Turn transparent huge pages off for this process and its children (the JVM):
    with them, the first byte written in a 2 MB region makes all of it resident, so a
    few MB of allocations read as tens of MB (``--huge-pages`` keeps them)."""
    if not os.environ.get("BENCH_HUGE_PAGES"):
        import ctypes

        PR_SET_THP_DISABLE = 41
        ctypes.CDLL(None).prctl(PR_SET_THP_DISABLE, 1, 0, 0, 0)


def _status() -> dict[str, int]:
    """This process's memory counters from /proc/self/status, in bytes."""
    with open("/proc/self/status") as f:
        rows = (line.split() for line in f if line.startswith(("Vm", "Rss")))
        return {row[0].rstrip(":"): int(row[1]) * 1024 for row in rows}


def child_capeval(text: str, length: str) -> dict:
    _small_pages()
    references, hypothesis = _captions(text, int(length))
    import capeval

    meteor = capeval.Meteor(tokenize=False)
    meteor.score([references], ["a man on a bike"])  # resources mapped, threads started
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")  # reset the peak (VmHWM) to the present resident size
    before = _status()
    start = time.perf_counter()
    score = meteor.score([references], [hypothesis]).corpus["METEOR"]
    seconds = time.perf_counter() - start
    after = _status()
    # The peak less the pages of the memory-mapped resources (which only grow while
    # scoring): the memory the segment allocated, not the tables it read.
    added = after["VmHWM"] - after["RssFile"] - after["RssShmem"] - before["RssAnon"]
    return {"seconds": seconds, "peak": after["VmHWM"], "added": added, "score": score,
            "words": len(hypothesis.split())}


def child_official(text: str, length: str) -> dict:
    _small_pages()
    references, hypothesis = _captions(text, int(length))
    from pycocoevalcap.meteor.meteor import Meteor

    start = time.perf_counter()
    meteor = Meteor()
    score, _ = meteor.compute_score({0: references}, {0: [hypothesis]})
    seconds = time.perf_counter() - start
    meteor.meteor_p.stdin.close()
    meteor.meteor_p.wait()
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
    return {"seconds": seconds, "peak": peak, "score": float(score)}


def _run(side: str, text: str, length: int, timeout: float | None) -> dict:
    """One side in a fresh interpreter; {"failed": why} when it did not finish."""
    # A session of its own, so that a time-out ends the JVM the child started too.
    child = subprocess.Popen([sys.executable, __file__, "--child", side, text, str(length)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    try:
        stdout, stderr = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        return {"failed": f"not finished in {timeout:.0f} s"}
    if child.returncode != 0:
        last = (stderr.strip().splitlines() or ["?"])[-1]
        return {"failed": f"exit {child.returncode}: {last[:80]}"}
    return json.loads(stdout.strip().splitlines()[-1])


def _mb(n: float) -> str:
    return f"{n / 2**20:,.0f} MB"


def _table(text: str, lengths: list[int], jar_timeout: float | None) -> None:
    """One row per length; the jar is not tried again after it failed a shorter one."""
    print(f"\n{TEXTS[text]}\n")
    print("| characters | words | capeval time | capeval peak | allocated by the segment "
          "| jar time | jar peak | scores |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    added, jar_failed = {}, "not run" if jar_timeout is None else None
    for length in lengths:
        ours = _run("capeval", text, length, None)
        if "failed" in ours:
            print(f"| {length:,} | | {ours['failed']} | | | | | |")
            continue
        added[length] = ours["added"]
        jar = {"failed": jar_failed} if jar_failed else _run("official", text, length,
                                                             jar_timeout)
        if "failed" in jar:
            jar_failed = jar_failed or f"not tried (failed at {length:,})"
            jar_cells, same = f"{jar['failed']} | –", "–"
        else:
            jar_cells = f"{jar['seconds']:.2f} s | {_mb(jar['peak'])}"
            same = ("identical" if jar["score"] == ours["score"] else
                    f"DIFFER: jar {jar['score']!r}, capeval {ours['score']!r}")
        print(f"| {length:,} | {ours['words']:,} | {ours['seconds']:.2f} s | "
              f"{_mb(ours['peak'])} | {_mb(ours['added'])} | {jar_cells} | {same} |")
    if len(added) >= 2:
        small, large = sorted(added)[-2:]
        print(f"\nmemory allocated by the segment, {small:,} -> {large:,} characters: "
              f"{added[large] / max(added[small], 1):.1f}x for {large / small:.0f}x the length")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--lengths", type=int, nargs="+", default=list(LENGTHS),
                        help="hypothesis lengths in characters (default: 1k 10k 100k 1M)")
    parser.add_argument("--text", choices=TEXTS, nargs="+", default=list(TEXTS),
                        help="which hypotheses (default: both)")
    parser.add_argument("--jar-timeout", type=float, default=600.0,
                        help="seconds the official jar gets per length (default 600)")
    parser.add_argument("--no-official", action="store_true", help="capeval only")
    parser.add_argument("--huge-pages", action="store_true",
                        help="leave transparent huge pages on (memory then reads in 2 MB steps)")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        side, text, length = args.child
        child = {"capeval": child_capeval, "official": child_official}[side]
        print(json.dumps(child(text, length)))
        return

    print(f"METEOR on one long caption against 5 references (image {IMAGE_ID}): capeval vs "
          f"meteor-1.5.jar ({platform.processor() or platform.machine()}, {os.cpu_count()} "
          f"cores, {time.strftime('%Y-%m-%d')})")
    if args.huge_pages:
        os.environ["BENCH_HUGE_PAGES"] = "1"
    for text in args.text:
        _table(text, args.lengths, None if args.no_official else args.jar_timeout)


if __name__ == "__main__":
    main()
