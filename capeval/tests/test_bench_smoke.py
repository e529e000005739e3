"""The side-by-side benchmark runs (quick mode) and its scores agree with the official tool.

The timing itself is not asserted (that is the benchmark's job, recorded in
docs/benchmarks.md); this keeps the script working and honest in CI.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benches" / "bench_evaluate.py"


@pytest.mark.slow
def test_bench_quick_runs_and_agrees(coco_data_dir, java_available):
    out = subprocess.run([sys.executable, str(BENCH), "--quick"], capture_output=True,
                         text=True, check=True)
    text = out.stdout
    row = r"\| tokenize \+ BLEU \+ ROUGE-L \+ CIDEr-D \| [\d.]+ s \| [\d.]+ s \| \d+x faster"
    assert re.search(row, text), text
    difference = float(re.search(r"largest corpus-score difference: (\S+)", text).group(1))
    assert difference <= 1e-12
    assert re.search(r"batches of 5000 hypotheses: [\d.]+ batches/s", text)


@pytest.mark.slow
def test_meteor_bench_quick_runs_and_agrees(coco_data_dir, java_available, meteor):
    bench = BENCH.parent / "bench_meteor.py"
    out = subprocess.run([sys.executable, str(bench), "--quick"], capture_output=True,
                         text=True, check=True)
    text = out.stdout
    assert re.search(r"\| METEOR, start-up included \| [\d.]+ s \| [\d.]+ s \| \d+x faster",
                     text), text
    assert float(re.search(r"difference (\S+)", text).group(1)) <= 1e-12
    assert float(re.search(r"largest per-image difference: (\S+)", text).group(1)) <= 1e-12
