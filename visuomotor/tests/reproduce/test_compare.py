"""`visuomotor compare`: comparison files checked up front, the sweep's best setting run
on every seed, a report, and a second invocation that finds everything done. The
reduced grid (octopus, 15 steps, three methods, two seeds) runs partly on Ray as the
grid does, the rest serially."""

import json
from pathlib import Path

import pytest

from visuomotor.config import ConfigError
from visuomotor.reproduce.comparison import (
    load_comparison,
    only_methods,
    only_seeds,
    run_comparisons,
    run_metrics,
    sweep_specs,
)

REDUCED = (Path(__file__).parents[2] / "experiments" / "smoke" / "compare_tiny.toml").read_text()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "comparison.toml"
    path.write_text(text)
    return path


def test_every_file_of_the_repository_loads():
    files = sorted((Path(__file__).parents[2] / "experiments" / "compare").glob("*.toml"))
    assert files
    for path in files:
        comparison = load_comparison(path)
        assert len(sweep_specs(comparison)) > len(comparison.methods)

    ablations = sorted((Path(__file__).parents[2] / "experiments" / "ablations").glob("*.toml"))
    assert ablations
    for path in ablations:
        assert sweep_specs(load_comparison(path))


@pytest.mark.parametrize("text,message", [
    (REDUCED.replace('title = "Octopus, 15 steps"', 'titel = "x"'), "unknown key"),
    (REDUCED.replace('"baseline.elite_fraction"', '"baseline.elite"'), r"CEM \(10\)"),
    (REDUCED.replace("[0.2, 0.5]", "[]"), "non-empty list"),
    (REDUCED.replace("sweep_seeds = [0]", "sweep_seeds = [7]"), "among seeds"),
    (REDUCED.replace('label = "CEM (10)"', 'label = "GPS, GMM prior (5)"'), "share a label"),
    (REDUCED.replace('metric = "policy_distance"', 'metric = "cost"'), "not a choice"),
])
def test_bad_files_are_refused_before_anything_runs(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_comparison(_write(tmp_path, text))


def test_a_grid_narrowed_to_some_methods_and_seeds(tmp_path):
    comparison = load_comparison(_write(tmp_path, REDUCED))
    narrowed = only_seeds(only_methods(comparison, ["gps", "Network"]), [1])
    assert [m.label for m in narrowed.methods] == ["GPS, GMM prior (5)", "RWR, network (5)"]
    assert narrowed.seeds == (1,) and narrowed.sweep_seeds == (1,)
    with pytest.raises(ConfigError, match="no method's label contains any of 'PILCO'"):
        only_methods(comparison, ["PILCO"])


@pytest.mark.slow
def test_the_reduced_grid_on_ray_then_the_rest_serially(tmp_path):
    """CEM's sweep and its chosen setting's other seed on 2 Ray workers; then the whole
    grid serially, which finds CEM's runs done and runs the others."""
    comparison = load_comparison(_write(tmp_path, REDUCED))
    out = tmp_path / "out"
    first = run_comparisons([only_methods(comparison, ["CEM"])], out, ray=True, workers=2,
                            progress=False)
    # the unchosen setting ran on the sweep seed only; the chosen one on both
    cem = out / "runs" / "tiny" / "cem_10"
    assert len(list(cem.glob("*/seed0"))) == 2 and len(list(cem.glob("*/seed1"))) == 1
    on_ray = {p: p.read_text() for p in (out / "runs").rglob("metrics.jsonl")}
    assert len(on_ray) == 3

    results = run_comparisons([comparison], out, ray=False, progress=False)
    assert {p: p.read_text() for p in on_ray} == on_ray  # nothing is trained twice
    summary = results["comparisons"]["tiny"]
    assert set(summary["methods"]) == {"GPS, GMM prior (5)", "CEM (10)", "RWR, network (5)"}
    for m in summary["methods"].values():
        assert sorted(m["seeds"]) == [0, 1] and len(m["curves"]) == 2
        assert all(len(curve) == 2 for curve in m["curves"])
    assert summary["methods"]["CEM (10)"]["total_samples"] == 2 * 10 * 2  # 2 conditions
    sweeps = summary["sweeps"]
    assert len(sweeps) == 2 and sum(w["chosen"] for w in sweeps) == 1
    chosen = next(w for w in sweeps if w["chosen"])
    assert chosen["final_distance"] == min(w["final_distance"] for w in sweeps)
    assert summary["methods"]["CEM (10)"]["setting"] == chosen["setting"]
    assert summary["ilqg"]["final_distance"] > 0
    # the network method is measured on its network alone, not on its noisy samples
    network = summary["methods"]["RWR, network (5)"]
    assert network["metric"] == "policy_distance"
    spec = next(s for s in sweep_specs(comparison) if s.method.label == "RWR, network (5)"
                and s.seed == 0)
    last = run_metrics(out / "runs", spec)[-1]
    assert network["curves"][0][-1][1] == pytest.approx(sum(last["policy_distance"]) / 2)
    # how many targets the network reached alone, training and new, each seed
    assert len(network["reached"]) == 2
    assert network["reached"][0] == {
        "train": sum(d < 0.1 for d in last["policy_distance"]), "train_of": 2,
        "new": sum(d < 0.1 for d in last["policy_test_distance"]), "new_of": 2}
    assert "GPS, GMM prior (5)" not in [label for label, m in summary["methods"].items()
                                        if m["reached"]]
    assert len(network["test_curves"]) == 2 and network["test_curves"][0][-1][1] == \
        pytest.approx(sum(last["policy_test_distance"]) / 2)
    for name in ("report.md", "results.json", "figure4_controllers.png",
                 "figure5_networks.png", "ilqg_tiny.json"):
        assert (out / name).stat().st_size > 0
    report = (out / "report.md").read_text()
    assert "CEM (10)" in report and "reached alone, training · new" in report
    # the paper's findings, decided on this grid (octopus: GPS lowest at equal samples)
    assert [(f["task"], f["finding"]) for f in results["findings"]] == [
        ("octopus", "GPS with the GMM prior lowest at equal samples")]
    assert "## The paper's findings" in report
    row = next(line for line in report.splitlines() if line.startswith("| RWR, network"))
    assert row.count(" · ") == 2  # one per seed
    # again: every run is complete, nothing is trained twice
    lines = {p: p.read_text() for p in (out / "runs").rglob("metrics.jsonl")}
    again = run_comparisons([comparison], out, ray=False, progress=False)
    assert {p: p.read_text() for p in lines} == lines
    assert json.loads((out / "results.json").read_text())["comparisons"] == again["comparisons"]
    assert again["invocations"] == 3
    assert again["seconds_all_invocations"] == pytest.approx(
        first["seconds"] + results["seconds"] + again["seconds"])


def test_a_failing_run_does_not_stop_the_grid_and_an_unstarted_one_resumes(tmp_path,
                                                                          monkeypatch):
    """Seed 0's run was stopped before its first checkpoint (only its config.json is
    there: it starts again); seed 1's run fails. Seed 0 still runs to the end, and the
    error names the failed run and says how to go on; the same call again finishes."""
    import visuomotor.train
    from visuomotor.reproduce.comparison import GridError, sweep_specs
    from visuomotor.runs import Run

    comparison = only_methods(load_comparison(_write(tmp_path, REDUCED)), ["GPS"])
    out = tmp_path / "out"
    seed0 = sweep_specs(comparison)[0].config
    Run.create(out / "runs", seed0)  # what an interrupted start leaves
    train = visuomotor.train.train

    def failing_on_seed_1(config, *args, **kwargs):
        if config.seed == 1:
            raise FloatingPointError("no eta <= 1e16")
        return train(config, *args, **kwargs)

    monkeypatch.setattr(visuomotor.train, "train", failing_on_seed_1)
    with pytest.raises(GridError, match=r"1 of 2 runs failed: tiny/gps_gmm_prior_5/seed1 "
                                        r"\(FloatingPointError: no eta <= 1e16\).*again"):
        run_comparisons([comparison], out, ray=False, progress=False)
    assert len(run_metrics(out / "runs", sweep_specs(comparison)[0])) == 2
    monkeypatch.setattr(visuomotor.train, "train", train)
    results = run_comparisons([comparison], out, ray=False, progress=False)
    assert len(results["comparisons"]["tiny"]["methods"]["GPS, GMM prior (5)"]["curves"]) == 2
