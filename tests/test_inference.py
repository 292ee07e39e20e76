"""peach.load / encode / simulate and peach-simulate's exports, on a tiny trained model."""

import json

import meshio
import numpy as np
import pytest
from conftest import run_cli
from PIL import Image

import peach
from peach.errors import DataError
from peach.inference import contexts_from_file, states_from_file


@pytest.fixture(scope="module")
def tiny_model(tiny_data, tmp_path_factory):
    run = tmp_path_factory.mktemp("infer_run")
    run_cli(
        "peach-train",
        "preset=tiny",
        "trainer.progress=false",
        "logger=csv",
        "trainer.stability=false",
        f"data_dir={tiny_data}",
        f"hydra.run.dir={run}",
    )
    return run


def _test_file(tiny_data):
    return tiny_data / "deforming_block" / "tiny" / "test.h5"


def test_api_reproduces_the_evaluated_rollout(tiny_data, tiny_model):
    """Encoding the same contexts and simulating the same target gives the rollout the
    evaluation stored (qualitative.npz), batched or not."""
    q = np.load(tiny_model / "qualitative.npz")
    model = peach.load(tiny_model / "checkpoints" / "best.ckpt")
    assert model.scene == "deforming_block" and model.consumes == "points"
    task, target, n = int(q["task"]), int(q["target"]), int(q["n_context"])
    z = model.encode(contexts_from_file(_test_file(tiny_data), task, n))
    assert z.shape == (model.spec.latent_dim,)
    states = states_from_file(_test_file(tiny_data), task, [target, target + 1, target])
    traj = model.simulate(states, z, batch_size=2)
    assert traj.shape == (3, *q["pred"].shape)
    np.testing.assert_allclose(traj[0], q["pred"], atol=1e-5)
    np.testing.assert_allclose(traj[2], traj[0], atol=1e-6)  # batching changes nothing
    # only the initial state and the colliders' path are read: the stored future is not
    blind = dict(states[0])
    moving = blind["node_type"] != 2
    blind["mesh_pos"] = blind["mesh_pos"].copy()
    blind["mesh_pos"][1:, moving] = 123.0
    np.testing.assert_allclose(model.simulate(blind, z)[0], traj[0], atol=1e-6)


def test_compiled_rollouts_match_the_eager_ones(tiny_data, tiny_model):
    """``compile=True`` gives the eager rollouts; the padded last batch leaves no trace."""
    ckpt = tiny_model / "checkpoints" / "best.ckpt"
    eager, compiled = peach.load(ckpt), peach.load(ckpt, compile=True)
    z = eager.encode(contexts_from_file(_test_file(tiny_data), 0, 2))
    states = states_from_file(_test_file(tiny_data), 0, [0, 1, 2])
    ref = eager.simulate(states, z, batch_size=2)
    out = compiled.simulate(states, z, batch_size=2)
    assert out.shape == ref.shape == (3, *ref.shape[1:])
    np.testing.assert_allclose(out, ref, atol=1e-5)


def test_api_refuses_inputs_that_do_not_fit(tiny_data, tiny_model):
    model = peach.load(tiny_model / "checkpoints" / "best.ckpt")
    ctx = contexts_from_file(_test_file(tiny_data), 0, 2)
    with pytest.raises(DataError, match=r"pc_pos has shape .* trained on"):
        model.encode([{**ctx[0], "pc_pos": ctx[0]["pc_pos"][:, :10]}])
    state = states_from_file(_test_file(tiny_data), 0, [2])[0]
    z = model.encode(ctx)
    with pytest.raises(DataError, match="scripted collider nodes"):
        model.simulate({**state, "mesh_pos": state["mesh_pos"][0]}, z)
    with pytest.raises(DataError, match="mesh_pos must be"):
        model.simulate({**state, "mesh_pos": state["mesh_pos"][..., :1]}, z)
    with pytest.raises(DataError, match="needs the latent"):
        model.simulate(state, None)


def test_peach_simulate_writes_every_format(tiny_data, tiny_model, tmp_path):
    out = tmp_path / "out"
    p = run_cli(
        "peach-simulate",
        f"checkpoint={tiny_model / 'checkpoints' / 'best.ckpt'}",
        f"context={_test_file(tiny_data)}",
        f"mesh={_test_file(tiny_data)}",
        "n_context=2",
        "mesh_traj=2,3",
        "format=vtu,xdmf,glb,gif",
        f"out={out}",
        "progress=false",
    )
    summary = json.loads(p.stdout)
    assert summary["rollouts"] == 2 and summary["rollout_mse_world"] > 0
    pred = np.load(out / "predictions.npz")["task0_traj2_pred"]
    T, N, _ = pred.shape
    # ParaView series: one VTU per frame, listed in the PVD
    frames = sorted(out.glob("task0_traj2_*.vtu"))
    assert len(frames) == T and (out / "task0_traj2.pvd").read_text().count("<DataSet") == T
    last = meshio.read(frames[-1])
    assert last.points.shape == (N, 3)
    np.testing.assert_allclose(last.points[:, :2], pred[-1], atol=1e-5)
    assert set(last.point_data) == {"node_type", "displacement"}
    # XDMF time series
    with meshio.xdmf.TimeSeriesReader(out / "task0_traj2.xdmf") as r:
        points, _cells = r.read_points_cells()
        assert points.shape == (N, 3) and r.num_steps == T
        _t, data, _ = r.read_data(T - 1)
        np.testing.assert_allclose(data["displacement"][:, :2], pred[-1] - pred[0], atol=1e-5)
    # animated GLB: trimesh reads the mesh; the morph targets and the animation are there
    import trimesh

    scene = trimesh.load(out / "task0_traj2.glb")
    geom = next(iter(scene.geometry.values())) if hasattr(scene, "geometry") else scene
    assert geom.vertices.shape == (N, 3)
    raw = (out / "task0_traj2.glb").read_bytes()
    doc = json.loads(raw[20 : 20 + int.from_bytes(raw[12:16], "little")])
    assert len(doc["meshes"][0]["primitives"][0]["targets"]) == T - 1
    assert doc["animations"][0]["channels"][0]["target"]["path"] == "weights"
    # GIF: one image per frame
    with Image.open(out / "task0_traj2.gif") as gif:
        assert gif.n_frames == T


def test_peach_simulate_reads_a_meshio_file(tiny_data, tiny_model, tmp_path):
    state = states_from_file(_test_file(tiny_data), 0, [2])[0]
    free = state["node_type"].copy()
    free[free == 2] = 0  # a meshio file carries no collider path
    keep = state["node_type"] != 2
    remap = -np.ones(len(keep), int)
    remap[keep] = np.arange(keep.sum())
    cells = state["cells"][keep[state["cells"]].all(1)]
    f = tmp_path / "initial.vtu"
    pts = np.c_[state["mesh_pos"][0][keep], np.zeros(keep.sum())]
    meshio.write(
        f, meshio.Mesh(pts, [("triangle", remap[cells])], point_data={"node_type": free[keep]})
    )
    out = tmp_path / "o"
    p = run_cli(
        "peach-simulate",
        f"checkpoint={tiny_model / 'checkpoints' / 'best.ckpt'}",
        f"context={_test_file(tiny_data)}",
        "n_context=2",
        f"mesh={f}",
        f"out={out}",
        "progress=false",
    )
    assert json.loads(p.stdout)["rollouts"] == 1
    assert np.load(out / "predictions.npz")["initial_pred"].shape[1] == keep.sum()
    bad = tmp_path / "no_types.vtu"
    meshio.write(bad, meshio.Mesh(pts, [("triangle", remap[cells])]))
    p = run_cli(
        "peach-simulate",
        f"checkpoint={tiny_model / 'checkpoints' / 'best.ckpt'}",
        f"context={_test_file(tiny_data)}",
        "n_context=2",
        f"mesh={bad}",
        f"out={out}",
        check=False,
    )
    assert p.returncode == 2 and "point data 'node_type' is missing" in p.stderr


@pytest.mark.parametrize(
    "args,expect",
    [
        (["mesh=x", "out=o"], "missing checkpoint="),
        (["checkpoint=/nope.ckpt", "mesh=x", "out=o"], "no such checkpoint file"),
        (["checkpoint=c", "mesh=x", "out=o", "format=obj"], "format=obj: expected one of"),
        (["checkpoint=c", "mesh=x", "out=o", "colour=red"], "unknown option 'colour'"),
        (["checkpoint=c", "mesh=x", "out=o", "compile=yes"], "compile=yes: expected true or false"),
    ],
)
def test_peach_simulate_bad_arguments(args, expect, capsys):
    from peach.cli.simulate import main

    assert main(args) == 2
    assert expect in capsys.readouterr().err
