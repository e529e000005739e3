"""SPICE's setup: finding Java and the jars, fetching them, and the one-line errors when
something is missing (no SPICE run here: test_spice_differential.py runs the jar)."""

from __future__ import annotations

import functools
import hashlib
import http.server
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from prerequisites import missing

import capeval
from capeval import compat, spice_resources
from capeval.spice import Spice, memory_bytes
from capeval.spice_resources import JARS, Java, SpiceResources, SpiceUnavailableError, java_major

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"


@pytest.mark.parametrize(("text", "major"), [
    ('openjdk version "17.0.15" 2025-04-15', 17),
    ('java version "1.8.0_292"', 8),
    ('openjdk version "21" 2023-09-19', 21),
    ('java version "1.7.0_80"', 7),
    ("no version here", None),
])
def test_java_versions_are_read_as_java_prints_them(text, major):
    assert java_major(text) == major


def test_memory_sizes_are_read_as_java_reads_them():
    assert memory_bytes("8G") == 8 << 30
    assert memory_bytes("6000m") == 6000 << 20
    with pytest.raises(ValueError, match=r"e\.g\. 8G"):
        memory_bytes("eight gigs")


def test_no_java_is_one_line_with_the_fix(monkeypatch):
    monkeypatch.delenv("JAVA_HOME", raising=False)
    monkeypatch.setenv("PATH", "")
    with pytest.raises(SpiceUnavailableError, match="found no java") as raised:
        Java.find()
    assert "Fix: install Java 8 or newer" in str(raised.value)
    assert "\n" not in str(raised.value)


def test_a_java_too_old_is_refused(tmp_path, monkeypatch):
    # A stand-in `java` that answers -version as Java 7 does.
    home = tmp_path / "jdk7"
    (home / "bin").mkdir(parents=True)
    java = home / "bin" / "java"
    java.write_text("#!/bin/sh\necho 'java version \"1.7.0_80\"' >&2\n")
    java.chmod(0o755)
    monkeypatch.setenv("JAVA_HOME", str(home))
    with pytest.raises(SpiceUnavailableError, match=r"Java 7; SPICE 1\.0 needs Java 8"):
        Java.find()


def test_java_9_and_later_get_the_packages_opened():
    assert Java(Path("java"), 8).flags() == []
    flags = Java(Path("java"), 17).flags()
    assert "--add-opens=java.base/java.lang=ALL-UNNAMED" in flags and len(flags) == 6


def _spice_jar() -> Path:
    directory = spice_resources._pycocoevalcap_spice_dir()
    if directory is None or not (directory / spice_resources.SPICE_JAR).is_file():
        pytest.skip("pycocoevalcap's spice-1.0.jar is not installed")
    return directory / spice_resources.SPICE_JAR


def test_missing_corenlp_jars_say_to_fetch_them(tmp_path, monkeypatch):
    data = tmp_path / "spice"
    (data / "lib").mkdir(parents=True)
    (data / spice_resources.SPICE_JAR).symlink_to(_spice_jar())
    monkeypatch.setenv("CAPEVAL_SPICE_JARS", str(tmp_path / "empty"))
    found = SpiceResources.find(data)
    with pytest.raises(SpiceUnavailableError, match="capeval fetch spice") as raised:
        found.classpath(Java(Path("java"), 17))
    assert "stanford-corenlp-3.6.0-models.jar" in str(raised.value)
    assert "nashorn-core-15.4.jar" in str(raised.value)
    # Java 8 has its own JavaScript engine: Nashorn is not asked for.
    with pytest.raises(SpiceUnavailableError) as raised:
        found.classpath(Java(Path("java"), 8))
    assert "nashorn" not in str(raised.value)


def test_a_directory_without_the_jar_is_refused(tmp_path):
    with pytest.raises(SpiceUnavailableError, match=r"holds no spice-1\.0\.jar") as raised:
        SpiceResources.find(tmp_path)
    assert "capeval fetch spice" in str(raised.value)


def test_a_heap_larger_than_the_machine_is_refused_before_java_starts(monkeypatch):
    with pytest.raises(SpiceUnavailableError, match="this machine has") as raised:
        Spice(memory="100000G")
    assert "--spice-memory 4G" in str(raised.value)


def _serve(directory: Path):
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(directory))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


def test_fetch_refuses_a_download_whose_checksum_is_wrong(tmp_path, monkeypatch):
    mirror = tmp_path / "mirror"
    first = JARS[0]
    where = mirror / first.url("").lstrip("/")
    where.parent.mkdir(parents=True)
    where.write_bytes(b"not the CoreNLP jar")
    server = _serve(mirror)
    try:
        monkeypatch.setenv("CAPEVAL_MAVEN_URL", f"http://127.0.0.1:{server.server_port}")
        target = tmp_path / "jars"
        with pytest.raises(SpiceUnavailableError, match="SHA-256") as raised:
            spice_resources.fetch(target, progress=lambda line: None)
        assert hashlib.sha256(b"not the CoreNLP jar").hexdigest() in str(raised.value)
        assert list(target.iterdir()) == []  # nothing half-written is left
    finally:
        server.shutdown()


def test_fetch_from_an_unreachable_mirror_names_the_url_and_the_fix(tmp_path, monkeypatch):
    monkeypatch.setenv("CAPEVAL_MAVEN_URL", "http://127.0.0.1:9")
    with pytest.raises(SpiceUnavailableError, match=r"cannot download http://127\.0\.0\.1:9/"):
        spice_resources.fetch(tmp_path, progress=lambda line: None)


def test_fetch_keeps_intact_jars_and_downloads_nothing(tmp_path, monkeypatch):
    have = spice_resources.jars_directory()
    if not all((have / j.name).is_file() for j in JARS):
        missing(f"SPICE's jars are not fetched into {have} (capeval fetch spice)")
    for jar in JARS:
        (tmp_path / jar.name).symlink_to(have / jar.name)
    monkeypatch.setenv("CAPEVAL_MAVEN_URL", "http://127.0.0.1:9")  # nothing is reachable
    lines: list[str] = []
    spice_resources.fetch(tmp_path, progress=lines.append)
    assert lines == [f"{j.name}: already there" for j in JARS]


def _without_java() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "JAVA_HOME"}
    env["PATH"] = ""
    return env


def test_score_without_spice_available_still_scores_the_rest():
    out = subprocess.run([sys.executable, "-m", "capeval.cli", "score", str(REFS), str(RESULTS),
                          "--metrics", "bleu,spice", "--json"], capture_output=True, text=True,
                         env=_without_java())
    assert out.returncode == 0, out.stderr
    assert "warning: SPICE not scored" in out.stderr and "found no java" in out.stderr
    assert list(json.loads(out.stdout)["scores"]) == ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4"]
    alone = subprocess.run([sys.executable, "-m", "capeval.cli", "score", str(REFS),
                            str(RESULTS), "--metrics", "spice"], capture_output=True, text=True,
                           env=_without_java())
    assert alone.returncode == 2 and "SPICE not scored" in alone.stderr


def test_the_api_raises_when_spice_cannot_run(monkeypatch):
    monkeypatch.delenv("JAVA_HOME", raising=False)
    monkeypatch.setenv("PATH", "")
    with pytest.raises(SpiceUnavailableError, match="found no java"):
        capeval.evaluate(REFS, RESULTS, ["bleu", "spice"])
    with pytest.raises(SpiceUnavailableError, match="found no java"):
        compat.Spice()
    # COCOEvalCap's default is every metric the official computes that can run here.
    assert compat.COCOEvalCap(str(REFS), str(RESULTS), verbose=False).metrics == [
        "bleu", "meteor", "rouge_l", "cider_d"]
