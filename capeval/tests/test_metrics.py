"""Metrics on small hand-computed cases, and properties that must hold on any input."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import capeval
from capeval import Bleu, CiderD, RougeL

# Already-tokenized captions: these tests check the arithmetic, not the tokenizer.
PRE = {"tokenize": False}

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
FAKECAP_REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
FAKECAP_RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"


def test_bleu_hand_computed():
    # Clipped matches by order: 5/6, 4/5, 3/4, 2/3; equal lengths (ratio just below 1
    # because of the official smoothing constants, so the brevity penalty is ~1 - 2e-10).
    score = Bleu(**PRE).score([["the cat sat on the mat"]], ["a cat sat on the mat"])
    expected = [5 / 6, math.sqrt(5 / 6 * 4 / 5), (5 / 6 * 4 / 5 * 3 / 4) ** (1 / 3),
                (5 / 6 * 4 / 5 * 3 / 4 * 2 / 3) ** (1 / 4)]
    for key, want in zip(Bleu.keys, expected, strict=True):
        assert score.corpus[key] == pytest.approx(want, abs=1e-9)
        assert score.per_image[key][0] == pytest.approx(want, abs=1e-9)
    s = score.bleu_statistics
    assert (s.testlen, s.reflen, s.guess, s.correct) == (6, 6, (6, 5, 4, 3), (5, 4, 3, 2))


def test_bleu_brevity_penalty_and_closest_reference_length():
    # Hypothesis of 2 words; references of 3 and 5 words: the closest is 3.
    score = Bleu(**PRE).score([["a b c", "a b c d e"]], ["a b"])
    s = score.bleu_statistics
    assert (s.testlen, s.reflen) == (2, 3)
    assert score.corpus["Bleu_1"] == pytest.approx(math.exp(1 - 3 / 2), abs=1e-9)


def test_bleu_clips_by_the_maximum_reference_count():
    score = Bleu(**PRE).score([["the the cat", "the cat"]], ["the the the"])
    assert score.bleu_statistics.correct[0] == 2


def test_only_bleu_scores_carry_bleu_statistics():
    refs, hyps = [["a b c", "a b c d e"], ["x y"]], ["a b", "x y z"]
    bleu = Bleu(**PRE).score(refs, hyps)
    assert isinstance(bleu, capeval.BleuScore)
    assert bleu.per_image_bleu_statistics == [
        capeval.BleuStatistics(2, 3, (2, 1, 0, 0), (2, 1, 0, 0)),
        capeval.BleuStatistics(3, 2, (3, 2, 1, 0), (2, 1, 0, 0))]
    assert bleu.bleu_statistics == capeval.BleuStatistics(5, 5, (5, 3, 1, 0), (4, 2, 0, 0))
    rouge = RougeL(**PRE).score(refs, hyps)
    assert type(rouge) is capeval.Score and not hasattr(rouge, "bleu_statistics")
    report = capeval.evaluate(dict(enumerate(refs, 1)), dict(enumerate(hyps, 1)), ["bleu"],
                              tokenize=False)
    assert report.bleu_statistics == bleu.bleu_statistics
    assert report.per_image_bleu_statistics[2] == bleu.per_image_bleu_statistics[1]
    without = capeval.evaluate(dict(enumerate(refs, 1)), dict(enumerate(hyps, 1)),
                               ["rouge_l"], tokenize=False)
    assert (without.bleu, without.bleu_statistics) == (None, None)
    assert without.per_image_bleu_statistics == {} and "bleu_statistics" not in (
        without.to_dict())


@pytest.mark.parametrize("cls", [Bleu, RougeL, CiderD])
def test_the_public_hooks_give_what_score_gives(cls):
    from capeval import _core

    refs, hyps = [["a b c", "a b c d e"], ["x y", "y x"]], ["a b", "x y z"]
    metric = cls(**PRE)
    raw = _core.evaluate(refs, hyps, [metric.name], False, **metric.core_options())
    assert metric.unpack(raw[metric.name]) == metric.score(refs, hyps)


def test_rouge_l_hand_computed():
    precision, recall = 2 / 3, 2 / 6  # LCS "cat sat"
    beta2 = 1.2**2
    want = (1 + beta2) * precision * recall / (recall + beta2 * precision)
    score = RougeL(**PRE).score([["the cat sat on the mat"]], ["a cat sat"])
    assert score.corpus["ROUGE_L"] == pytest.approx(want, abs=1e-15)


def test_rouge_l_takes_precision_and_recall_from_different_references():
    # Ref 1 gives recall 1 (LCS 1 of 1), ref 2 gives precision 1 (LCS 2 of hyp's 2).
    score = RougeL(**PRE).score([["x", "x y z w"]], ["x y"])
    precision, recall, beta2 = 1.0, 1.0, 1.2**2
    assert score.corpus["ROUGE_L"] == pytest.approx(
        (1 + beta2) * precision * recall / (recall + beta2 * precision))


def test_cider_d_hand_computed_unigram_case():
    # Two images with one one-word reference each: idf(cat) = ln 2 - ln 1, and only the
    # unigram cosine is non-zero (1), so the image score is (1 + 0 + 0 + 0) / 4 * 10.
    score = CiderD(**PRE).score([["cat"], ["dog"]], ["cat", "cat"])
    assert score.per_image["CIDEr"] == pytest.approx([2.5, 0.0], abs=1e-15)
    assert score.corpus["CIDEr"] == pytest.approx(1.25, abs=1e-15)


def test_cider_d_of_a_single_image_is_zero_as_in_the_official_tool():
    score = CiderD(**PRE).score([["a dog runs on the grass"]], ["a dog runs on the grass"])
    assert score.corpus["CIDEr"] == 0.0


def test_cider_d_length_penalty():
    refs = [["a man rides a horse"], ["two cats sleep"], ["a plate of food"]]
    exact = CiderD(**PRE).score(refs, ["a man rides a horse", "x", "y"]).per_image["CIDEr"][0]
    longer = CiderD(**PRE).score(refs, ["a man rides a horse now", "x", "y"]).per_image["CIDEr"]
    assert 0 < longer[0] < exact


def test_prepared_cider_d_equals_the_official_per_evaluation_scores():
    refs = {1: ["a dog on grass", "a brown dog"], 2: ["a cat on a mat"], 3: ["two birds fly"]}
    hyps = {1: "a dog", 2: "a cat on the mat", 3: "birds"}
    report = capeval.evaluate(refs, hyps, ["cider_d"], tokenize=False)
    scorer = CiderD(refs, tokenize=False)
    batch = scorer.score_batch([3, 1, 2, 1], [hyps[3], hyps[1], hyps[2], "a brown dog"])
    assert batch[:3] == [report.per_image[i]["CIDEr"] for i in (3, 1, 2)]
    assert batch[3] > batch[1]


def test_prepared_cider_d_rejects_unknown_images():
    scorer = CiderD({1: ["a dog"], 2: ["a cat"]})
    with pytest.raises(KeyError, match="image id 7"):
        scorer.score_batch([7], ["a dog"])
    with pytest.raises(RuntimeError, match="prepared corpus"):
        CiderD().score_batch([1], ["a dog"])


def test_pycocoevalcap_compute_score_interface():
    gts = {"a": ["the cat sat"], "b": ["a dog ran"]}
    res = {"a": ["the cat"], "b": ["a dog ran"]}
    corpus, per_image = RougeL().compute_score(gts, res)
    assert len(per_image) == 2 and per_image[1] == 1.0 and corpus == sum(per_image) / 2
    bleu, bleu_per_image = Bleu().compute_score(gts, res)
    assert len(bleu) == 4 and len(bleu_per_image[0]) == 2
    with pytest.raises(ValueError, match="exactly one caption"):
        RougeL().compute_score(gts, {"a": [], "b": ["x"]})


# --- properties -----------------------------------------------------------------------

words = st.sampled_from(
    ["a", "man", "dog", "cat", "on", "the", "grass", "red", "ball", "two", "of", "with"]
)
captions = st.lists(words, min_size=0, max_size=12).map(" ".join)
images = st.lists(
    st.tuples(st.lists(captions, min_size=1, max_size=5), captions), min_size=1, max_size=8
)


def _evaluate(pairs):
    refs = {i: r for i, (r, _) in enumerate(pairs)}
    hyps = {i: h for i, (_, h) in enumerate(pairs)}
    return capeval.evaluate(refs, hyps, tokenize=False)


@settings(max_examples=150, deadline=None)
@given(images, st.randoms(use_true_random=False))
def test_reference_order_does_not_change_scores(pairs, rnd):
    shuffled = []
    for refs, hyp in pairs:
        refs = list(refs)
        rnd.shuffle(refs)
        shuffled.append((refs, hyp))
    a, b = _evaluate(pairs), _evaluate(shuffled)
    for i in a.per_image:
        for key, value in a.per_image[i].items():
            if key == "CIDEr":  # a sum over the references, in their order: last bits only
                assert value == pytest.approx(b.per_image[i][key], rel=1e-12, abs=1e-15)
            else:
                assert value == b.per_image[i][key], key
    for key in a.scores:
        if key == "METEOR":
            # Corpus METEOR sums the statistics of each image's first best reference (as
            # the jar does): with tied references, their order picks which statistics.
            continue
        assert a.scores[key] == pytest.approx(b.scores[key], rel=1e-12, abs=1e-15)


@settings(max_examples=150, deadline=None)
@given(images, st.data())
def test_hypothesis_equal_to_a_reference_gets_bleu_1_of_one(pairs, data):
    pairs = [(refs, refs[data.draw(st.integers(0, len(refs) - 1))]) for refs, _ in pairs]
    report = _evaluate(pairs)
    for i, (_refs, hyp) in enumerate(pairs):
        if hyp.split():
            # 1 up to the official smoothing constants (1e-9 over the length).
            assert report.per_image[i]["Bleu_1"] == pytest.approx(1.0, abs=1e-8)


@settings(max_examples=150, deadline=None)
@given(images, st.randoms(use_true_random=False))
def test_image_order_changes_nothing_but_the_last_bits(pairs, rnd):
    order = list(range(len(pairs)))
    rnd.shuffle(order)
    a = _evaluate(pairs)
    b = capeval.evaluate({i: pairs[i][0] for i in order}, {i: pairs[i][1] for i in order},
                         tokenize=False)
    assert a.per_image == b.per_image  # per-image scores do not depend on order at all
    assert a.bleu_statistics == b.bleu_statistics  # integer sums: exactly equal
    for key in a.scores:
        # Means are summed pairwise in image order: equal up to rounding.
        assert a.scores[key] == pytest.approx(b.scores[key], rel=1e-12, abs=1e-15)


# --- CIDEr-D document-frequency tables (self-critical training) -------------------------

@pytest.fixture(scope="module")
def fakecap():
    return capeval.load_references(FAKECAP_REFS), capeval.load_results(FAKECAP_RESULTS)


def _samples(refs, results):
    """Hypotheses as a training batch has them: results, references, and shuffles."""
    ids = list(refs)
    hyps = [results[i] for i in ids] + [refs[i][0] for i in ids]
    hyps += [" ".join(reversed(results[i].split())) for i in ids]
    return ids * 3, hyps


def test_rewards_from_a_saved_table_equal_those_of_its_corpus(fakecap, tmp_path):
    refs, results = fakecap
    corpus = CiderD(refs)
    path = tmp_path / "train-df.p"
    corpus.save_document_frequencies(path)
    ids, hyps = _samples(refs, results)
    want = corpus.score_batch(ids, hyps)
    for loaded in (CiderD.from_document_frequencies(path, refs), CiderD(refs, df=str(path)),
                   CiderD(refs, df=capeval.load_document_frequencies(path))):
        assert loaded.score_batch(ids, hyps) == want  # identical floats
    assert len(set(want)) > 1000 and max(want) > 1.0


def test_a_table_scores_any_references_with_its_own_idf(fakecap, tmp_path):
    """`score` / `compute_score` with a table: the references of a batch, the idf of the
    table (here that of the whole corpus), so a batch of some images gets the rewards
    of the prepared corpus, whatever the batch holds."""
    refs, results = fakecap
    corpus = CiderD(refs)
    table = CiderD(df=corpus.document_frequencies)
    batch = list(refs)[100:164]
    got = table.score([refs[i] for i in batch], [results[i] for i in batch])
    assert got.per_image["CIDEr"] == corpus.score_batch(batch, [results[i] for i in batch])
    assert got.corpus["CIDEr"] == pytest.approx(sum(got.per_image["CIDEr"]) / 64, abs=1e-12)
    assert "df-table-1000docs" in table.signature
    # Without the table the same batch gets the batch's own document frequencies.
    alone = CiderD().score([refs[i] for i in batch], [results[i] for i in batch])
    assert alone.per_image["CIDEr"] != got.per_image["CIDEr"]


def test_saved_table_layout_is_self_critical_trainings(fakecap, tmp_path):
    import collections
    import pickle

    refs, _ = fakecap
    path = tmp_path / "df.p"
    CiderD(refs).save_document_frequencies(path)
    with path.open("rb") as f:
        table = pickle.load(f)
    assert set(table) == {"document_frequency", "ref_len"} and table["ref_len"] == 1000
    frequencies = table["document_frequency"]
    assert type(frequencies) is collections.defaultdict and frequencies.default_factory is float
    assert frequencies[("a",)] == max(frequencies.values()) <= 1000
    assert all(type(k) is tuple and 1 <= len(k) <= 4 and type(v) is float
               for k, v in list(frequencies.items())[::1000])
    assert frequencies[("never", "seen")] == 0.0  # unseen n-grams read 0, as that code does


def test_a_references_file_path_is_accepted(fakecap):
    refs, results = fakecap
    ids = list(refs)[:20]
    hyps = [results[i] for i in ids]
    assert CiderD(str(FAKECAP_REFS)).score_batch(ids, hyps) == CiderD(refs).score_batch(ids, hyps)
    assert CiderD(FAKECAP_REFS).score_batch(ids, hyps) == CiderD(refs).score_batch(ids, hyps)


@pytest.mark.parametrize(("call", "error", "match"), [
    (lambda: CiderD({1: "a man riding"}), TypeError,
     r"references\[1\] is a str, not a list of reference captions\. Fix: wrap it in a list"),
    (lambda: CiderD({True: ["a man riding"]}), TypeError,
     r"references: image id True is a bool, not an integer"),
    (lambda: CiderD({1: ["a dog"], 2: []}), ValueError, r"references\[2\] has no reference"),
    (lambda: CiderD({1: ["a dog", None]}), TypeError, r"references\[1\]\[1\] is None"),
    (lambda: CiderD("no/such/captions.json"), capeval.CaptionFileError, "file not found"),
    (lambda: CiderD({1: ["a dog"], 2: ["a cat"]}).score_batch([1], "a man riding a bike"),
     TypeError, r"hypotheses is a str, not a list of captions"),
    (lambda: CiderD({1: ["a dog"], 2: ["a cat"]}).score_batch([True], ["a dog"]), TypeError,
     r"image_ids\[0\]: image id True is a bool"),
    (lambda: CiderD({1: ["a dog"], 2: ["a cat"]}).score_batch(1, ["a dog"]), TypeError,
     r"image_ids is an int, not a list of image ids"),
    (lambda: CiderD({1: ["a dog"], 2: ["a cat"]}).score_batch([1], [b"a dog"]), TypeError,
     r"hypotheses\[0\] is a bytes, not a str caption"),
    (lambda: CiderD(df="no/such/table.p"), FileNotFoundError, "capeval cider-df"),
    (lambda: CiderD(df={"document_frequency": {("a",): 1}}), ValueError, "no 'ref_len'"),
    (lambda: CiderD(df={"document_frequency": {("a",): 1.5}, "ref_len": 3}), ValueError,
     r"document frequency of \('a',\) is 1\.5, not a whole number"),
    (lambda: CiderD(df={"document_frequency": {"a": 1}, "ref_len": 3}), TypeError,
     r"the n-gram key 'a' is not a tuple of tokens"),
    (lambda: CiderD(df={"document_frequency": {tuple("abcde"): 1}, "ref_len": 3}), ValueError,
     r"has 5 tokens: CIDEr-D counts n-grams of 1 to 4"),
    (lambda: CiderD(df={"document_frequency": {("a",): 1}, "ref_len": 0}), ValueError,
     "number of documents must be a positive number"),
    (lambda: CiderD().save_document_frequencies("x.p"), RuntimeError, "build CiderD"),
])
def test_cider_d_misuse_gets_a_one_line_error(call, error, match):
    with pytest.raises(error, match=match) as raised:
        call()
    if error is not capeval.CaptionFileError:  # that one lists its problems line by line
        assert "\n" not in str(raised.value)
