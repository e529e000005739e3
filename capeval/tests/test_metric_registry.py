"""Every metric the core declares is known everywhere under the same name, keys and
display names: the bindings, the metric classes, `evaluate`'s reports, compat, the CLI
and the server's leaderboards. This is the last step of docs/architecture.md's
"Recipe: add a metric": a metric added to the core's `Metric` enum is checked here.
"""

from __future__ import annotations

import csv
import json
import os

import pytest

import capeval
from capeval import _core, cli, compat, evaluation, metric_registry, metrics
from capeval.server.services import leaderboards

REFERENCES = {1: ["a man riding a horse on a beach", "a person rides a horse"],
              2: ["two cats sleeping on a red couch", "cats asleep on a sofa"],
              3: ["a plate of food with broccoli", "a dish of rice and broccoli"]}
RESULTS = {1: "a man rides a horse", 2: "two cats on a couch", 3: "a plate of broccoli"}
COCO_REFERENCES = {
    "images": [{"id": i} for i in REFERENCES],
    "annotations": [{"id": 10 * i + k, "image_id": i, "caption": c}
                    for i, caps in REFERENCES.items() for k, c in enumerate(caps)],
}
COCO_RESULTS = [{"image_id": i, "caption": c} for i, c in RESULTS.items()]

# The core's metrics; SPICE (the official jar's) has its own tests (test_spice*.py).
REGISTERED = metric_registry.CORE


def _evaluate(metric: metric_registry.MetricInfo) -> capeval.Report:
    try:
        return capeval.evaluate(REFERENCES, RESULTS, [metric.name])
    except capeval.MeteorResourcesError as error:  # a metric whose resources are missing
        if os.environ.get("CI"):
            raise
        pytest.skip(str(error))


def test_the_registry_is_the_cores_table_in_report_order():
    assert [m.name for m in REGISTERED] == [name for name, *_ in _core.METRICS]
    assert list(metrics.METRICS) == list(metric_registry.CORE_NAMES)
    assert (*metric_registry.CORE_NAMES, "spice") == metric_registry.NAMES
    assert (compat.METHODS == metric_registry.KEYS == tuple(evaluation.DISPLAY_NAMES)
            == leaderboards.METRIC_KEYS)


def test_the_public_tables_keep_their_contents_and_order():
    # The server imports these; a metric added at the end extends them, nothing else.
    assert list(evaluation.DISPLAY_NAMES.items())[:7] == [
        ("Bleu_1", "BLEU-1"), ("Bleu_2", "BLEU-2"), ("Bleu_3", "BLEU-3"),
        ("Bleu_4", "BLEU-4"), ("METEOR", "METEOR"), ("ROUGE_L", "ROUGE-L"),
        ("CIDEr", "CIDEr-D")]
    assert list(metric_registry.NAMES)[:4] == ["bleu", "meteor", "rouge_l", "cider_d"]


@pytest.mark.parametrize("metric", REGISTERED, ids=lambda m: m.name)
def test_a_registered_metric_has_its_class_and_its_display_names(metric):
    cls = metrics.METRICS[metric.name]
    assert (cls.name, cls.keys) == (metric.name, metric.keys)
    assert [evaluation.DISPLAY_NAMES[k] for k in metric.keys] == list(metric.display_names)
    assert all(k in leaderboards.METRIC_KEYS for k in metric.keys)


@pytest.mark.parametrize("metric", REGISTERED, ids=lambda m: m.name)
def test_a_registered_metric_is_reported_under_its_keys(metric):
    report = _evaluate(metric)
    assert list(report.scores) == list(report.columns) == list(metric.keys)
    assert list(report.per_image[2]) == list(metric.keys)
    shown = [line.split()[0] for line in report.table().splitlines()]
    assert shown == list(metric.display_names)


@pytest.mark.parametrize("metric", REGISTERED, ids=lambda m: m.name)
def test_compat_knows_a_registered_metric_by_each_of_its_names(metric, capsys):
    for name in (metric.name, metric.scorer, *metric.keys):
        chosen = compat.COCOEvalCap(COCO_REFERENCES, COCO_RESULTS, metrics=[name])
        assert chosen.metrics == [metric.name], name
    _evaluate(metric)  # skips where the metric's resources are missing
    coco_eval = compat.COCOEvalCap(COCO_REFERENCES, COCO_RESULTS, metrics=[metric.name])
    coco_eval.evaluate()
    assert list(coco_eval.eval) == list(metric.keys)
    assert list(coco_eval.imgToEval[1]) == ["image_id", *metric.keys]
    printed = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in printed[2:]] == list(metric.keys)


@pytest.mark.parametrize("metric", REGISTERED, ids=lambda m: m.name)
def test_the_cli_scores_a_registered_metric_by_its_name(metric, tmp_path, capsys):
    _evaluate(metric)  # skips where the metric's resources are missing
    refs, res, per_image = tmp_path / "refs.json", tmp_path / "res.json", tmp_path / "pi.csv"
    refs.write_text(json.dumps(COCO_REFERENCES))
    res.write_text(json.dumps(COCO_RESULTS))
    code = cli.main(["score", str(refs), str(res), "--metrics", metric.name, "--json",
                     "--per-image", str(per_image)])
    assert code == 0, capsys.readouterr().err
    assert list(json.loads(capsys.readouterr().out)["scores"]) == list(metric.keys)
    header = next(csv.reader(per_image.open()))
    assert header == ["image_id", *metric.display_names]


def test_a_metric_class_the_core_does_not_compute_is_refused():
    with pytest.raises(KeyError, match="no metric 'bertscore': capeval computes bleu, meteor"):
        class BertScore(capeval.Metric):  # refused as it is defined
            name = "bertscore"
