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


@pytest.mark.slow
def test_long_caption_meteor_bench_runs_and_agrees_with_the_jar(coco_data_dir, java_available,
                                                                meteor):
    bench = BENCH.parent / "bench_meteor_long.py"
    out = subprocess.run([sys.executable, str(bench), "--lengths", "1000", "10000",
                          "--text", "real", "--jar-timeout", "300"], capture_output=True,
                         text=True, check=True)
    rows = re.findall(r"^\| (1,000|10,000) \| .* \| (\S+) \|$", out.stdout, re.MULTILINE)
    assert rows == [("1,000", "identical"), ("10,000", "identical")], out.stdout
    assert re.search(r"1,000 -> 10,000 characters: [\d.]+x for 10x the length", out.stdout)
