"""peach-report: tables and plots from synthetic runs (the report is a pure function of the
metrics files) and once from the real demo runs in docs/results."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from peach.cli.report import main as cli_main
from peach.report import build_report, pareto_front
from peach.report.collect import ReportInputError, collect, size_label
from peach.report.defaults import is_default
from peach.report.groups import group_runs, primary_groups
from peach.report.latents import load_latents, pca2
from peach.report.qualitative import frame_indices, load_qualitative
from peach.report.style import FALLBACK_COLORS, METHOD_COLORS, method_color

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "docs" / "results" / "deforming_block_demo"
SMALL = {"encoder_width": 64, "simulator_width": 48, "simulator_blocks": 8}
BIG = {"encoder_width": 128, "simulator_width": 128, "simulator_blocks": 15}
# full-rollout MSE at C=8 of seed 0; seed 1 has three times as much (mean 2x, std sqrt(2)x)
BASE = {
    ("peach", "both"): 1e-3,
    ("peach", "none"): 4e-3,
    ("peach", "sdf"): 1.5e-3,
    ("peach", "param"): 2e-3,
    ("oracle", "none"): 0.5e-3,
    ("no_context", "none"): 1e-2,
}
# encode_ms at C=8 and rollout_ms: inference time = their sum
SPEED = {"peach": (50.0, 100.0), "oracle": (1.0, 100.0), "no_context": (0.003, 90.0)}


def _write_run(d: Path, scene, method, aux, seed, mse8, speed, sizes=SMALL, augment=True, steps=10):
    d.mkdir(parents=True)
    flat = method != "peach"  # only PEACH gets better with more context
    mse = {str(c): mse8 * (1.0 if flat else 1 + (8 - c) / 8) for c in range(1, 9)}
    enc, roll = speed
    metrics = {
        "scene": scene,
        "method": method,
        "encoder": method,
        "aggregator": "softmax",
        "simulator": "mango",
        "aux": aux,
        "seed": seed,
        "preset": "small",
        "n_params": {"encoder": 1, "simulator": 2, "aux": 0, "total": 3},
        "train": {"steps": steps, "wall_s": 1.0},
        "test": {
            "rollout_mse": mse,
            # grows 10x from the first to the last of 10 steps
            "rollout_mse_per_step": [mse8 * (1 + t) / 10 for t in range(10)],
            "param_mse": None,
            **({"point_to_mesh": {"mean": 0.5 * mse8**0.5}} if method == "peach" else {}),
        },
        "speed": {"encode_ms": {"1": enc / 8, "8": enc}, "rollout_ms": roll, "device": "cpu"},
    }
    (d / "metrics.json").write_text(json.dumps(metrics))
    (d / "config.yaml").write_text(
        f"scene:\n  name: {scene}\nmethod_name: {method}\naux:\n  name: {aux}\n"
        f"augment:\n  enabled: {str(augment).lower()}\nseed: {seed}\n"
        f"experiment_name: synth\nsizes:\n" + "".join(f"  {k}: {v}\n" for k, v in sizes.items())
    )


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    """2 scenes x 3 methods x 2 seeds, PEACH with 4 aux settings; scene_a also has PEACH
    with augmentation off and a bigger PEACH; plus two broken metrics files."""
    root = tmp_path_factory.mktemp("sweep")
    for k, scene in enumerate(("scene_a", "scene_b")):
        scale = 10.0**k
        for (method, aux), base in BASE.items():
            for seed in (0, 1):
                mse8 = base * scale * (1 + 2 * seed)
                d = root / f"sweep{k}" / f"{method}_aux-{aux}_seed{seed}"
                _write_run(d, scene, method, aux, seed, mse8, SPEED[method])
        if scene == "scene_a":
            for seed in (0, 1):
                _write_run(
                    root / "extra" / f"peach_noaug_seed{seed}",
                    scene,
                    "peach",
                    "both",
                    seed,
                    5e-3 * (1 + 2 * seed),
                    SPEED["peach"],
                    augment=False,
                )
                _write_run(
                    root / "extra" / f"peach_big_seed{seed}",
                    scene,
                    "peach",
                    "both",
                    seed,
                    0.25e-3 * (1 + 2 * seed),
                    (100.0, 300.0),
                    sizes=BIG,
                )
    (root / "broken").mkdir()
    (root / "broken" / "metrics.json").write_text("{not json")
    (root / "incomplete").mkdir()
    (root / "incomplete" / "metrics.json").write_text(json.dumps({"scene": "scene_a"}))
    return root


@pytest.fixture(scope="module")
def report(sweep, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return build_report([sweep], out, fem_seconds={"scene_a": 0.5})


NAMES = ["main_results", "context_size", "ablations", "speed_accuracy", "stability", "sizing"]


def _cell(md: str, row: str, col: str) -> str:
    """The cell of a Markdown table in ``md`` at the row whose first cell is ``row``."""
    lines = [ln for ln in md.splitlines() if ln.startswith("|")]
    for i, ln in enumerate(lines):
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if cells[0] == row:
            split = ([c.strip() for c in h.strip("|").split("|")] for h in reversed(lines[:i]))
            header = next(h for h in split if col in h)
            return cells[header.index(col)]
    raise AssertionError(f"no row {row!r} in\n{md}")


def test_sizing_picks_the_big_model_when_the_small_one_is_far_off(report):
    md = (report.out / "sizing.md").read_text()
    # PEACH big: mean MSE 0.5e-3; PEACH small: 2e-3, not within 10 % of the best
    assert "Chosen: **enc128-sim128x15**" in md and "enc64-sim48x8" in md


def test_every_file_is_written(report):
    out = report.out
    expected = {f"{n}.{e}" for n in NAMES for e in ("md", "png")} | {"index.md"}
    assert {p.name for p in report.files} == expected
    for name in expected:
        assert (out / name).stat().st_size > 0, name
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    index = (out / "index.md").read_text()
    for n in NAMES:
        assert f"({n}.md)" in index and f"({n}.png)" in index
    assert "28 runs read" in index and "2 skipped" in index
    assert "unreadable JSON" in index and "missing keys: method, test.rollout_mse" in index
    # runs without `stability` and latents.npz: no latent section, stability as before
    assert "Latent space: not written — no run has a latents.npz" in index
    assert "Qualitative: not written — no run has a qualitative.npz" in index
    assert not list(out.glob("qualitative*"))
    assert not (out / "latent_space.md").exists() and not (out / "latent_space.png").exists()
    stab = (out / "stability.md").read_text()
    assert "diverged" not in stab and "noise" not in stab and "###" not in stab


def test_paper_comparison_sets_our_ratios_beside_the_papers(tmp_path):
    # seed 1 has three times seed 0's MSE, so every per-seed ratio equals the ratio of means
    base = {"peach": 1e-3, "oracle": 0.5e-3, "no_context": 1e-2}
    for method, mse in base.items():
        for seed in (0, 1):
            d = tmp_path / "runs" / f"{method}_seed{seed}"
            aux = "both" if method == "peach" else "none"
            _write_run(d, "deforming_block", method, aux, seed, mse * (1 + 2 * seed), SPEED[method])
    rep = build_report([tmp_path / "runs"], tmp_path / "out")
    md = (tmp_path / "out" / "paper_comparison.md").read_text()
    # PEACH's seeds (1e-3, 3e-3) lie below No Context's (1e-2, 3e-2): 1/10, paper 1/35
    assert _cell(md, "PEACH / No Context", "ours") == "1/10 (1/10 to 1/10, n=2)"
    assert _cell(md, "PEACH / No Context", "paper") == "1/35"
    assert _cell(md, "PEACH / No Context", "order (ours)") == "below, as in the paper"
    # PEACH (1e-3, 3e-3) against the Oracle (0.5e-3, 1.5e-3): the seed ranges overlap
    assert _cell(md, "PEACH / Oracle", "ours") == "2 (2 to 2, n=2)"
    assert _cell(md, "PEACH / Oracle", "paper") == "1.13"
    assert _cell(md, "PEACH / Oracle", "order (ours)") == "overlap: not ordered"
    assert "PSTNet" not in md  # ratios need both methods' runs
    assert rep.sections["paper_comparison"].files[1].read_bytes()[:4] == b"\x89PNG"


def test_ood_runs_are_compared_with_the_papers_ood_split(tmp_path):
    base = {"peach": 1e-3, "oracle": 0.5e-3, "no_context": 1e-2}
    for method, mse in base.items():
        d = tmp_path / "runs" / f"{method}_seed0"
        _write_run(d, "deforming_block", method, "none", 0, mse, SPEED[method])
        m = json.loads((d / "metrics.json").read_text())
        m["test_split"] = "test_ood"
        (d / "metrics.json").write_text(json.dumps(m))
    build_report([tmp_path / "runs"], tmp_path / "out")
    md = (tmp_path / "out" / "paper_comparison.md").read_text()
    assert "(test_ood)" in md
    # the paper's OOD table: PEACH 5.9e-6, Oracle 4.2e-6, No Context 1.36e-4
    assert _cell(md, "PEACH / No Context", "paper") == "1/23"
    assert _cell(md, "PEACH / Oracle", "paper") == "1.4"


def test_aux_ablation_sets_the_papers_ablation_beside_ours(tmp_path):
    for (method, aux), mse in BASE.items():
        d = tmp_path / "runs" / f"{method}_{aux}"
        _write_run(d, "sheet_deformation", method, aux, 0, mse, SPEED[method])
    build_report([tmp_path / "runs"], tmp_path / "out")
    abl = (tmp_path / "out" / "ablations.md").read_text()
    # paper, Sheet: both 1.45e-7 is the best; none 2.91e-5 is 200x it; ours none is 4x both
    assert _cell(abl, "none", "× best") == "4.00"
    assert _cell(abl, "none", "paper × best") == "200.69"
    assert _cell(abl, "both", "paper × best") == "1.00"
    assert _cell(abl, "*Oracle* (reference)", "paper × best") == "—"


def test_paper_comparison_needs_a_scene_of_the_paper(report):
    index = (report.out / "index.md").read_text()
    assert "Ours vs. paper: not written — no scene of the paper" in index
    assert not (report.out / "paper_comparison.md").exists()


def test_tables_hold_mean_and_std_over_seeds(report):
    main = (report.out / "main_results.md").read_text()
    # PEACH aux=both, scene_a, C=8: seeds 1e-3 and 3e-3 -> mean 2e-3, sample std sqrt(2)e-3
    assert _cell(main, "Scene A", "PEACH") == "2.00e-03 ± 1.41e-03 (n=2)"
    assert _cell(main, "Scene B", "No Context") == "2.00e-01 ± 1.41e-01 (n=2)"
    g = next(
        g
        for g in report.sections["main_results"].data["rows"]["scene_a"]
        if g.key.method == "peach"
    )
    assert (g.key.aux, g.key.augment, g.key.size) == ("both", True, "enc64-sim48x8")
    s = g.mse()
    assert (
        s.n == 2 and s.mean == pytest.approx(2e-3) and s.std == pytest.approx(math.sqrt(2) * 1e-3)
    )
    # C=1 is (1 + 7/8) times C=8 for PEACH
    ctx = (report.out / "context_size.md").read_text()
    assert "3.75e-03 ± 2.65e-03 (n=2)" in ctx
    abl = (report.out / "ablations.md").read_text()
    assert "aux loss" in abl and "augmentation" in abl
    assert "| none | 8 | 0, 1 | 8.00e-03 ± 5.66e-03 (n=2) |" in abl
    stab = (report.out / "stability.md").read_text()
    assert "10 ± 0 (n=2)" in stab  # final / first step


def test_size_label_names_widths_and_time_patch():
    sizes = {"encoder_width": 64, "simulator_width": 48, "simulator_blocks": 8}
    cfg = {"sizes": sizes, "simulator": {"hparams": {"time_patch": 1}}}
    assert size_label(cfg, {}) == "enc64-sim48x8"
    cfg["simulator"]["hparams"]["time_patch"] = 4
    assert size_label(cfg, {}) == "enc64-sim48x8-t4"
    # a simulator without the option (MGN) gets no suffix from the scene's size
    mgn = {"sizes": {**sizes, "simulator_time_patch": 4}, "simulator": {"hparams": {}}}
    assert size_label(mgn, {}) == "enc64-sim48x8"
    assert size_label(None, {"preset": "small"}) == "preset-small"


def test_method_colours_identical_across_plots(report):
    seen: dict[str, set[str]] = {}
    assert all(report.sections[n].written for n in NAMES)
    for name, sec in report.sections.items():
        for m, cols in sec.colors.items():
            assert cols == {method_color(m)}, (name, m, cols)
            seen.setdefault(m, set()).update(cols)
    assert set(seen) == {"peach", "oracle", "no_context"}
    assert all(len(c) == 1 for c in seen.values())
    assert method_color("peach") == METHOD_COLORS["peach"]
    assert len(set(METHOD_COLORS.values())) == len(METHOD_COLORS)


def test_fallback_colour_is_deterministic():
    here = method_color("my_lab_encoder")
    assert here in FALLBACK_COLORS and here not in METHOD_COLORS.values()
    code = "from peach.report.style import method_color; print(method_color('my_lab_encoder'))"
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert other.stdout.strip() == here  # same in another process (no salted hash)


def test_pareto_front_is_the_non_dominated_points(report):
    panel = next(
        p for p in report.sections["speed_accuracy"].data["panels"] if p["scene"] == "scene_a"
    )
    pts = panel["points"]
    front = {(pts[i]["group"].key.method, pts[i]["group"].key.size) for i in panel["front"]}
    # no_context (90 ms, 2e-2), oracle (101 ms, 1e-3), big PEACH (400 ms, 5e-4);
    # small PEACH (150 ms, 2e-3) is slower and worse than the oracle
    assert front == {
        ("no_context", "enc64-sim48x8"),
        ("oracle", "enc64-sim48x8"),
        ("peach", "enc128-sim128x15"),
    }
    assert len(pts) == 4
    assert panel["fem_ms"] == pytest.approx(500.0)
    assert "FEM generator: 500.0 ms" in (report.out / "speed_accuracy.md").read_text()

    pts = [(1, 5), (2, 3), (2, 4), (3, 3), (4, 1), (5, 1), (4, 1), (float("nan"), 0.1)]
    assert pareto_front(pts) == [0, 1, 4, 6]  # ties are both kept, NaN never
    assert pareto_front([]) == []


def test_cli_writes_report_and_prints_files(sweep, tmp_path):
    out = tmp_path / "rep"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "peach.cli.report",
            str(sweep / "sweep0"),
            str(sweep / "extra"),
            "--out",
            str(out),
            "--fem-seconds",
            "scene_a=0.5",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr
    assert str(out) in p.stdout
    for n in NAMES:
        assert (out / f"{n}.png").is_file()
        assert str(out / f"{n}.md") in p.stdout
    assert "16 runs read" in (out / "index.md").read_text()


def test_bad_paths_exit_2_naming_the_path(tmp_path, capsys):
    missing = tmp_path / "no_such_runs"
    p = subprocess.run(
        [sys.executable, "-m", "peach.cli.report", str(missing), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and str(missing) in p.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(SystemExit) as exc:
        cli_main([str(empty), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert str(empty) in err and "no metrics.json" in err
    with pytest.raises(SystemExit) as exc:
        cli_main([str(DEMO), "--out", str(tmp_path / "o"), "--fem-seconds", "deforming_block"])
    assert exc.value.code == 2


def test_real_demo_runs(tmp_path):
    """The demo's two seed-0 runs, as committed, side by side in one folder; the table holds
    their C = 8 test MSE."""
    demo = tmp_path / "demo_runs"
    demo.mkdir()
    for name in ("peach_seed0_metrics.json", "no_context_seed0_metrics.json"):
        (demo / name).write_bytes((DEMO / name).read_bytes())
    coll = collect([demo])
    assert sorted(r.method for r in coll.runs) == ["no_context", "peach"] and not coll.skipped
    out = tmp_path / "demo"
    (out).mkdir()
    (out / "ablations.png").write_bytes(b"stale")  # from an earlier report: removed
    rep = build_report([demo], out, fem_seconds={"deforming_block": 0.31})
    assert not rep.sections["ablations"].written
    assert not (out / "ablations.png").exists() and not (out / "ablations.md").exists()
    index = (out / "index.md").read_text()
    assert "2 runs read" in index and "Ablations: not written" in index
    assert "Qualitative: not written — no run has a qualitative.npz" in index
    main = (out / "main_results.md").read_text()
    for label, name in (("PEACH", "peach"), ("No Context", "no_context")):
        path = DEMO / f"{name}_seed0_metrics.json"
        mse8 = json.loads(path.read_text())["test"]["rollout_mse"]["8"]
        assert _cell(main, "Deforming Block", label) == f"{mse8:.2e} (n=1)"
    for n in ("main_results", "context_size", "speed_accuracy", "stability"):
        assert (out / f"{n}.png").is_file()
    speed = (out / "speed_accuracy.md").read_text()
    sp = json.loads((DEMO / "peach_seed0_metrics.json").read_text())["speed"]
    assert f"{sp['encode_ms']['8'] + sp['rollout_ms']:.1f}" in speed  # encoding (C=8) + rollout


def _add_outputs(d: Path, stability="absent", latents=None) -> None:
    """Give the run in ``d`` a ``stability`` block (``None``: null) and a latents.npz."""
    if stability != "absent":
        m = json.loads((d / "metrics.json").read_text())
        m["stability"] = stability
        (d / "metrics.json").write_text(json.dumps(m))
    if isinstance(latents, dict):
        np.savez(d / "latents.npz", **latents)
    elif latents is not None:
        (d / "latents.npz").write_bytes(latents)


def _stability_block(mse8: float, diverged: float, flat: bool) -> dict:
    noise = {"0.0": 1, "0.005": 1.5, "0.01": 2, "0.02": 4, "0.05": 10}
    dropout = {"0.0": 1, "0.25": 1.2, "0.5": 2, "0.75": 5}
    return {
        "context_size": 8,
        "diverge_factor": 10.0,
        "diverged_fraction": diverged,
        "noise": {k: mse8 * (1 if flat else v) for k, v in noise.items()},
        "dropout": {k: mse8 * (1 if flat else v) for k, v in dropout.items()},
    }


@pytest.fixture(scope="module")
def robust(tmp_path_factory):
    """scene_a: PEACH (stability, latents of seed 0), Oracle (stability, no latents) and
    No Context (stability null / absent), 2 seeds each; scene_b: one old-style PEACH run
    with a broken latents.npz."""
    root = tmp_path_factory.mktemp("robust")
    rng = np.random.default_rng(0)
    youngs = rng.uniform(1e4, 1e5, 24)  # raw physical units
    poisson = rng.uniform(0.2, 0.45, 24)
    z = (youngs - youngs.mean()) / youngs.std()
    latents = np.outer(z, rng.normal(size=8)) + 0.05 * rng.normal(size=(24, 8))
    lat = {
        "latents": latents.astype(np.float32),
        "params": np.stack([youngs, poisson], axis=1).astype(np.float32),
        "param_names": np.array(["youngs_modulus", "poisson_ratio"]),
    }
    for seed in (0, 1):
        for method, div in (("peach", 0.1 + 0.2 * seed), ("oracle", 0.0), ("no_context", None)):
            mse8 = BASE[(method, "both" if method == "peach" else "none")] * (1 + 2 * seed)
            d = root / f"{method}_seed{seed}"
            aux = "both" if method == "peach" else "none"
            _write_run(d, "scene_a", method, aux, seed, mse8, SPEED[method])
            if method == "no_context":
                _add_outputs(d, stability=None if seed == 0 else "absent")
            else:
                # seed 1's latents are never read: the first seed is taken
                latents = (lat if seed == 0 else b"not npz") if method == "peach" else None
                _add_outputs(d, _stability_block(mse8, div, method == "oracle"), latents)
    d = root / "old_b"
    _write_run(d, "scene_b", "peach", "both", 0, 1e-3, SPEED["peach"])
    _add_outputs(d, latents=b"not npz")
    out = tmp_path_factory.mktemp("robust_report")
    return build_report([root], out)


def test_stability_noise_dropout_and_divergence(robust):
    out = robust.out
    for n in ("stability", "latent_space"):
        assert (out / f"{n}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({n}.md)" in (out / "index.md").read_text()
    stab = (out / "stability.md").read_text()
    # diverged fraction per seed 0.1 and 0.3: mean 0.2, sample std 0.14
    assert _cell(stab, "PEACH", "diverged fraction") == "0.2 ± 0.14 (n=2)"
    assert _cell(stab, "Oracle", "diverged fraction") == "0 ± 0 (n=2)"
    assert _cell(stab, "No Context", "diverged fraction") == "—"
    assert _cell(stab, "PEACH", "growth final/first") == "10 ± 0 (n=2)"  # per-step kept
    scene_a, scene_b = stab.split("## Scene B")
    assert "### Scene A: MSE under test-time point-cloud noise" in scene_a
    assert "### Scene A: MSE under point dropout" in scene_a
    assert "σ=0.005" in scene_a and "drop 0.75" in scene_a
    assert "2.00e-02 ± 1.41e-02 (n=2)" in scene_a  # PEACH at noise 0.05: 10x the clean MSE
    assert "diverged" not in scene_b and "###" not in scene_b  # old run: table as before
    g = next(
        g for g in robust.sections["stability"].data["rows"]["scene_a"] if g.key.method == "peach"
    )
    levels, stats = g.robustness("dropout")
    assert levels == [0.0, 0.25, 0.5, 0.75] and stats[-1].mean == pytest.approx(1e-2)
    for name in ("stability", "latent_space"):
        for m, cols in robust.sections[name].colors.items():
            assert cols == {method_color(m)}, (name, m, cols)
    assert set(robust.sections["stability"].colors) == {"peach", "oracle", "no_context"}


def test_latent_space_pca_tracks_the_parameter(robust):
    sec = robust.sections["latent_space"]
    assert sec.written and set(sec.colors) == {"peach"}
    (entry,) = sec.data["entries"]  # Oracle and No Context have no latent
    assert entry["run"].seed == 0 and entry["run"].run_dir.name == "peach_seed0"
    lat = (robust.out / "latent_space.md").read_text()
    assert float(_cell(lat, "PEACH", "corr(PC1, youngs_modulus)")) > 0.95
    assert float(_cell(lat, "PEACH", "corr(PC1, poisson_ratio)")) < 0.5
    assert float(_cell(lat, "PEACH", "explained PC1").rstrip("%")) > 90
    assert "peach_seed0/latents.npz" in _cell(lat, "PEACH", "run")
    # scene_b's broken file is reported, not fatal
    assert "old_b/latents.npz" in lat and "not an .npz archive" in lat
    assert "left out of latent_space" in (robust.out / "index.md").read_text()
    assert isinstance(
        load_latents(entry["run"].latents_path.parent.parent / "old_b" / "latents.npz"), str
    )
    # PCA: centred, sign fixed by the largest loading, ratios of the variance
    x = np.array([[0.0, 0.0], [2.0, 0.2], [4.0, -0.2], [6.0, 0.0]])
    scores, (r1, r2) = pca2(x)
    assert scores[:, 0] == pytest.approx([-3, -1, 1, 3], abs=0.02)
    assert r1 + r2 == pytest.approx(1.0) and r1 > 0.99


def test_runs_that_differ_only_in_steps_are_separate_groups(tmp_path):
    """A 2,000- and a 4,000-step PEACH run are two groups (not two seeds of one); labels name
    the steps only where they tell groups apart."""
    root = tmp_path / "runs"
    _write_run(root / "p2k", "scene_a", "peach", "both", 0, 2e-3, SPEED["peach"], steps=2000)
    _write_run(root / "p4k", "scene_a", "peach", "both", 0, 1e-3, SPEED["peach"], steps=4000)
    _write_run(
        root / "nc", "scene_a", "no_context", "none", 0, 1e-2, SPEED["no_context"], steps=2000
    )
    rep = build_report([root], tmp_path / "out")
    peach = sorted((g for g in rep.groups if g.key.method == "peach"), key=lambda g: g.key.steps)
    assert [(g.key.steps, g.n) for g in peach] == [(2000, 1), (4000, 1)]
    assert [g.size_text for g in peach] == [
        "enc64-sim48x8, 2000 steps",
        "enc64-sim48x8, 4000 steps",
    ]
    nc = next(g for g in rep.groups if g.key.method == "no_context")
    assert nc.size_text == "enc64-sim48x8" and "steps" not in nc.label()
    main = (rep.out / "main_results.md").read_text()
    assert "enc64-sim48x8, 4000 steps" in main and "1.00e-03 (n=1)" in main
    # the bar shows the steps most methods of the scene share, and no seed is repeated
    (shown,) = [
        g for g in rep.sections["main_results"].data["rows"]["scene_a"] if g.key.method == "peach"
    ]
    assert shown.key.steps == 2000
    assert _cell(main, "Scene A", "PEACH") == "2.00e-03 (n=1)"
    index = (rep.out / "index.md").read_text()
    assert "3 runs read in 3 groups" in index and "repeated seeds" not in index
    assert _cell(index, "`" + str(root / "p4k" / "metrics.json") + "`", "steps") == "4000"


def _mesh_2d(nx=4, ny=3):
    """A block grid (free nodes, bottom row clamped) and a scripted collider triangle fan
    above it: pos [N, 2], cells [F, 3], node_type [N]."""
    x, y = np.meshgrid(np.linspace(0, 1, nx), np.linspace(0, 0.6, ny))
    pos = np.stack([x.ravel(), y.ravel()], axis=1)
    cells = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a = j * nx + i
            cells += [[a, a + 1, a + nx], [a + 1, a + nx + 1, a + nx]]
    node_type = np.where(pos[:, 1] == 0, 1, 0)
    n0 = len(pos)
    ang = np.linspace(0, 2 * np.pi, 9)[:-1]
    ring = np.stack([0.5 + 0.15 * np.cos(ang), 0.85 + 0.15 * np.sin(ang)], axis=1)
    pos = np.concatenate([pos, [[0.5, 0.85]], ring])
    cells += [[n0, n0 + 1 + k, n0 + 1 + (k + 1) % 8] for k in range(8)]
    return pos, np.array(cells), np.concatenate([node_type, np.full(9, 2)])


def _mesh_3d(n=4):
    """A sheet in the xy plane (edge nodes clamped) and a rigid tetrahedron (node_type 3)."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    cells = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            cells += [[a, a + 1, a + n], [a + 1, a + n + 1, a + n]]
    edge = (pos[:, 0] == 0) | (pos[:, 0] == 1) | (pos[:, 1] == 0) | (pos[:, 1] == 1)
    n0 = len(pos)
    tet = np.array([[0.4, 0.4, 0.3], [0.6, 0.4, 0.3], [0.5, 0.6, 0.3], [0.5, 0.5, 0.5]])
    pos = np.concatenate([pos, tet])
    cells += [[n0 + a, n0 + b, n0 + c] for a, b, c in ((0, 1, 2), (0, 1, 3), (1, 2, 3), (0, 2, 3))]
    return pos, np.array(cells), np.concatenate([np.where(edge, 1, 0), np.full(4, 3)])


def _qualitative(mesh, eps, T=11, task=0, target=8, consumes="points", scale=0.5):
    """qualitative.npz arrays: the mesh moving, ``pred`` = truth + eps * t on every axis of
    the predicted nodes, so the MSE at frame t is (eps t / scale)^2."""
    pos, cells, node_type = mesh
    D = pos.shape[1]
    t = np.arange(T)[:, None, None]
    moving = (node_type != 1)[None, :, None]
    truth = pos[None] + moving * 0.02 * t * np.sin(pos[None] * 3.0)
    pred = truth + ((node_type == 0) | (node_type == 3))[None, :, None] * eps * t
    rng = np.random.default_rng(task)
    C, K, P = 3, 4, 20
    return {
        "truth": truth.astype(np.float32),
        "pred": pred.astype(np.float32),
        "cells": cells,
        "node_type": node_type,
        "context_pc": rng.uniform(0, 1, (C, K, P, D)).astype(np.float32),
        "context_pc_type": (np.arange(P) >= 15)
        .astype(np.int64)[None, None]
        .repeat(C, 0)
        .repeat(K, 1),
        "context_frames": np.arange(0, T, 3)[:K],
        "task": np.int64(task),
        "target": np.int64(target),
        "pos_mean": np.zeros(D),
        "pos_scale": np.float64(scale),
        "consumes": np.array(consumes),
    }


@pytest.fixture(scope="module")
def qual(tmp_path_factory):
    """scene_a (2D): PEACH (2 seeds), No Context (reads no cloud), Oracle (no file), MaNGO
    (another test trajectory); scene_b (3D): PEACH and No Context with a broken file."""
    root = tmp_path_factory.mktemp("qual")
    m2, m3 = _mesh_2d(), _mesh_3d()
    runs = [
        ("scene_a", "peach", "both", 0, _qualitative(m2, 0.01)),
        ("scene_a", "peach", "both", 1, _qualitative(m2, 0.5)),  # not drawn: seed 0 is
        ("scene_a", "no_context", "none", 0, _qualitative(m2, 0.03, consumes="none")),
        ("scene_a", "oracle", "none", 0, None),
        ("scene_a", "mango", "param", 0, _qualitative(m2, 0.02, task=1, consumes="mesh")),
        ("scene_b", "peach", "both", 0, _qualitative(m3, 0.01)),
        ("scene_b", "no_context", "none", 0, b"not npz"),
    ]
    for scene, method, aux, seed, z in runs:
        d = root / f"{scene}_{method}_seed{seed}"
        _write_run(d, scene, method, aux, seed, 1e-3, SPEED.get(method, (1.0, 10.0)))
        if isinstance(z, dict):
            np.savez(d / "qualitative.npz", **z)
        elif z is not None:
            (d / "qualitative.npz").write_bytes(z)
    out = tmp_path_factory.mktemp("qual_report")
    (out / "qualitative_old_scene.png").write_bytes(b"stale")  # an earlier report's
    return build_report([root], out)


def test_qualitative_panel_per_scene(qual):
    out = qual.out
    sec = qual.sections["qualitative"]
    assert sec.written
    names = sorted(p.name for p in sec.files)
    # two scenes: one figure each, named after the scene
    assert names == ["qualitative.md", "qualitative_scene_a.png", "qualitative_scene_b.png"]
    for n in names[1:]:
        data = (out / n).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert not (out / "qualitative_old_scene.png").exists()
    index = (out / "index.md").read_text()
    assert "[qualitative_scene_a](qualitative_scene_a.png)" in index and "(qualitative.md)" in index
    md = (out / "qualitative.md").read_text()
    scene_a, scene_b = md.split("## Scene B")
    # scene_a: PEACH's first seed and No Context drawn; MaNGO wrote another trajectory
    assert _cell(scene_a, "PEACH", "seed") == "0" and "scene_a_peach_seed0" in scene_a
    assert _cell(scene_a, "No Context", "encoder reads") == "none"
    assert "MaNGO" not in _table_rows(scene_a) and "Oracle" not in _table_rows(scene_a)
    assert "Frames drawn: 0, 2, 4, 6, 8, 10." in scene_a
    # pred = truth + eps t on the predicted nodes, scale 0.5: MSE(t) = (eps t / 0.5)^2
    assert _cell(scene_a, "PEACH", "MSE t=10") == f"{(0.01 * 10 / 0.5) ** 2:.2e}"
    assert _cell(scene_a, "No Context", "MSE t=4") == f"{(0.03 * 4 / 0.5) ** 2:.2e}"
    assert _cell(scene_a, "PEACH", "MSE t=0") == "0.00e+00"
    assert (
        "D = 3" in scene_b and _cell(scene_b, "PEACH", "MSE t=2") == f"{(0.01 * 2 / 0.5) ** 2:.2e}"
    )
    notes = md.split("## Not drawn")[1]
    assert "scene_a_mango_seed0/qualitative.npz" in notes and "another test trajectory" in notes
    assert "scene_b_no_context_seed0/qualitative.npz" in notes and "not an .npz archive" in notes
    assert "scene_a: oracle — no run has a qualitative.npz" in notes
    assert "left out of qualitative" in index
    # the same method colours as every other plot; scenes never mixed in one figure
    for name, s in qual.sections.items():
        for m, cols in s.colors.items():
            assert cols == {method_color(m)}, (name, m, cols)
    assert set(sec.colors) == {"peach", "no_context"}
    for p in sec.data["panels"]:
        assert {e["group"].key.scene for e in p["entries"]} == {p["scene"]}


def _table_rows(md: str) -> str:
    return "\n".join(ln.split("|")[1] for ln in md.splitlines() if ln.startswith("| "))


def test_qualitative_one_scene_file_name_and_loader(qual, tmp_path):
    root = tmp_path / "one"
    _write_run(root / "p", "scene_a", "peach", "both", 0, 1e-3, SPEED["peach"])
    np.savez(root / "p" / "qualitative.npz", **_qualitative(_mesh_2d(), 0.01))
    rep = build_report([root], tmp_path / "out")
    assert [p.name for p in rep.sections["qualitative"].files] == [
        "qualitative.md",
        "qualitative.png",
    ]
    assert "([plot](qualitative.png))" in (rep.out / "index.md").read_text()
    assert frame_indices(11) == [0, 2, 4, 6, 8, 10] and frame_indices(12) == [0, 2, 4, 7, 9, 11]
    assert frame_indices(3) == [0, 1, 2]
    z = _qualitative(_mesh_2d(), 0.01)
    np.savez(tmp_path / "bad.npz", **{**z, "pred": z["pred"][:, :3]})
    assert "pred has shape" in load_qualitative(tmp_path / "bad.npz")
    np.savez(tmp_path / "obj.npz", **{**z, "task": np.array([None], dtype=object)})
    assert "Python objects" in load_qualitative(tmp_path / "obj.npz")
    # C comes from n_context where stored (runs keep one context cloud), else the clouds
    np.savez(tmp_path / "all.npz", **z)
    assert load_qualitative(tmp_path / "all.npz").n_context == 3
    one = {**z, "context_pc": z["context_pc"][:1], "context_pc_type": z["context_pc_type"][:1]}
    np.savez(tmp_path / "one.npz", **one, n_context=np.int64(8))
    assert load_qualitative(tmp_path / "one.npz").n_context == 8
    np.savez(tmp_path / "few.npz", **z, n_context=np.int64(2))
    assert "n_context is 2, fewer than the 3" in load_qualitative(tmp_path / "few.npz")
    # a later report with no qualitative.npz removes the figure and says why
    (root / "p" / "qualitative.npz").unlink()
    rep = build_report([root], tmp_path / "out")
    assert not (tmp_path / "out" / "qualitative.png").exists()
    assert (
        "Qualitative: not written — no run has a qualitative.npz"
        in (tmp_path / "out" / "index.md").read_text()
    )


def test_runs_differing_in_another_setting_are_not_averaged(tmp_path):
    """Two seeds at lr 1e-3 are one group; a run at lr 3e-3 is its own, named by the setting."""
    for name, seed, lr, mse in (("a", 0, 1e-3, 1e-3), ("b", 1, 1e-3, 3e-3), ("c", 0, 3e-3, 9e-3)):
        d = tmp_path / name
        _write_run(d, "scene_a", "peach", "both", seed, mse, SPEED["peach"])
        with (d / "config.yaml").open("a") as f:  # lr differs; jobs is bookkeeping
            f.write(f"trainer:\n  lr: {lr}\n  progress: false\njobs: {seed + 1}\n")
    groups = group_runs(collect([tmp_path]).runs)
    by = {g.key.variant: g for g in groups}
    assert sorted(by) == ["trainer.lr=0.001", "trainer.lr=0.003"]
    assert by["trainer.lr=0.001"].seeds == [0, 1]
    assert by["trainer.lr=0.001"].mse().mean == pytest.approx(2e-3)
    assert by["trainer.lr=0.003"].n == 1 and "trainer.lr=0.003" in by["trainer.lr=0.003"].label()
    # without the differing run the two seeds carry no variant label
    shutil.rmtree(tmp_path / "c")
    (g,) = group_runs(collect([tmp_path]).runs)
    assert g.key.variant == "" and g.n == 2


def test_the_shipped_default_variant_is_shown_before_an_older_one(tmp_path):
    """Two seeds of the mango_mesh encoder with ``displacement_scale=1.0`` and one with the
    shipped ``auto``: the main results show ``auto``, although the other has more seeds."""
    for name, seed, scale in (("old0", 0, 1.0), ("old1", 1, 1.0), ("new0", 0, "auto")):
        d = tmp_path / name
        _write_run(d, "scene_a", "mango", "param", seed, 1e-3, SPEED["peach"])
        with (d / "config.yaml").open("a") as f:
            f.write(f"encoder:\n  name: mango_mesh\n  hparams:\n    displacement_scale: {scale}\n")
    groups = group_runs(collect([tmp_path]).runs)
    by = {g.key.variant: g for g in groups}
    assert sorted(by) == [
        "encoder.hparams.displacement_scale=1.0",
        "encoder.hparams.displacement_scale=auto",
    ]
    assert by["encoder.hparams.displacement_scale=auto"].variant_default is True
    assert by["encoder.hparams.displacement_scale=1.0"].variant_default is False
    (shown,) = primary_groups(groups).values()
    assert shown.key.variant == "encoder.hparams.displacement_scale=auto" and shown.n == 1
    # keys the shipped configs do not fix (no such file, an interpolated value) are unknown
    assert is_default(["encoder.hparams.width"], {"encoder.name": "mango_mesh"}) is None
    assert (
        is_default(["encoder.hparams.x"], {"encoder.name": "nope", "encoder.hparams.x": 1}) is None
    )
    assert is_default(["trainer.lr"], None) is None
    # alone, the older default still names its setting: it is not shown as the current one
    shutil.rmtree(tmp_path / "new0")
    (g,) = group_runs(collect([tmp_path]).runs)
    assert g.n == 2 and g.key.variant == "encoder.hparams.displacement_scale=1.0"
    assert g.variant_default is False


def test_a_setting_older_configs_lack_compares_as_its_old_default(tmp_path):
    """A config written before simulator.hparams.normalize_inputs existed ran without it."""
    for name, seed, extra in (("old", 0, ""), ("new", 1, "    normalize_inputs: true\n")):
        d = tmp_path / name
        _write_run(d, "scene_a", "peach", "both", seed, 1e-3, SPEED["peach"])
        with (d / "config.yaml").open("a") as f:
            f.write(f"simulator:\n  hparams:\n    width: 48\n{extra}")
    by = {g.key.variant: g for g in group_runs(collect([tmp_path]).runs)}
    assert sorted(by) == [
        "simulator.hparams.normalize_inputs=False",
        "simulator.hparams.normalize_inputs=True",
    ]
    (tmp_path / "new" / "config.yaml").write_text(
        (tmp_path / "new" / "config.yaml")
        .read_text()
        .replace("normalize_inputs: true", "normalize_inputs: false")
    )
    (g,) = group_runs(collect([tmp_path]).runs)  # the old default written out: one group
    assert g.n == 2 and g.key.variant == ""


def test_speed_chart_takes_times_from_matching_bench_files(tmp_path):
    """The committed peach-bench files of the Deforming Block's small size match the demo's
    runs (same parameter counts) and replace the times the runs took while training."""
    demo = tmp_path / "demo_runs"
    demo.mkdir()
    for name in ("peach_seed0_metrics.json", "no_context_seed0_metrics.json"):
        (demo / name).write_bytes((DEMO / name).read_bytes())
    speed_dir = ROOT / "docs" / "results" / "speed"
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "peach.json").write_bytes(
        (speed_dir / "deforming_block_small_peach.json").read_bytes()
    )
    # the compiled timing of the same model sorts last but is not what the runs timed
    (bench / "peach_zcompiled.json").write_bytes(
        (speed_dir / "deforming_block_small_peach_compiled.json").read_bytes()
    )
    # nor is a timing of the same model on a GPU, however recent
    gpu = json.loads((speed_dir / "deforming_block_small_peach.json").read_text())
    gpu |= {"device": "cuda", "date": "2999-01-01", "rollout_ms_per_trajectory": {"1": 0.5}}
    (bench / "peach_zgpu.json").write_text(json.dumps(gpu))
    other = json.loads((speed_dir / "deforming_block_small_no_context.json").read_text())
    other["n_params"]["simulator"] += 1  # another model: must not match
    (bench / "other.json").write_text(json.dumps(other))
    (bench / "broken.json").write_text("{")
    partial = {"scene": "deforming_block", "method": "peach"}  # a peach-bench file cut short
    (bench / "partial.json").write_text(json.dumps(partial))
    (bench / "memory_chart.json").write_text(json.dumps({"rows": []}))  # another benchmark's
    rep = build_report([demo], tmp_path / "out", bench=[bench])
    (panel,) = rep.sections["speed_accuracy"].data["panels"]
    by = {pt["group"].key.method: pt for pt in panel["points"]}
    b = json.loads((bench / "peach.json").read_text())
    assert by["peach"]["x"].mean == pytest.approx(
        b["encode_ms"]["8"] + b["rollout_ms_per_trajectory"]["1"]
    )
    run = json.loads((DEMO / "no_context_seed0_metrics.json").read_text())["speed"]
    assert by["no_context"]["bench"] is None
    assert by["no_context"]["x"].mean == pytest.approx(run["encode_ms"]["8"] + run["rollout_ms"])
    text = (tmp_path / "out" / "speed_accuracy.md").read_text()
    assert "`peach.json`" in text and "peach-bench, 1 thread" in text
    assert (
        f"{b['fem_ms_per_trajectory']:.1f} ms per trajectory (from the `peach-bench` files)" in text
    )
    assert any("broken.json" in w and "left out" in w for w in rep.warnings)
    assert any("partial.json" in w and "'n_params'" in w for w in rep.warnings)
    (other_note,) = [w for w in rep.warnings if "memory_chart.json" in w]
    assert other_note.startswith("1 JSON file(s) under --bench are not peach-bench timings")
    with pytest.raises(ReportInputError, match="no_such"):
        build_report([demo], tmp_path / "out2", bench=[tmp_path / "no_such"])


def test_benchmark_run_pairs_are_collected(tmp_path):
    """``<method>_seed<k>.json`` with its config as ``<method>_seed<k>.yaml`` is a run; a JSON
    file without a YAML beside it (a bench file) is not."""
    d = tmp_path / "benchmark" / "deforming_block"
    d.mkdir(parents=True)
    for name in ("peach_seed0", "no_context_seed0"):
        (d / f"{name}.json").write_bytes((DEMO / f"{name}_metrics.json").read_bytes())
        (d / f"{name}.yaml").write_bytes((DEMO / f"{name}_config.yaml").read_bytes())
    (d / "bench.json").write_text("{}")
    coll = collect([tmp_path / "benchmark"])
    assert sorted(r.method for r in coll.runs) == ["no_context", "peach"] and not coll.skipped
    assert all(r.config_path == r.metrics_path.with_suffix(".yaml") for r in coll.runs)
    assert all(r.size.startswith("enc") for r in coll.runs)  # the size label read the config


def test_point_to_mesh_is_reported_where_runs_measured_it(report):
    md = (report.out / "main_results.md").read_text()
    rows = md.split("## All groups")[1]
    rows = [ln.split("|")[1:-1] for ln in rows.splitlines() if ln.startswith("| Scene")]
    assert rows, "no group rows"
    peach = [r for r in rows if r[1].strip() == "PEACH"]
    others = [r for r in rows if r[1].strip() != "PEACH"]
    assert peach and others
    assert all(r[-1].strip() not in ("—", "") for r in peach)
    assert all(r[-1].strip() == "—" for r in others)


def test_test_time_optimisation_is_a_point_of_the_speed_chart(sweep, tmp_path):
    tto = tmp_path / "tto.json"
    tto.write_text(json.dumps({
        "scene": "scene_a", "method": "oracle",
        "tto": {"rollout_mse": 1.5e-3, "fit_seconds_per_task": 40.0, "iters": 50, "init": "zeros"},
        "encoder": {"rollout_seconds_per_target": 0.05},
    }))  # fmt: skip
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"scene": "scene_a", "tto": {"rollout_mse": "x"}}))
    rep = build_report([sweep], tmp_path / "out", tto=[tto, bad])
    md = (rep.out / "speed_accuracy.md").read_text()
    row = next(ln for ln in md.splitlines() if ln.startswith("| TTO on Oracle"))
    assert "| 40050.0 |" in row and "| 0.0015 |" in row, row  # fit + one rollout, in ms
    assert "tto.json" in row and "50 steps" in row
    assert any("bad.json" in w and "tto.rollout_mse" in w for w in rep.warnings)
    with pytest.raises(ReportInputError, match="--tto"):
        build_report([sweep], tmp_path / "out2", tto=[tmp_path / "missing.json"])


def test_settings_added_for_run_directories_also_compare_as_their_old_default(tmp_path):
    """simulator.hparams.latent_init came after runs were saved: a run without it is a
    'default' run, apart from a zero-initialised one and averaged with a 'default' one."""
    for name, seed, extra in (("old", 0, ""), ("new", 1, "    latent_init: zero\n")):
        d = tmp_path / name
        _write_run(d, "scene_a", "peach", "both", seed, 1e-3, SPEED["peach"])
        with (d / "config.yaml").open("a") as f:
            f.write(f"simulator:\n  hparams:\n    width: 48\n{extra}")
    by = {g.key.variant: g for g in group_runs(collect([tmp_path]).runs)}
    assert sorted(by) == [
        "simulator.hparams.latent_init=default",
        "simulator.hparams.latent_init=zero",
    ]
    cfg = tmp_path / "new" / "config.yaml"
    cfg.write_text(cfg.read_text().replace("latent_init: zero", "latent_init: default"))
    (g,) = group_runs(collect([tmp_path]).runs)
    assert g.n == 2 and g.key.variant == ""


@pytest.mark.parametrize(
    "aux, losses, groups",
    [("none", "", 1), ("param", "  losses:\n    param:\n      scale: 0.02\n", 2)],
)
def test_aux_schedule_splits_seeds_only_where_an_aux_loss_exists(tmp_path, aux, losses, groups):
    """A scene default that delays the aux losses changes nothing for a method without one:
    its runs from before and after the change are seeds of one group."""
    for seed, start in ((0, 0), (1, 3000)):
        d = tmp_path / f"run{seed}"
        _write_run(d, "scene_a", "oracle", aux, seed, 1e-3, SPEED["peach"])
        cfg = (d / "config.yaml").read_text()
        schedule = f"  weight: 1.0\n  start_step: {start}\n  ramp_steps: {start // 3}\n{losses}"
        cfg = cfg.replace(f"aux:\n  name: {aux}\n", f"aux:\n  name: {aux}\n{schedule}")
        (d / "config.yaml").write_text(cfg + f"  aux_start_step: {start}\n")
    found = group_runs(collect([tmp_path]).runs)
    assert len(found) == groups, [g.key.variant for g in found]
    if groups == 2:
        assert all("aux.start_step" in g.key.variant for g in found)


def test_a_step_count_from_the_command_line_or_the_scene_default_is_one_group(tmp_path):
    """``trainer.max_steps=16000`` on the command line and a scene default of 16,000 steps
    differ only in ``sizes.max_steps``; a different ``trainer.max_steps`` still splits."""
    for name, seed, sizes_steps, trainer_steps in (
        ("cli", 0, 8000, 16000),
        ("default", 1, 16000, 16000),
        ("other", 2, 16000, 12000),
    ):
        d = tmp_path / name
        _write_run(d, "scene_a", "oracle", "none", seed, 1e-3, SPEED["peach"])
        with (d / "config.yaml").open("a") as f:
            f.write(f"  max_steps: {sizes_steps}\ntrainer:\n  max_steps: {trainer_steps}\n")
    found = {g.key.variant: g.n for g in group_runs(collect([tmp_path]).runs)}
    assert found == {"trainer.max_steps=16000": 2, "trainer.max_steps=12000": 1}, found


def test_runs_tested_on_different_data_builds_are_flagged(tmp_path):
    """Two builds of one scene's test data may make errors incomparable: the report says which
    runs used which; runs of one build, or without a digest, raise nothing."""
    root = tmp_path / "runs"
    for name, seed in (("a", 0), ("b", 1), ("c", 2)):
        _write_run(root / name, "scene_a", "peach", "both", seed, 1e-3, SPEED["peach"])
    _write_run(root / "other", "scene_b", "peach", "both", 0, 1e-3, SPEED["peach"])
    for name, digest in (("a", "1" * 64), ("b", "1" * 64), ("c", "2" * 64), ("other", "3" * 64)):
        m = json.loads((root / name / "metrics.json").read_text())
        m["data"] = {"test": {"sha256": digest}}
        (root / name / "metrics.json").write_text(json.dumps(m))
    (w,) = collect([root]).warnings
    assert w.startswith("scene_a: runs were tested on 2 different builds of the test data")
    assert f"222222222222: {root / 'c' / 'metrics.json'}" in w and "scene_b" not in w
    assert (
        "different builds" in (build_report([root], tmp_path / "out").out / "index.md").read_text()
    )
    assert "the builds differ in" not in w  # no per-field digests recorded
    fields = {"a": {"mesh_pos": "m", "sdf_value": "s1"}, "c": {"mesh_pos": "m", "sdf_value": "s2"}}
    for name, per_field in fields.items():
        m = json.loads((root / name / "metrics.json").read_text())
        m["data"]["test"]["fields"] = per_field
        (root / name / "metrics.json").write_text(json.dumps(m))
    (w,) = collect([root]).warnings
    assert w.endswith("; the builds differ in: sdf_value")
    m = json.loads((root / "c" / "metrics.json").read_text())
    del m["data"]
    (root / "c" / "metrics.json").write_text(json.dumps(m))
    assert not collect([root]).warnings


def test_runs_whose_latent_is_the_same_for_every_task_are_flagged(tmp_path):
    """An encoder that collapsed to one latent for every test task reads nothing of the
    context; the report names such runs and leaves the others (and runs without the figure)."""
    root = tmp_path / "runs"
    spreads = {"flat": 2e-6, "reads": 0.4, "old": None}
    for seed, (name, spread) in enumerate(spreads.items()):
        _write_run(root / name, "scene_a", "gnn", "param", seed, 1e-3, SPEED["peach"])
        if spread is not None:
            m = json.loads((root / name / "metrics.json").read_text())
            m["test"]["latent_spread"] = {"std": spread, "rms": 1.0, "relative": spread}
            (root / name / "metrics.json").write_text(json.dumps(m))
    (w,) = collect([root]).warnings
    assert w.startswith("1 run(s) ended with the same latent for every test task")
    assert f"{root / 'flat' / 'metrics.json'} (2.0e-06)" in w
    assert "reads/" not in w and "old/" not in w
    # a run recorded before metrics.json held the figure: computed from its latents.npz
    lat = np.full((4, 3), 0.5) + 1e-9 * np.arange(12).reshape(4, 3)
    np.savez(root / "old" / "latents.npz", latents=lat, params=np.ones((4, 1)), param_names=["E"])
    (w,) = collect([root]).warnings
    assert w.startswith("2 run(s)") and f"{root / 'old' / 'metrics.json'} (" in w
    assert "same latent" in (build_report([root], tmp_path / "out").out / "index.md").read_text()
