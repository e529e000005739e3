"""The server load test runs at tiny sizes against the real server, with no errors.

The figures themselves are not asserted (they are the benchmark's, recorded in
docs/benchmarks.md); this keeps the script working, and the second test keeps the
server answering more concurrent requests than it has worker threads and database
connections (40 + 20), which once deadlocked it for 30 s at a time.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from prerequisites import missing

BENCH = Path(__file__).resolve().parents[1] / "benches" / "bench_server_load.py"
ROW = r"\| {phase} \| {kind} \| [\d,]+ \| 0 \| "


def run_bench(data: Path, *args: str) -> str:
    out = subprocess.run([sys.executable, str(BENCH), "--data", str(data), "--backend", "sqlite",
                          *args], capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


@pytest.mark.slow
@pytest.mark.parametrize("client", ["python", "wrk"])
def test_bench_server_load_tiny(coco_data_dir, client):
    if client == "wrk" and not shutil.which("wrk"):
        missing("wrk is not installed (apt-get install wrk)")
    text = run_bench(coco_data_dir, "--readers", "5", "--requests-per-reader", "4",
                     "--wrk-seconds", "1", "--readers-client", client,
                     "--submissions", "2", "--published", "2", "--images", "50")
    assert "| phase | request | n | errors | req/s | p50 ms | p90 ms | p95 ms | p99 ms |" in text
    for phase, kind in [("floor", r"constant dict \(JSON\)"),
                        ("JSON readers alone", "leaderboard JSON"),
                        ("HTML readers alone", "leaderboard HTML"),
                        ("readers \\+ uploads", "leaderboard JSON"),
                        ("readers \\+ uploads", r"upload \(POST submissions\)"),
                        ("readers \\+ uploads", r"publish \(POST publication\)")]:
        assert re.search(ROW.format(phase=phase, kind=kind), text), (phase, kind, text)
    if client == "python":  # 5 readers x 4 requests
        assert "| JSON readers alone | leaderboard JSON | 20 | 0 |" in text, text
    assert "submissions: 2 of 2 scored" in text, text
    assert re.search(r"\| sqlite \| leaderboard JSON \| \d+ \| [\d.]+ \| \d+ \| [\d.]+ \|",
                     text), text  # each server's figures as ratios to the floor
    assert "leaderboard at the end: 2 entries" in text, text
    assert "total errors: 0;" in text, text


@pytest.mark.slow
def test_bench_server_more_readers_than_threads_and_connections(coco_data_dir):
    text = run_bench(coco_data_dir, "--readers", "80", "--requests-per-reader", "3",
                     "--submissions", "1", "--published", "1", "--images", "50",
                     "--no-baseline")
    assert re.search(ROW.format(phase="readers \\+ uploads", kind="leaderboard JSON"), text), text
    assert "total errors: 0;" in text, text
