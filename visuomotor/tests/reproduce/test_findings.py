"""The paper's findings checked on a grid's summary: each decided from the numbers it
names, on summaries built to hold or to fail each one."""

from __future__ import annotations

import copy

import pytest

from visuomotor.reproduce.comparison.findings import findings, findings_markdown


def _method(curves, *, method="gps", prior="none", samples=20, metric="distance",
            reached=()):
    return {"curves": curves, "method": method, "prior": prior,
            "samples_per_iteration": samples, "metric": metric, "reached": list(reached)}


def _reached(train, new, of=4):
    return {"train": train, "train_of": of, "new": new, "new_of": of}


def _peg(task="peg3d"):
    """GPS with the prior at 40/80 samples (0.30, 0.05 over two seeds' means), no prior
    and CEM slower; networks: GPS reaches both kinds of hole, RWR training ones only."""
    return {"title": task, "task": task, "ilqg": {"final_distance": 0.10}, "methods": {
        "GPS, GMM prior (5)": _method([[[40, 0.4], [80, 0.04]], [[40, 0.2], [80, 0.06]]],
                                      prior="gmm", samples=5),
        "GPS, no prior (20)": _method([[[80, 0.5], [160, 0.01]]]),
        "CEM (100)": _method([[[400, 0.3], [800, 0.2]]], method="cem", samples=100),
        "GPS, network (5)": _method([[[40, 0.5]]], prior="gmm", samples=5,
                                    metric="policy_distance",
                                    reached=[_reached(2, 1), _reached(1, 1)]),
        "RWR, network (20)": _method([[[80, 0.6]]], method="rwr", metric="policy_distance",
                                     reached=[_reached(1, 0), _reached(0, 0)])}}


def test_the_findings_hold_where_the_numbers_say_so():
    entries = findings({"comparisons": {"peg3d": _peg()}})
    assert [e["holds"] for e in entries] == [True, True, True]
    lowest, ilqg, networks = entries
    # at 80 samples: GPS with the prior 0.05; no prior 0.5 (its point at 80); CEM only
    # has 400 and more, taken at its first point
    assert "GPS, GMM prior (5): 0.050 at 80 samples" in lowest["evidence"]
    assert "GPS, no prior (20) 0.500 at 80" in lowest["evidence"]
    assert "CEM (100) 0.300 at 400" in lowest["evidence"]
    assert ilqg["evidence"] == "GPS, GMM prior (5) ends at 0.050, iLQG 0.100"
    assert "GPS, network (5) 2/4 · 1/4, 1/4 · 1/4" in networks["evidence"]


def test_each_finding_fails_when_its_numbers_do():
    peg = _peg()
    peg["methods"]["GPS, no prior (20)"]["curves"] = [[[80, 0.04]]]  # level at 80
    peg["ilqg"]["final_distance"] = 0.05  # GPS must be strictly below
    peg["methods"]["GPS, network (5)"]["reached"][1] = _reached(2, 0)  # a seed with no new
    assert [e["holds"] for e in findings({"comparisons": {"peg3d": peg}})] == [False] * 3
    # RWR reaching two training holes in 2D breaks "at most one of four", even with
    # nothing else wrong
    peg2d = _peg("peg2d")
    assert [e["holds"] for e in findings({"comparisons": {"peg2d": peg2d}})] == [True, True]
    peg2d["methods"]["RWR, network (20)"]["reached"][0] = _reached(2, 0)
    assert findings({"comparisons": {"peg2d": peg2d}})[1]["holds"] is False
    # another network reaching both kinds of hole: GPS is no longer the only one
    other = copy.deepcopy(_peg())
    other["methods"]["RWR, network (20)"]["reached"] = [_reached(1, 1), _reached(1, 1)]
    assert findings({"comparisons": {"peg3d": other}})[2]["holds"] is False


def test_a_second_gps_network_row_is_reported_not_held_against_the_first():
    """The file's first GPS network row is the paper's (dual gradient descent); a BADMM
    row beside it that also finds holes does not make the finding fail, and whether the
    finding holds is the first row's: the second's failing does not decide it."""
    peg = _peg()
    peg["methods"]["GPS (BADMM), network (5)"] = _method(
        [[[40, 0.4]]], prior="gmm", samples=5, metric="policy_distance",
        reached=[_reached(3, 2), _reached(0, 0)])
    networks = findings({"comparisons": {"peg3d": peg}})[2]
    assert networks["holds"] is True
    assert "GPS (BADMM), network (5) 3/4 · 2/4, 0/4 · 0/4" in networks["evidence"]
    peg["methods"]["GPS, network (5)"]["reached"][0] = _reached(0, 0)
    assert findings({"comparisons": {"peg3d": peg}})[2]["holds"] is False


@pytest.mark.parametrize(("left", "holds"), [(0.9, True), (1.1, False)])
def test_the_swimmer_gait_is_half_the_goal_covered(left, holds):
    swimmer = {"title": "Swimmer", "task": "swimmer", "methods": {
        "GPS, GMM prior (5)": _method([[[10, 1.9], [100, left]]], prior="gmm", samples=5)}}
    gait = findings({"comparisons": {"swimmer": swimmer}})[1]
    assert gait["holds"] is holds and f"ends {left:.2f} m short" in gait["evidence"]


def test_what_a_grid_lacks_is_not_measured_and_the_table_says_each():
    octopus = {"title": "Octopus", "task": "octopus",
               "methods": {"CEM (20)": _method([[[40, 0.3]]], method="cem")}}
    entries = findings({"comparisons": {"octopus": octopus, "peg3d": _peg()}})
    assert entries[0]["holds"] is None
    table = "\n".join(findings_markdown(entries))
    assert "| octopus | GPS with the GMM prior lowest at equal samples | **not measured** |" \
        in table
    assert table.count("**holds**") == 3
