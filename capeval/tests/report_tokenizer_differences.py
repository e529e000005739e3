"""Measure capeval.tokenize against the official tokenizer; refresh the allow-list and docs.

    python capeval/tests/report_tokenizer_differences.py            # print the report
    python capeval/tests/report_tokenizer_differences.py --write    # and rewrite
        capeval/tests/data/tokenizer_known_differences.json and the generated section of
        docs/tokenizer-differences.md
    ... --coco-data DIR    # also measure the COCO results files and val2014 references

Needs Java and pycocoevalcap (the oracle) and an importable capeval. The hard corpus is
tokenized as the differential test does it (one fenced segment, see
oracle.fence_segments), so the allow-list written here is exactly what
test_tokenizer_differential.py compares against.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import sys
import time
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from hard_captions import hard_captions  # noqa: E402
from oracle import fence_segments, official_tokenize  # noqa: E402

REPO_ROOT = HERE.parents[1]
KNOWN_DIFFERENCES = HERE / "data" / "tokenizer_known_differences.json"
DOC = REPO_ROOT / "docs" / "tokenizer-differences.md"
BEGIN, END = "<!-- generated:begin -->", "<!-- generated:end -->"
HARD_CORPUS_SIZE = 24000
RESULTS_FILES = [
    "results_val2014_fakecap1000.json",
    "results_val2014_heldout_human.json",
    "results_val2014_mismatched.json",
]


def _md(text: str, width: int = 120) -> str:
    """A caption as a Markdown table cell: repr (shows invisible characters), escaped."""
    r = repr(text)
    if len(r) > width:
        r = r[:width] + f"… ({len(text)} chars)"
    r = r.replace("|", "\\|")
    longest = max((len(run) for run in re.findall("`+", r)), default=0)
    fence = "`" * (longest + 1)
    return f"{fence} {r} {fence}" if longest else f"`{r}`"


def measure(coco_data: Path | None) -> tuple[str, list[dict]]:
    from capeval import tokenize

    corpus = hard_captions(HARD_CORPUS_SIZE)
    segments = {"hard": [c for _, c in corpus]}
    if coco_data is not None:
        for name in RESULTS_FILES:
            segments[name] = [r["caption"] for r in json.loads((coco_data / name).read_text())]
    batch, where = fence_segments(segments)

    t0 = time.perf_counter()
    theirs = official_tokenize(batch)
    t_official = time.perf_counter() - t0
    t0 = time.perf_counter()
    ours = tokenize(batch)
    t_ours = time.perf_counter() - t0

    s = where["hard"]
    rows = [
        {"category": cat, "caption": cap, "ours": o, "official": r}
        for (cat, cap), o, r in zip(corpus, ours[s], theirs[s], strict=True)
        if o != r
    ]
    rows.sort(key=lambda d: (d["category"], d["caption"], d["ours"], d["official"]))
    sizes = Counter(cat for cat, _ in corpus)
    bad = Counter(d["category"] for d in rows)

    out = [
        f"Hard corpus: `hard_captions({HARD_CORPUS_SIZE}, seed=0)`, "
        f"{len(corpus) - len(rows)} of {len(corpus)} identical "
        f"({1 - len(rows) / len(corpus):.3%}); {len(rows)} differ.",
        "",
        f"One batch of {len(batch)} captions: official tokenizer {t_official:.1f} s "
        f"(including JVM start-up), capeval {t_ours:.2f} s "
        f"({os.cpu_count()} CPUs, {datetime.date.today().isoformat()}).",
        "",
        "| category | captions | differ | identical |",
        "| --- | ---: | ---: | ---: |",
    ]
    for cat in sorted(sizes):
        out.append(f"| {cat} | {sizes[cat]} | {bad[cat]} | "
                   f"{1 - bad[cat] / sizes[cat]:.2%} |")
    out.append(f"| **total** | {len(corpus)} | {len(rows)} | {1 - len(rows) / len(corpus):.3%} |")

    if coco_data is not None:
        out += ["", "| COCO file | captions | differ |", "| --- | ---: | ---: |"]
        for name in RESULTS_FILES:
            s = where[name]
            n = sum(o != r for o, r in zip(ours[s], theirs[s], strict=True))
            out.append(f"| {name} | {s.stop - s.start} | {n} |")
        refs = [a["caption"] for a in
                json.loads((coco_data / "captions_val2014.json").read_text())["annotations"]]
        n = sum(o != r for o, r in zip(tokenize(refs), official_tokenize(refs), strict=True))
        out.append(f"| captions_val2014.json (references) | {len(refs)} | {n} |")

    out += ["", "Every difference on the hard corpus (captions shown as Python reprs):", "",
            "| category | caption | capeval | official |", "| --- | --- | --- | --- |"]
    out += [f"| {d['category']} | {_md(d['caption'])} | {_md(d['ours'])} | "
            f"{_md(d['official'])} |" for d in rows]
    if not rows:
        out.append("| (none) | | | |")
    return "\n".join(out), rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--write", action="store_true",
                        help="rewrite the allow-list and the generated section of the doc")
    parser.add_argument("--coco-data", type=Path, default=None,
                        help="folder with the COCO val2014 files, to measure them too")
    args = parser.parse_args(argv)

    report, rows = measure(args.coco_data)
    print(report)
    if args.write:
        KNOWN_DIFFERENCES.parent.mkdir(parents=True, exist_ok=True)
        KNOWN_DIFFERENCES.write_text(json.dumps(rows, indent=1, ensure_ascii=True) + "\n")
        doc = DOC.read_text()
        if BEGIN not in doc or END not in doc:
            raise SystemExit(f"{DOC} lacks the {BEGIN} ... {END} markers")
        head, rest = doc.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        DOC.write_text(f"{head}{BEGIN}\n{report}\n{END}{tail}")
        print(f"\nwrote {KNOWN_DIFFERENCES} ({len(rows)} entries) and {DOC}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
