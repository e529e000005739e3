"""The paper's findings of Section 6.1 (Figures 4 and 5), checked on a grid's summary:
each "holds" or "does not hold", with the numbers it was decided on.

1. Guided policy search with the GMM prior (5 samples per iteration) is lowest at equal
   samples, on every task: at its final sample count S, every other method on
   controllers is further from the target after at most S samples (a method whose first
   iteration already takes more than S is taken at that first iteration).
2. 3D insertion: it ends below the line of iLQG with the true model.
3. The swimmer learns a gait from rest with 5 samples per iteration and the prior:
   taken here as covering at least half of its goal (what is left at most half of it).
4. The blind peg networks (trained on some holes, tested on new ones): only GPS's
   network (the file's first GPS network row) reaches training and new holes, on every
   seed, and no other method's does; RWR's reaches at most one of the four training
   holes in 2D.

The numbers are means over seeds of the report's curves and the counts of targets each
network reached alone (`report._reached`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

GOAL = {"swimmer": 2.0}  # metres to cover (the task's goal_distance)


def findings(results: dict[str, Any]) -> list[dict[str, Any]]:
    """One entry per finding and task it applies to: finding, task, holds (True, False,
    or None where the grid lacks what it needs), and evidence (a sentence of numbers)."""
    out = []
    for s in results["comparisons"].values():
        task, methods = s["task"], s["methods"]
        gps = _gps_with_prior(methods)
        out.append(_lowest_at_equal_samples(task, methods, gps))
        if task == "peg3d":
            out.append(_below_ilqg(task, methods, gps, s.get("ilqg")))
        if task in GOAL:
            out.append(_gait_from_rest(task, methods, gps))
        if task in ("peg2d", "peg3d"):
            out.append(_only_gps_network_finds_holes(task, methods))
    return out


def _entry(finding: str, task: str, holds: bool | None, evidence: str) -> dict[str, Any]:
    return {"finding": finding, "task": task, "holds": holds, "evidence": evidence}


def _gps_with_prior(methods: dict[str, Any]) -> str | None:
    """The label of GPS with the GMM prior on controllers, its fewest samples."""
    rows = [(m["samples_per_iteration"], label) for label, m in methods.items()
            if m.get("method") == "gps" and m.get("prior") == "gmm"
            and m["metric"] == "distance" and m["curves"]]
    return min(rows)[1] if rows else None


def seed_curves(curves: list) -> np.ndarray:
    """Each seed's curve [(total samples, value)...], cut to the shortest: (seeds,
    iterations, 2)."""
    length = min(len(c) for c in curves)
    return np.array([c[:length] for c in curves], dtype=float)


def _mean_curve(m: dict[str, Any]) -> list[tuple[float, float]]:
    """The mean over seeds of a method's curve [(total samples, distance)]."""
    points = seed_curves(m["curves"])
    return [(float(n), float(d)) for n, d in zip(points[0, :, 0], points[:, :, 1].mean(0),
                                                 strict=True)]


def _at_most(curve: list[tuple[float, float]], samples: float) -> tuple[float, float]:
    """The curve's last point at or below `samples`, else its first point."""
    within = [p for p in curve if p[0] <= samples]
    return within[-1] if within else curve[0]


def _lowest_at_equal_samples(task, methods, gps) -> dict[str, Any]:
    name = "GPS with the GMM prior lowest at equal samples"
    if gps is None:
        return _entry(name, task, None, "no GPS with the GMM prior in this grid")
    samples, distance = _mean_curve(methods[gps])[-1]
    others = {label: _at_most(_mean_curve(m), samples) for label, m in methods.items()
              if label != gps and m["metric"] == "distance" and m["curves"]}
    beaten_by = {label: p for label, p in others.items() if p[1] <= distance}
    listed = "; ".join(f"{label} {d:.3f} at {n:.0f}" for label, (n, d) in others.items())
    evidence = f"{gps}: {distance:.3f} at {samples:.0f} samples; {listed}"
    return _entry(name, task, not beaten_by, evidence)


def _below_ilqg(task, methods, gps, ilqg) -> dict[str, Any]:
    name = "3D insertion below the iLQG line"
    if gps is None or ilqg is None:
        return _entry(name, task, None, "no GPS with the prior or no iLQG line")
    final = _mean_curve(methods[gps])[-1][1]
    line = ilqg["final_distance"]
    return _entry(name, task, final < line, f"{gps} ends at {final:.3f}, iLQG {line:.3f}")


def _gait_from_rest(task, methods, gps) -> dict[str, Any]:
    name = "a gait from rest with 5 samples and the prior (at least half the goal covered)"
    if gps is None or methods[gps]["samples_per_iteration"] != 5:
        return _entry(name, task, None, "no GPS with the prior at 5 samples per iteration")
    left = _mean_curve(methods[gps])[-1][1]
    goal = GOAL[task]
    return _entry(name, task, left <= goal / 2,
                  f"{gps} ends {left:.2f} m short of the {goal:.0f} m goal "
                  f"(covered {goal - left:.2f} m)")


def _only_gps_network_finds_holes(task, methods) -> dict[str, Any]:
    name = "on the blind peg only GPS's network reaches training and new holes"
    networks = {label: m["reached"] for label, m in methods.items()
                if m["metric"] == "policy_distance" and m.get("reached")}
    gps = [label for label, m in methods.items()
           if m["metric"] == "policy_distance" and m.get("method") == "gps"]
    if not gps or gps[0] not in networks:
        return _entry(name, task, None, "no GPS network in this grid")

    def both(reached):
        return all(r["train"] > 0 and r["new"] > 0 for r in reached)

    def neither(reached):
        return all(not (r["train"] > 0 and r["new"] > 0) for r in reached)

    # the first GPS row is the file's main one (the paper's formulation); other GPS rows
    # (e.g. BADMM beside dual gradient descent) are reported, not held against it
    holds = both(networks[gps[0]]) and all(neither(r) for label, r in networks.items()
                                           if label not in gps)
    rwr = [r for label, r in networks.items() if methods[label].get("method") == "rwr"]
    if task == "peg2d" and rwr:
        holds = holds and all(x["train"] <= 1 for x in rwr[0])
    evidence = "; ".join(
        f"{label} " + ", ".join(f"{r['train']}/{r['train_of']} · {r['new']}/{r['new_of']}"
                                for r in reached)
        for label, reached in networks.items())
    return _entry(name, task, holds, evidence + " (training · new, each seed)")


def findings_markdown(entries: list[dict[str, Any]]) -> list[str]:
    """The findings as a table of report.md."""
    words = {True: "holds", False: "does not hold", None: "not measured"}
    lines = ["## The paper's findings", "", "| task | finding | | numbers |",
             "| --- | --- | --- | --- |"]
    lines += [f"| {e['task']} | {e['finding']} | **{words[e['holds']]}** | {e['evidence']} |"
              for e in entries]
    return [*lines, ""]
