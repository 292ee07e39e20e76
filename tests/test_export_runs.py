"""scripts/export_runs.py: committed run files carry the run's results, not the machine's paths."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from peach.report.collect import latents_path_for, qualitative_path_for

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "export_runs.py"


@pytest.fixture(scope="module")
def export_runs():
    spec = importlib.util.spec_from_file_location("export_runs", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run(root: Path, name: str, seed: int) -> Path:
    run = root / name
    run.mkdir(parents=True)
    metrics = {"scene": "bending_beam", "method": "peach", "seed": seed}
    (run / "metrics.json").write_text(json.dumps(metrics))
    (run / "config.yaml").write_text(
        f"seed: {seed}\ndata_dir: /somewhere/local/data\nscene:\n  data_dir_note: kept\n"
    )
    return run


def test_pairs_keep_the_metrics_and_drop_the_local_data_path(export_runs, tmp_path):
    _run(tmp_path / "runs", "a", 0)
    _run(tmp_path / "runs", "b", 1)
    done = export_runs.export_pairs(tmp_path / "runs", tmp_path / "out")
    assert [p.name for p in done] == ["peach_seed0.json", "peach_seed1.json"]
    assert json.loads((tmp_path / "out" / "peach_seed1.json").read_text())["seed"] == 1
    cfg = (tmp_path / "out" / "peach_seed0.yaml").read_text()
    assert "data_dir: data\n" in cfg and "/somewhere" not in cfg
    assert "  data_dir_note: kept" in cfg  # only the top-level key is rewritten


def test_pairs_carry_the_rollout_and_latent_files_the_report_reads(export_runs, tmp_path):
    run = _run(tmp_path / "runs", "a", 0)
    clouds = np.arange(3 * 2 * 4 * 2, dtype=np.float32).reshape(3, 2, 4, 2)  # [C, K, P, D]
    np.savez(run / "qualitative.npz", context_pc=clouds, context_pc_type=np.zeros((3, 2, 4)))
    np.savez(run / "latents.npz", z=np.ones((5, 8), dtype=np.float32))
    (done,) = export_runs.export_pairs(tmp_path / "runs", tmp_path / "out")
    q = qualitative_path_for(done)
    assert q == tmp_path / "out" / "peach_seed0.qualitative.npz"
    with np.load(q) as z:  # slimmed: the first context trajectory and the count
        assert z["context_pc"].shape == (1, 2, 4, 2) and int(z["n_context"]) == 3
        np.testing.assert_array_equal(z["context_pc"][0], clouds[0])
    lat = latents_path_for(done)
    assert lat == tmp_path / "out" / "peach_seed0.latents.npz"
    with np.load(lat) as z:
        np.testing.assert_array_equal(z["z"], np.ones((5, 8)))
    # a pair without them has none, and a bare JSON file is no pair
    (tmp_path / "out" / "other.json").write_text("{}")
    assert qualitative_path_for(tmp_path / "out" / "other.json") is None


def test_pairs_refuse_two_runs_of_one_name(export_runs, tmp_path):
    _run(tmp_path / "runs", "a", 0)
    _run(tmp_path / "runs", "b", 0)
    with pytest.raises(SystemExit, match="both give peach_seed0"):
        export_runs.export_pairs(tmp_path / "runs", tmp_path / "out")


def test_tree_export_rewrites_the_config_too(export_runs, tmp_path):
    _run(tmp_path / "runs", "a", 0)
    export_runs.export(tmp_path / "runs", tmp_path / "out")
    assert "data_dir: data\n" in (tmp_path / "out" / "a" / "config.yaml").read_text()
