"""The sizing rule of peach-report: the smallest model within 10 % of the best MSE."""

from __future__ import annotations

from pathlib import Path

import pytest

from peach.report.collect import Run
from peach.report.groups import group_runs
from peach.report.sizing import plot, sizing_choices, table


def _run(
    size, params, mse, seed=0, method="peach", scene="deforming_block", aux="both", steps=None
):
    return Run(
        metrics_path=Path(f"/r/{scene}/{method}/{size}/{seed}/{steps}/metrics.json"),
        scene=scene,
        method=method,
        aux=aux,
        augment=True,
        size=size,
        seed=seed,
        experiment="sizing",
        rollout_mse={1: 2 * mse, 8: mse},
        encode_ms={8: 1.0},
        rollout_ms=params / 1e4,
        n_params=params,
        steps=steps,
    )


def test_smallest_within_tolerance_is_chosen(tmp_path):
    runs = [
        _run("xs", 1_000, 3.0e-3),
        _run("s", 10_000, 1.05e-3),  # within 10 % of the best: chosen
        _run("s", 10_000, 1.15e-3, seed=1),  # mean 1.10e-3 over two seeds
        _run("m", 100_000, 1.0e-3),
        _run("l", 1_000_000, 1.2e-3),  # bigger is not always better
        _run("xs", 1_000, 1e-4, method="oracle", aux="none"),  # another method: ignored
    ]
    choices = sizing_choices(group_runs(runs))
    ch = choices["deforming_block"]
    assert [r.group.key.size for r in ch.rows] == ["xs", "s", "m", "l"]
    assert ch.best_mse == pytest.approx(1.0e-3)
    assert ch.chosen.group.key.size == "s" and ch.chosen.mse.n == 2
    # a tighter tolerance moves the choice to the best model
    assert (
        sizing_choices(group_runs(runs), tolerance=0.05)["deforming_block"].chosen.group.key.size
        == "m"
    )
    md = table(choices)
    assert "Chosen: **s**" in md and "| m | 100,000 |" in md
    plot(tmp_path / "sizing.png", choices)
    assert (tmp_path / "sizing.png").stat().st_size > 1000


def test_one_size_gives_no_choice_and_bad_tolerance_is_refused():
    runs = [_run("s", 10_000, 1e-3), _run("s", 10_000, 2e-3, seed=1)]
    assert sizing_choices(group_runs(runs)) == {}
    with pytest.raises(ValueError, match="tolerance"):
        sizing_choices(group_runs(runs), tolerance=-0.1)


def test_the_longest_budget_decides_and_shorter_ones_are_shown(tmp_path):
    """On a short budget every size sits on one plateau and the smallest looks good enough;
    the scene's choice comes from the longest budget with two or more sizes."""
    runs = [
        _run("xs", 1_000, 4.7e-3, steps=1000),
        _run("s", 10_000, 4.4e-3, steps=1000),
        _run("m", 100_000, 4.5e-3, steps=1000),
        _run("xs", 1_000, 2.4e-3, steps=2000),
        _run("s", 10_000, 1.3e-3, steps=2000),
        _run("s", 10_000, 5.0e-3, steps=500),  # one size only: no set
    ]
    ch = sizing_choices(group_runs(runs))["deforming_block"]
    assert ch.steps == 2000 and ch.chosen.group.key.size == "s"
    assert [(o.steps, o.chosen.group.key.size) for o in ch.others] == [(1000, "xs")]
    md = table({"deforming_block": ch})
    assert "Chosen: **s**" in md and "after 2,000 steps" in md
    assert "After 1,000 steps (aux=both) the rule would pick **xs**" in md
    plot(tmp_path / "sizing.png", {"deforming_block": ch})
    assert (tmp_path / "sizing.png").stat().st_size > 1000
