"""`capeval.Meteor`: where its resources come from, the cache compiled from them, and
captions that break the official wrapper (`|||`, tabs, line breaks, a decimal-comma
locale)."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import capeval
from capeval import meteor_resources
from capeval.meteor_resources import MeteorResources, MeteorResourcesError


def _tiny_resources(directory: Path) -> Path:
    """A few words of each resource, unpacked, as a directory of METEOR data."""
    files = {
        "nonbreaking/english.prefixes": "Mr\n",
        "function/english.words": "a\non\nthe\n",
        "synonym/english.synsets": "bike\n9\nbicycle\n9\n",
        "synonym/english.exceptions": "",
    }
    for name, text in files.items():
        (directory / name).parent.mkdir(parents=True, exist_ok=True)
        (directory / name).write_text(text, "utf-8")
    with gzip.open(directory / "paraphrase-en.gz", "wt", encoding="utf-8") as f:
        f.write("0.5\nman\nguy\n")
    return directory


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch) -> Path:
    """An empty cache directory, and no scorer remembered from earlier tests."""
    monkeypatch.setattr(meteor_resources, "_scorers", {})
    return tmp_path / "cache"


def test_unpacked_resources_in_a_directory(tmp_path, fresh_cache):
    data = _tiny_resources(tmp_path / "data")
    meteor = capeval.Meteor(data, cache_dir=fresh_cache, tokenize=False)
    assert meteor.resources.found_by == "the meteor data argument"
    result = meteor.score([["a guy on a bicycle"]], ["a man on a bike"])
    # Every word matched, in one chunk: no fragmentation penalty; the content words by
    # synonym (bike~bicycle, weight .8) and paraphrase (man~guy, .6), so precision =
    # recall = (.75 * (.8 + .6) + .25 * 3) / (.75 * 2 + .25 * 3) = 0.8.
    assert result.corpus["METEOR"] == pytest.approx(0.8, abs=1e-15)
    assert [p.name for p in fresh_cache.iterdir()] == [f"meteor-{meteor.checksum[:20]}.bin"]


def test_environment_variable_names_the_directory(tmp_path, fresh_cache, monkeypatch):
    data = _tiny_resources(tmp_path / "data")
    monkeypatch.setenv("CAPEVAL_METEOR_DATA", str(data))
    meteor = capeval.Meteor(cache_dir=fresh_cache)
    assert meteor.resources.found_by == "$CAPEVAL_METEOR_DATA"
    assert meteor.resources.paraphrases == data / "paraphrase-en.gz"


def test_missing_resources_say_how_to_get_them(tmp_path, monkeypatch):
    monkeypatch.delenv("CAPEVAL_METEOR_DATA", raising=False)
    monkeypatch.setattr(meteor_resources, "_pycocoevalcap_meteor_dir", lambda: None)
    with pytest.raises(MeteorResourcesError, match=r"pip install 'capeval\[meteor\]'"):
        capeval.Meteor()
    with pytest.raises(MeteorResourcesError, match=r"holds neither meteor-1\.5\.jar"):
        MeteorResources.find(tmp_path)
    (tmp_path / "meteor-1.5.jar").write_bytes(b"")
    with pytest.raises(MeteorResourcesError, match=r"no data/paraphrase-en\.gz"):
        MeteorResources.find(tmp_path)
    with pytest.raises(MeteorResourcesError, match="not a directory"):
        MeteorResources.find(tmp_path / "nowhere")
    # evaluate() and `capeval score` say the same, naming the way to leave METEOR out.
    with pytest.raises(MeteorResourcesError, match="--metrics bleu,rouge_l,cider_d"):
        capeval.evaluate({1: ["a dog"]}, {1: "a dog"})
    assert capeval.evaluate({1: ["a dog"]}, {1: "a dog"}, ["bleu"]).scores


def test_a_damaged_jar_is_a_clear_error(tmp_path, fresh_cache):
    (tmp_path / "meteor-1.5.jar").write_bytes(b"not a zip file")
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "paraphrase-en.gz").write_bytes(gzip.compress(b""))
    with pytest.raises(MeteorResourcesError, match="cannot read METEOR's resources"):
        capeval.Meteor(tmp_path, cache_dir=fresh_cache)


def test_the_cache_is_reused_and_a_damaged_one_rebuilt(tmp_path, fresh_cache, monkeypatch):
    data = _tiny_resources(tmp_path / "data")
    first = capeval.Meteor(data, cache_dir=fresh_cache, tokenize=False)
    expected = first.score([["a man on a bike"]], ["a guy on a bicycle"]).corpus
    [cache] = fresh_cache.iterdir()
    built = cache.stat().st_mtime_ns

    monkeypatch.setattr(meteor_resources, "_scorers", {})  # as in a new process
    capeval.Meteor(data, cache_dir=fresh_cache)
    assert cache.stat().st_mtime_ns == built  # mapped, not compiled again

    cache.write_bytes(cache.read_bytes()[:100])  # truncated
    monkeypatch.setattr(meteor_resources, "_scorers", {})
    again = capeval.Meteor(data, cache_dir=fresh_cache, tokenize=False)
    assert again.score([["a man on a bike"]], ["a guy on a bicycle"]).corpus == expected
    assert cache.stat().st_size > 100
    assert [p.name for p in fresh_cache.iterdir()] == [cache.name]  # no partial files left


def test_an_unwritable_cache_directory_is_a_clear_error(tmp_path, fresh_cache):
    data = _tiny_resources(tmp_path / "data")
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(MeteorResourcesError, match="CAPEVAL_CACHE_DIR"):
        capeval.Meteor(data, cache_dir=blocker / "cache")


def test_changed_resources_get_a_new_cache(tmp_path, fresh_cache):
    data = _tiny_resources(tmp_path / "data")
    before = capeval.Meteor(data, cache_dir=fresh_cache).checksum
    (data / "function" / "english.words").write_text("a\non\n", "utf-8")
    after = capeval.Meteor(data, cache_dir=fresh_cache).checksum
    assert before != after
    assert len(list(fresh_cache.iterdir())) == 2


# --- captions that break the official wrapper -------------------------------------------

REFS = [["a man riding a bike on a street", "a person on a bicycle"],
        ["two dogs play in the grass", "dogs running on a lawn"]]
HYPS = ["a man rides a bicycle down the street", "two dogs running in a field"]


def _per_image(meteor, refs, hyps):
    return meteor.score(refs, hyps).per_image["METEOR"]


@pytest.fixture(scope="module")
def meteor_raw(meteor) -> capeval.Meteor:
    """METEOR on captions as they are (`--no-tokenize`): the PTB tokenizer would make
    "|||" into "| | |", which the official wrapper passes through unharmed."""
    return capeval.Meteor(tokenize=False)


def test_triple_bars_in_a_reference_do_not_shift_other_images(meteor_raw):
    plain = _per_image(meteor_raw, REFS, HYPS)
    barred = _per_image(meteor_raw, [[REFS[0][0] + " ||| x", REFS[0][1]], REFS[1]], HYPS)
    assert barred[1] == plain[1]  # the wrapper would read "x" as the next reference
    assert barred[0] != plain[0]  # "|||" and "x" are words of the reference here


def test_triple_bars_in_a_hypothesis_are_dropped_as_the_wrapper_does(meteor_raw):
    assert (_per_image(meteor_raw, REFS, ["a man rides a bicycle ||| down the street", HYPS[1]])
            == _per_image(meteor_raw, REFS, HYPS))


def test_tabs_and_line_breaks_are_spaces(meteor, meteor_raw):
    # Untokenized, as `--no-tokenize` passes captions: the wrapper would end the line.
    broken = ["a man rides\na bicycle\tdown the street", "two dogs\r\nrunning in a field"]
    assert _per_image(meteor_raw, REFS, broken) == _per_image(meteor_raw, REFS, HYPS)
    assert _per_image(meteor, REFS, broken) == _per_image(meteor, REFS, HYPS)


def test_a_decimal_comma_locale_changes_nothing(meteor, tmp_path):
    """The official wrapper crashes under a locale that writes 0,5 for 0.5."""
    locales = tmp_path / "locales"
    locales.mkdir()
    made = subprocess.run(["localedef", "-i", "de_DE", "-f", "UTF-8",
                           str(locales / "de_DE.UTF-8")], capture_output=True)
    if made.returncode not in (0, 1) or not (locales / "de_DE.UTF-8").exists():
        pytest.skip(f"cannot build the de_DE locale here: {made.stderr.decode()[-200:]}")
    script = (
        "import json, locale, sys\n"
        "locale.setlocale(locale.LC_ALL, '')\n"
        "assert locale.localeconv()['decimal_point'] == ',', locale.localeconv()\n"
        "import capeval\n"
        "refs, hyps = json.loads(sys.argv[1])\n"
        "print(json.dumps(capeval.Meteor().score(refs, hyps).per_image['METEOR']))\n"
    )
    env = {**os.environ, "LOCPATH": str(locales), "LC_ALL": "de_DE.UTF-8", "LANG": "de_DE.UTF-8"}
    out = subprocess.run([sys.executable, "-c", script, json.dumps([REFS, HYPS])], env=env,
                         capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == _per_image(meteor, REFS, HYPS)


def test_score_cli_reports_all_seven_official_metrics(tmp_path):
    examples = Path(__file__).resolve().parents[1] / "examples"
    out = subprocess.run(
        [sys.executable, "-m", "capeval.cli", "score",
         str(examples / "captions_val2014_fakecap1000_refs.json"),
         str(examples / "results_val2014_fakecap1000.json"), "--json"],
        capture_output=True, text=True, check=True)
    scores = json.loads(out.stdout)["scores"]
    assert list(scores) == ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L",
                            "CIDEr"]
    assert scores["METEOR"] == 0.19525467177780284  # the official demo's value


def test_score_cli_without_resources_exits_2_saying_how_to_get_them(tmp_path):
    examples = Path(__file__).resolve().parents[1] / "examples"
    out = subprocess.run(
        [sys.executable, "-m", "capeval.cli", "score",
         str(examples / "captions_val2014_fakecap1000_refs.json"),
         str(examples / "results_val2014_fakecap1000.json")],
        capture_output=True, text=True, env={**os.environ, "CAPEVAL_METEOR_DATA": str(tmp_path)})
    assert out.returncode == 2
    assert str(tmp_path) in out.stderr and "pip install 'capeval[meteor]'" in out.stderr
    assert "Traceback" not in out.stderr
