"""The `capeval` command, run as a user runs it: a subprocess with files on disk."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"


def capeval(*args: str, stdin: bytes | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "capeval.cli", *args], input=stdin,
                          capture_output=True)


def test_score_prints_a_table_and_the_signature():
    out = capeval("score", str(REFS), str(RESULTS))
    assert out.returncode == 0, out.stderr.decode()
    text = out.stdout.decode()
    assert "1000 images scored" in text
    for name in ("BLEU-1", "BLEU-4", "ROUGE-L", "CIDEr-D"):
        assert name in text
    assert "|nimg:1000|" in text and "tok:ptb-corenlp-3.4.1" in text


def test_score_json_and_per_image_csv(tmp_path):
    per_image = tmp_path / "per_image.csv"
    out = capeval("score", str(REFS), str(RESULTS), "--metrics", "bleu,cider_d", "--json",
                  "--per-image", str(per_image))
    assert out.returncode == 0, out.stderr.decode()
    report = json.loads(out.stdout)
    assert set(report["scores"]) == {"Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "CIDEr"}
    assert report["bleu_statistics"]["guess"][0] == report["bleu_statistics"]["testlen"]
    rows = list(csv.DictReader(per_image.open()))
    assert len(rows) == 1000 and set(rows[0]) == {"image_id", "BLEU-1", "BLEU-2", "BLEU-3",
                                                  "BLEU-4", "CIDEr-D"}
    mean = sum(float(r["CIDEr-D"]) for r in rows) / len(rows)
    assert mean == pytest.approx(report["scores"]["CIDEr"], rel=1e-12)


def test_per_image_json(tmp_path):
    per_image = tmp_path / "scores.json"
    assert capeval("score", str(REFS), str(RESULTS), "--per-image", str(per_image)
                   ).returncode == 0
    records = json.loads(per_image.read_text())
    assert records[0]["image_id"] == json.loads(REFS.read_text())["images"][0]["id"]


def test_bad_input_exits_2_and_names_the_file_and_the_fix(tmp_path):
    bad = tmp_path / "results.json"
    bad.write_text('[{"image_id": 1, "caption": 5}]')
    out = capeval("score", str(REFS), str(bad))
    assert out.returncode == 2
    err = out.stderr.decode()
    assert str(bad) in err and "results[0]" in err and "Fix:" in err


def test_missing_results_need_allow_missing(tmp_path):
    few = tmp_path / "few.json"
    few.write_text(json.dumps(json.loads(RESULTS.read_text())[:10]))
    out = capeval("score", str(REFS), str(few))
    err = out.stderr.decode()
    assert out.returncode == 2 and "or give --allow-missing to score only" in err
    assert "allow_missing=True" not in err  # the Python spelling is the library's
    out = capeval("score", str(REFS), str(few), "--allow-missing")
    assert out.returncode == 0 and "10 images scored" in out.stdout.decode()


def test_unknown_metric_is_bad_input():
    out = capeval("score", str(REFS), str(RESULTS), "--metrics", "bleu,spise")
    assert out.returncode == 2 and "spise" in out.stderr.decode()


def test_tokenize_reads_stdin_line_by_line():
    out = capeval("tokenize", stdin=b"A Dog runs.\nTwo cats, sleeping!\n\n")
    assert out.returncode == 0
    assert out.stdout.decode().split("\n") == ["a dog runs", "two cats sleeping", "", ""]


def test_tokenize_rejects_non_utf8():
    out = capeval("tokenize", stdin=b"caf\xe9\n")
    assert out.returncode == 2 and "UTF-8" in out.stderr.decode()


def test_help_explains_the_commands():
    out = capeval("score", "--help")
    assert out.returncode == 0
    text = out.stdout.decode()
    assert "--allow-missing" in text and "exit codes" in text and "examples:" in text


def test_score_ci_prints_an_interval_around_each_score():
    out = capeval("score", str(REFS), str(RESULTS), "--metrics", "bleu,cider_d", "--ci",
                  "--resamples", "200", "--json")
    assert out.returncode == 0, out.stderr.decode()
    report = json.loads(out.stdout)
    intervals = report["confidence_intervals"]
    assert intervals["resamples"] == 200 and intervals["seed"] == 12345
    for key in ("Bleu_4", "CIDEr"):
        ci = intervals["scores"][key]
        assert ci["lower"] < report["scores"][key] < ci["upper"]
    table = capeval("score", str(REFS), str(RESULTS), "--metrics", "cider_d", "--ci",
                    "--resamples", "200").stdout.decode()
    assert "CIDEr-D  0.5998  [" in table and "200 bootstrap resamples" in table


def test_compare_tests_each_system_against_the_first(tmp_path):
    results = json.loads(RESULTS.read_text())
    worse = tmp_path / "worse.json"
    # Every other caption loses its last two words.
    worse.write_text(json.dumps([
        {"image_id": r["image_id"],
         "caption": " ".join(r["caption"].split()[:-2]) if i % 2 else r["caption"]}
        for i, r in enumerate(results)]))
    out = capeval("compare", str(REFS), str(RESULTS), str(worse), "--metrics",
                  "bleu,rouge_l,cider_d", "--resamples", "300", "--json")
    assert out.returncode == 0, out.stderr.decode()
    comparison = json.loads(out.stdout)
    assert comparison["baseline"] == str(RESULTS) and comparison["resamples"] == 300
    for key in ("Bleu_4", "ROUGE_L", "CIDEr"):
        row = comparison["systems"][str(worse)][key]
        assert row["delta"] < 0 and row["p_value"] < 0.05, (key, row)
        assert "p_value" not in comparison["systems"][str(RESULTS)][key]
    table = capeval("compare", str(REFS), str(RESULTS), str(worse), "--metrics", "cider_d",
                    "--resamples", "300").stdout.decode()
    assert "vs baseline" in table and " *" in table and "300 paired resamples" in table


def test_compare_needs_two_results_and_the_same_images(tmp_path):
    out = capeval("compare", str(REFS), str(RESULTS))
    assert out.returncode == 2 and "two or more" in out.stderr.decode()
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps(json.loads(RESULTS.read_text())[:10]))
    out = capeval("compare", str(REFS), str(RESULTS), str(partial), "--metrics", "bleu")
    assert out.returncode == 2
    assert "partial.json" in out.stderr.decode() and "Fix" in out.stderr.decode()
    out = capeval("compare", "--help")
    assert out.returncode == 0 and "paired" in out.stdout.decode()
