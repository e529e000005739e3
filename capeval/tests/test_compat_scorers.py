"""capeval.compat at the scorer level, against pycocoevalcap itself.

The flow of a typical captioning repository (gts/res dicts of `[{'caption': ...}]`,
`PTBTokenizer().tokenize` both, a loop over `(scorer, method)` pairs calling
`compute_score`) runs through the official package (Java for the tokenizer and METEOR)
and through `capeval.compat`; every corpus and per-image value must agree within 1e-12,
with the same types. Then self-critical training's `CiderD` with document-frequency
tables, and `capeval cider-df`.
"""

from __future__ import annotations

import contextlib
import io as stdio
import pickle
from pathlib import Path

import numpy as np
import pytest

import capeval
from capeval import compat
from capeval.cli import main as cli_main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FAKECAP_REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
FAKECAP_RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"

BLEU_KEYS = ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4"]


def repository_flow(library, refs: dict, results: dict, ids: list) -> tuple[dict, dict, dict]:
    """What captioning code does with pycocoevalcap's scorers, with `library`'s classes:
    (tokenized gts, tokenized res, {method: (score, scores)})."""
    gts = {i: [{"caption": c} for c in refs[i]] for i in ids}
    res = {i: [{"caption": results[i]}] for i in ids}
    tokenizer = library.PTBTokenizer()
    gts, res = tokenizer.tokenize(gts), tokenizer.tokenize(res)
    scorers = [(library.Bleu(4), BLEU_KEYS), (library.Meteor(), "METEOR"),
               (library.Rouge(), "ROUGE_L"), (library.Cider(), "CIDEr")]
    out = {}
    for scorer, method in scorers:
        if isinstance(method, list):
            out[scorer.method()] = scorer.compute_score(gts, res, verbose=0)
        else:
            out[scorer.method()] = scorer.compute_score(gts, res)
    return gts, res, out


def official_library():
    """pycocoevalcap's modules under the names the flow uses."""
    from types import SimpleNamespace

    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.meteor.meteor import Meteor
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    return SimpleNamespace(PTBTokenizer=PTBTokenizer, Bleu=Bleu, Meteor=Meteor, Rouge=Rouge,
                           Cider=Cider)


def assert_same(ours, theirs, what: str) -> None:
    """Equal within 1e-12 and of the same types, all the way down."""
    assert type(ours) is type(theirs), f"{what}: {type(ours).__name__} vs {type(theirs).__name__}"
    if isinstance(theirs, np.ndarray):
        assert ours.dtype == theirs.dtype and ours.shape == theirs.shape, what
        assert {type(x) for x in ours} == {type(x) for x in theirs}, what
        assert np.max(np.abs(ours - theirs), initial=0.0) <= 1e-12, what
    elif isinstance(theirs, list):
        assert len(ours) == len(theirs), what
        for k, (a, b) in enumerate(zip(ours, theirs, strict=True)):
            assert_same(a, b, f"{what}[{k}]")
    else:
        assert abs(ours - theirs) <= 1e-12, f"{what}: {ours!r} vs {theirs!r}"


def both_flows(refs_path: Path, results_path: Path) -> tuple[tuple, tuple]:
    refs, results = capeval.load_references(refs_path), capeval.load_results(results_path)
    ids = list(results)  # the results' images, in results order: what scripts score
    with contextlib.redirect_stdout(stdio.StringIO()):  # the jar's progress lines
        theirs = repository_flow(official_library(), refs, results, ids)
    ours = repository_flow(compat, refs, results, ids)
    return ours, theirs


def check_flows(ours: tuple, theirs: tuple) -> None:
    (gts, res, scores), (official_gts, official_res, official_scores) = ours, theirs
    assert list(gts) == list(official_gts) and gts == official_gts
    assert list(res) == list(official_res) and res == official_res
    assert list(scores) == list(official_scores) == ["Bleu", "METEOR", "Rouge", "CIDEr"]
    for method, (score, per_image) in official_scores.items():
        assert_same(scores[method][0], score, f"{method} corpus")
        assert_same(scores[method][1], per_image, f"{method} per image")


@pytest.mark.usefixtures("java_available", "meteor")
@pytest.mark.slow
def test_scorer_flow_equals_pycocoevalcaps_on_fakecap1000(coco_data_dir):
    ours, theirs = both_flows(coco_data_dir / "captions_val2014.json",
                              coco_data_dir / "results_val2014_fakecap1000.json")
    check_flows(ours, theirs)
    # The published demo numbers, as a check that the flow scored what it should.
    assert ours[2]["CIDEr"][0] == pytest.approx(0.5997905185184199, abs=1e-12)


@pytest.mark.slow
@pytest.mark.usefixtures("java_available", "meteor")
def test_scorer_flow_equals_pycocoevalcaps_on_heldout_human(coco_data_dir):
    ours, theirs = both_flows(coco_data_dir / "captions_val2014_refs4.json",
                              coco_data_dir / "results_val2014_heldout_human.json")
    assert len(ours[0]) == 40504
    check_flows(ours, theirs)


# --- the scorers' interface ------------------------------------------------------------


GTS = {1: ["a man rides a horse", "a person on a horse"], 2: ["two cats sleep on a bed"],
       3: ["a plate of food", "food on a plate"]}
RES = {1: ["a man on a horse"], 2: ["a cat on a bed"], 3: ["a plate"]}


def test_method_names_are_the_official_ones():
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.rouge.rouge import Rouge

    for ours, theirs in [(compat.Bleu(4), Bleu(4)), (compat.Rouge(), Rouge()),
                         (compat.Cider(), Cider())]:
        assert ours.method() == theirs.method()
    assert compat.CiderD().method() == "CIDEr-D"


def test_bleu_n_and_verbose_as_pycocoevalcap(capsys):
    from pycocoevalcap.bleu.bleu import Bleu

    for n in (1, 2, 3):
        assert compat.Bleu(n).compute_score(GTS, RES, verbose=0) == (
            Bleu(n).compute_score(GTS, RES, verbose=0))
    compat.Bleu(4).compute_score(GTS, RES)  # verbose=1 by default, as the official
    ours = capsys.readouterr().out
    Bleu(4).compute_score(GTS, RES)
    assert ours == capsys.readouterr().out != ""
    with pytest.raises(ValueError, match="BLEU-1 to BLEU-4"):
        compat.Bleu(5)


def test_cider_sigma_as_pycocoevalcap():
    from pycocoevalcap.cider.cider import Cider

    score, scores = compat.Cider(sigma=3.0).compute_score(GTS, RES)
    official_score, official_scores = Cider(sigma=3.0).compute_score(GTS, RES)
    assert_same(score, official_score, "corpus")
    assert_same(scores, official_scores, "per image")
    assert score != compat.Cider().compute_score(GTS, RES)[0]


def test_tokenizer_keeps_key_order_and_drops_images_without_captions():
    tokens = compat.PTBTokenizer().tokenize(
        {"b": [{"caption": "A dog.", "id": 7}], "a": [], 3: [{"caption": "Two\ncats!"}]})
    assert list(tokens) == ["b", 3] and tokens == {"b": ["a dog"], 3: ["two cats"]}


@pytest.mark.parametrize(("call", "error", "match"), [
    (lambda: compat.Rouge().compute_score(GTS, {**RES, 3: "a plate"}), TypeError,
     r"res\[3\] is a str, not a list of one caption"),
    (lambda: compat.Rouge().compute_score(GTS, {**RES, 3: []}), ValueError,
     r"res\[3\] must be a list of exactly one caption, not 0 captions"),
    (lambda: compat.Bleu().compute_score(GTS, {1: ["x"]}), ValueError,
     r"same images: 2 only in gts \(first: \[2, 3\]\)"),
    (lambda: compat.Cider().compute_score({**GTS, 2: "two cats"}, RES), TypeError,
     r"gts\[2\] is a str, not a list of reference captions"),
    (lambda: compat.Cider().compute_score({}, {}), ValueError, "nothing to score"),
    (lambda: compat.PTBTokenizer().tokenize({1: "a dog"}), TypeError,
     r"captions_for_image\[1\] is a str, not a list of \{'caption': \.\.\.\} dicts"),
    (lambda: compat.PTBTokenizer().tokenize({1: [{"text": "a dog"}]}), TypeError,
     r"captions_for_image\[1\]\[0\] needs a str 'caption': its 'caption' is None"),
    (lambda: compat.Cider(n=3), ValueError, "n=4"),
])
def test_misuse_gets_a_one_line_error(call, error, match):
    with pytest.raises(error, match=match) as raised:
        call()
    assert "\n" not in str(raised.value)


# --- CiderD of self-critical training, document-frequency tables ----------------------


@pytest.fixture(scope="module")
def fakecap():
    """The demo's 1,000 images: references and results."""
    return capeval.load_references(FAKECAP_REFS), capeval.load_results(FAKECAP_RESULTS)


def _tokenized(refs: dict, results: dict) -> tuple[dict, dict]:
    ids = list(refs)
    tokens = iter(capeval.tokenize([c for i in ids for c in refs[i]]))
    gts = {i: [next(tokens) for _ in refs[i]] for i in ids}
    hyps = dict(zip(ids, capeval.tokenize([results[i] for i in ids]), strict=True))
    return gts, hyps


def test_table_written_by_the_cli_is_what_the_official_cider_counts(fakecap, tmp_path):
    """`capeval cider-df` writes the official document frequencies of the references:
    the official CiderScorer computes the same table from the same (tokenized) refs."""
    from pycocoevalcap.cider.cider_scorer import CiderScorer

    refs, results = fakecap
    out = tmp_path / "df.p"
    err = stdio.StringIO()
    with contextlib.redirect_stderr(err):
        assert cli_main(["cider-df", str(FAKECAP_REFS), str(out)]) == 0
    assert "counting the n-grams of 1000 images" in err.getvalue()
    with out.open("rb") as f:
        table = pickle.load(f)
    gts, hyps = _tokenized(refs, results)
    official = CiderScorer()
    for i in gts:
        official += (hyps[i], gts[i])
    official.compute_doc_freq()
    assert table["ref_len"] == len(official.crefs) == 1000
    assert type(table["document_frequency"]) is type(official.document_frequency)
    assert table["document_frequency"] == official.document_frequency


def test_official_cider_with_a_loaded_table_equals_compat_ciderd(fakecap, tmp_path):
    """The pickle drives the official arithmetic (its CiderScorer with the table in place
    of the df it would count) to the same values as capeval's CiderD with the table."""
    from pycocoevalcap.cider.cider_scorer import CiderScorer

    refs, results = fakecap
    gts, hyps = _tokenized(refs, results)
    path = tmp_path / "df.p"
    capeval.CiderD(gts, tokenize=False).save_document_frequencies(path)
    with path.open("rb") as f:
        table = pickle.load(f)
    official = CiderScorer()
    for i in gts:
        official += (hyps[i], gts[i])
    official.document_frequency = table["document_frequency"]  # instead of compute_doc_freq
    official_scores = np.array(official.compute_cider())

    res = [{"image_id": i, "caption": [hyps[i]]} for i in gts]
    score, scores = compat.CiderD(df=str(path)).compute_score(gts, res)
    assert_same(scores, official_scores, "per image")
    assert_same(score, np.mean(official_scores), "corpus")
    # With the table of exactly these references, that is pycocoevalcap's Cider.
    from pycocoevalcap.cider.cider import Cider

    official_score, per_image = Cider().compute_score(gts, {i: [hyps[i]] for i in gts})
    assert_same(scores, per_image, "Cider per image")
    assert_same(score, official_score, "Cider corpus")


def test_ciderd_corpus_mode_counts_one_document_per_res_entry():
    """Self-critical code scores several samples per image against one gts entry each;
    with df="corpus" every entry of `res` is a document, duplicates included, as the
    official CiderScorer gets them one `+=` per entry."""
    from pycocoevalcap.cider.cider_scorer import CiderScorer

    res = [{"image_id": 1, "caption": ["a man on a horse"]},
           {"image_id": 1, "caption": ["a man rides"]},
           {"image_id": 2, "caption": ["a cat on a bed"]},
           {"image_id": 3, "caption": ["food"]}]
    score, scores = compat.CiderD().compute_score(GTS, res)
    official = CiderScorer()
    for entry in res:
        official += (entry["caption"][0], GTS[entry["image_id"]])
    official_score, official_scores = official.compute_score()
    assert_same(scores, official_scores, "per entry")
    assert_same(score, official_score, "corpus")


def test_ciderd_accepts_tables_of_vocabulary_ids_and_legacy_names(tmp_path, monkeypatch):
    """Tables of self-critical.pytorch's `-idxs.p` kind: n-grams of vocabulary ids (as
    strings there; integers are read as such too), captions written as id strings."""
    gts = {0: ["5 9 2 0", "5 7 0"], 1: ["3 9 0"]}
    res = [{"image_id": 0, "caption": ["5 9 0"]}, {"image_id": 1, "caption": ["3 0"]}]
    counted = capeval.CiderD(gts, tokenize=False).document_frequencies
    ngrams, counts = counted.entries()
    as_ints = {tuple(int(t) for t in g): c for g, c in zip(ngrams, counts, strict=True)}
    (tmp_path / "data").mkdir()
    with (tmp_path / "data" / "toy-idxs.p").open("wb") as f:
        pickle.dump({"document_frequency": as_ints, "ref_len": 2}, f, protocol=2)
    monkeypatch.chdir(tmp_path)
    from_ints = compat.CiderD(df="toy-idxs").compute_score(gts, res)  # data/toy-idxs.p
    from_corpus = compat.CiderD().compute_score(gts, res)
    assert from_ints[1].tolist() == from_corpus[1].tolist()
    assert from_ints[1][0] > 0


def test_ciderd_refuses_a_pickle_that_would_run_code(tmp_path):
    class Payload:
        def __reduce__(self):
            return (print, ("this ran",))

    path = tmp_path / "evil.p"
    path.write_bytes(pickle.dumps({"document_frequency": Payload(), "ref_len": 1}))
    with pytest.raises(ValueError, match=r"builtins\.print object.*not loaded"):
        compat.CiderD(df=str(path))
