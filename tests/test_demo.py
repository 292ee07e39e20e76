"""``peach-demo``: the run plan of both variants, and the standard one end to end."""

import json
import subprocess

import pytest
from conftest import BIN

from peach.cli.demo import LONG, parse_args, plan
from peach.errors import ConfigError


def _args(run) -> dict[str, str]:
    return dict(a.split("=", 1) for a in run.cmd[1:])


def test_standard_plan_trains_side_by_side_one_thread_each():
    runs, together = plan(*parse_args([]))
    assert together
    assert [r.name for r in runs] == ["peach", "no_context"]
    peach, nc = (_args(r) for r in runs)
    assert peach["method"] == "peach" and peach["aux"] == "both"
    assert nc["method"] == "no_context"
    for a in (peach, nc):
        assert a["num_threads"] == "1" and a["experiment"] == "demo"
        assert "trainer.max_steps" not in a  # the scene's small size: 10,000 steps
    assert str(runs[0].run_dir).startswith("runs/demo/")


def test_long_plan_gives_peach_more_steps_in_turn_with_two_threads():
    runs, together = plan(*parse_args(["long=true"]))
    assert not together
    peach, nc = (_args(r) for r in runs)
    assert f"trainer.max_steps={peach['trainer.max_steps']}" in LONG["peach"]
    assert "trainer.max_steps" not in nc
    assert peach["num_threads"] == nc["num_threads"] == "2"
    assert str(runs[0].run_dir).startswith("runs/demo_long/")


def test_user_overrides_win_and_no_key_is_given_twice():
    runs, _ = plan(*parse_args(["long=true", "trainer.max_steps=7", "num_threads=1", "seed=4"]))
    for run in runs:
        keys = [a.split("=", 1)[0] for a in run.cmd[1:]]
        assert len(keys) == len(set(keys)), keys
        a = _args(run)
        assert a["trainer.max_steps"] == "7" and a["num_threads"] == "1" and a["seed"] == "4"


@pytest.mark.parametrize(
    "argv, expect", [(["long=maybe"], "long must be true or false"), (["seed"], "key=value")]
)
def test_bad_arguments_are_refused(argv, expect):
    with pytest.raises(ConfigError, match=expect):
        parse_args(argv)


def test_tiny_demo_end_to_end(tiny_data, tmp_path):
    """Both runs train on the tiny preset, the table names the largest tested C (2 here), and
    a second call trains nothing again."""
    cmd = [str(BIN / "peach-demo"), "preset=tiny", f"data_dir={tiny_data}"]
    cmd += ["jobs=1", f"runs_dir={tmp_path}"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    metrics = {
        n: json.loads((tmp_path / f"deforming_block_{n}" / "metrics.json").read_text())
        for n in ("peach", "no_context")
    }
    p_mse = metrics["peach"]["test"]["rollout_mse"]
    n_mse = metrics["no_context"]["test"]["rollout_mse"]
    assert f"No Context / PEACH at C=2: {n_mse['2'] / p_mse['2']:.2f}x" in p.stdout
    assert f"{p_mse['1']:.3e}" in p.stdout
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0
    assert again.stdout.count("not training") == 2
    # a finished run of another configuration is refused, not reported as this demo's
    changed = subprocess.run(cmd + ["trainer.max_steps=3"], capture_output=True, text=True)
    assert changed.returncode == 2
    assert "another configuration" in changed.stderr and "trainer.max_steps" in changed.stderr
