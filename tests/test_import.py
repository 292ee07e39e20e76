"""peach-import: exported tiny Deforming Block trajectories come back as the same dataset,
and a model trains on it under a scene name no plugin registers."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from conftest import run_cli

from peach.cli import import_data
from peach.data.dataset import TaskStore
from peach.data.importer import read_manifest
from peach.data.series import export_series
from peach.errors import DataError
from peach.sensing.point_to_mesh import object_surface, point_to_surface

SPLITS = ("train", "val", "test")


CAMERAS = [  # the Deforming Block's own two cameras
    {"position": [-2.0, 2.2], "look_at": [0.0, 0.7], "fov_deg": 70.0, "n_rays": 2048},
    {"position": [2.0, 2.2], "look_at": [0.0, 0.7], "fov_deg": 70.0, "n_rays": 2048},
]


@pytest.fixture(scope="module", params=["vtu", "xdmf"])
def exported(request, tiny_data, tmp_path_factory):
    """Every tiny split written out as own simulation output: a VTU file per frame, or one
    XDMF series per trajectory, with the manifest naming the parameters."""
    src = tmp_path_factory.mktemp(request.param)
    export_series(tiny_data, "deforming_block", "tiny", src, request.param, "my_block", CAMERAS)
    return src


def _import(src, data, *extra):
    return import_data.main([f"source={src}", f"data_dir={data}", "progress=false", *extra])


def test_import_reproduces_the_mesh_content(tiny_data, exported, tmp_path):
    assert _import(exported, tmp_path / "data") == 0
    for split in SPLITS:
        a = TaskStore(tiny_data / "deforming_block" / "tiny" / f"{split}.h5")
        b = TaskStore(tmp_path / "data" / "my_block" / "imported" / f"{split}.h5")
        assert b.attrs["scene"] == "my_block" and int(b.attrs["dim"]) == 2
        assert float(b.attrs["dt"]) == float(a.attrs["dt"])
        assert list(b.attrs["param_names"]) == list(a.attrs["param_names"])
        assert b.n_tasks == a.n_tasks
        for i in range(a.n_tasks):
            np.testing.assert_array_equal(a.params(i), b.params(i))
            for j in range(a.n_traj(i)):
                ra, rb = a.traj(i, j), b.traj(i, j)
                for k in ("cells", "node_type", "pc_frames"):
                    np.testing.assert_array_equal(ra[k], rb[k])
                # VTU frames are the positions themselves; XDMF ones frame 0 + displacement
                tol = 0 if "vtu" in exported.name else 1e-6
                np.testing.assert_allclose(rb["mesh_pos"], ra["mesh_pos"], rtol=0, atol=tol)
                for k in ("pc_pos", "pc_type", "sdf_query", "sdf_value"):
                    assert rb[k].shape == ra[k].shape and rb[k].dtype == ra[k].dtype
                # sensed afresh, the object's points lie on its true surface
                surf = object_surface(ra["cells"], ra["node_type"], 2)
                for f, t in enumerate(rb["pc_frames"]):
                    pts = rb["pc_pos"][f][rb["pc_type"][f] == 0]
                    assert point_to_surface(pts, ra["mesh_pos"][t], surf).max() < 1e-5
    # an existing split file is never overwritten
    before = (tmp_path / "data" / "my_block" / "imported" / "train.h5").stat().st_mtime_ns
    assert _import(exported, tmp_path / "data") == 2
    after = (tmp_path / "data" / "my_block" / "imported" / "train.h5").stat().st_mtime_ns
    assert before == after


def test_a_model_trains_on_an_imported_dataset(exported, tmp_path):
    if "xdmf" in exported.name:
        pytest.skip("one format is enough to train on")
    assert _import(exported, tmp_path / "data") == 0
    run_cli(
        "peach-train", "preset=tiny", "scene=imported", "scene.name=my_block", "scene.dim=2",
        "preset.data=imported", f"data_dir={tmp_path / 'data'}",
        f"hydra.run.dir={tmp_path / 'run'}", "logger=csv", "trainer.progress=false",
    )  # fmt: skip
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["scene"] == "my_block" and all(np.isfinite(list(m["test"]["rollout_mse"].values())))


@pytest.mark.parametrize("keep_bytes", [None, 0])
def test_each_file_is_read_once_unless_the_import_is_large(exported, tmp_path, monkeypatch,
                                                          keep_bytes):  # fmt: skip
    """Without ``sdf_box`` the scene's bounds need a first pass over every trajectory; what
    it read is reused for writing up to ``KEEP_BYTES``, beyond which files are read again."""
    if "xdmf" in exported.name:
        pytest.skip("the reading is the same for both formats")
    from peach.data import importer

    reads = []
    real = importer.read_series
    monkeypatch.setattr(importer, "read_series", lambda tr, dim: reads.append(tr) or real(tr, dim))
    if keep_bytes is not None:
        monkeypatch.setattr(importer, "KEEP_BYTES", keep_bytes)
    assert _import(exported, tmp_path / "data") == 0
    n = sum(len(t) for ts in read_manifest(exported).tasks.values() for _, t in ts)
    assert len(reads) == (n if keep_bytes is None else 2 * n)


def _manifest(tmp_path, **change):
    m = {
        "name": "mine",
        "dim": 2,
        "dt": 0.1,
        "param_names": ["E"],
        "splits": {s: [{"params": [1.0], "trajectories": ["x/*.vtu"]}] for s in SPLITS},
    }
    m.update(change)
    (tmp_path / "x").mkdir(exist_ok=True)
    (tmp_path / "x" / "a.vtu").touch()
    (tmp_path / "dataset.yaml").write_text(yaml.safe_dump(m))
    return tmp_path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"dt": None}, "dt: expected seconds > 0"),
        ({"dt": "soon"}, "dt: expected seconds > 0, got 'soon'"),
        ({"splits": [1, 2]}, "splits: expected a mapping"),
        ({"splits": {s: [[1.0]] for s in SPLITS}}, r"splits.\w+\[0\]: expected a mapping"),
        ({"sensing": {"sdf_box": [[0, 0], [1]]}}, "sensing.sdf_box: expected"),
        ({"sensing": {"n_points": "many"}}, "sensing.n_points: expected a positive integer"),
        ({"sensing": {"cameras": [{"position": [0, 1], "look_at": [0, 1]}]}},
         "sensing.cameras: camera position and look_at coincide"),
        ({"dim": 4}, "dim: expected 2 or 3"),
        ({"name": "my block"}, "name: use letters"),
        ({"splits": {"train": [{"params": [1.0, 2.0], "trajectories": ["x/*.vtu"]}]}},
         r"splits.train\[0\].params: expected 1 values"),
        ({"splits": {s: [{"params": [1.0], "trajectories": ["y/*.vtu"]}] for s in SPLITS}},
         r"trajectories\[0\]: no file matches"),
        ({"splits": {"train": [{"params": [1.0], "trajectories": ["x/*.vtu"]}]}},
         "the 'val' split is missing"),
        ({"splits": {s: [{"params": [1.0], "trajectories": [{"files": "x/*.vtu",
          "node_type": {"fixed": [0]}}]}] for s in SPLITS}}, r"unknown type\(s\) \['fixed'\]"),
    ],
)  # fmt: skip
def test_bad_manifests_are_refused_by_key(tmp_path, change, message):
    src = _manifest(tmp_path, **change)
    with pytest.raises(DataError, match=message) as err:
        read_manifest(src)
    assert "dataset.yaml" in str(err.value)


def test_a_missing_key_is_named(tmp_path):
    src = _manifest(tmp_path)
    text = (src / "dataset.yaml").read_text().replace("dt: 0.1\n", "")
    (src / "dataset.yaml").write_text(text)
    with pytest.raises(DataError, match="missing key 'dt'"):
        read_manifest(src)


def test_numeric_strings_are_numbers(tmp_path):
    """YAML 1.1 reads 1e-3 as a string; the manifest takes it as the number it means."""
    src = _manifest(tmp_path, dt="1e-3")
    assert read_manifest(src).dt == 1e-3


def test_a_bad_trajectory_in_a_later_split_leaves_no_split_file(exported, tmp_path):
    import yaml

    if "xdmf" in exported.name:
        pytest.skip("one format is enough")
    m = yaml.safe_load((exported / "dataset.yaml").read_text())
    bad = m["splits"]["test"][0]["trajectories"][0]
    (exported / "test" / "broken.vtu").write_text("not a mesh")
    m["splits"]["test"][0]["trajectories"][0] = {"files": "test/broken.vtu", "displacement": None}
    m["sensing"]["sdf_box"] = [[-2.0, -1.0], [2.0, 3.0]]  # no bounds pass reads ahead
    src = tmp_path / "src"
    src.mkdir()
    (src / "dataset.yaml").write_text(yaml.safe_dump(m))
    for split in ("train", "val", "test"):
        (src / split).symlink_to(exported / split)
    assert bad
    assert _import(src, tmp_path / "data") == 2
    assert not list((tmp_path / "data").rglob("*.h5*"))


def test_unreadable_mesh_names_the_trajectory(tmp_path):
    src = _manifest(tmp_path)  # x/a.vtu is an empty file
    with pytest.raises(
        DataError, match=r"splits.\w+\[0\].trajectories\[0\].*meshio cannot read it \(not a .vtu"
    ):
        from peach.data.importer import import_dataset

        import_dataset(src, tmp_path / "data", progress=False)
    assert not list((tmp_path / "data").rglob("*.h5"))


def test_unregistered_scene_without_data_is_named(tmp_path):
    p = run_cli(
        "peach-train", "preset=tiny", "scene=imported", "scene.name=nothing_here",
        "scene.dim=2", "preset.data=imported", f"data_dir={tmp_path}",
        f"hydra.run.dir={tmp_path / 'run'}", "logger=csv", check=False,
    )  # fmt: skip
    assert p.returncode != 0 and "peach-import" in p.stderr and "deforming_block" in p.stderr


def test_mesh_file_errors_name_the_file(tmp_path):
    import meshio

    from peach.data.mesh_file import points_in_dim, read_mesh, triangles

    f = tmp_path / "lines.vtu"
    meshio.Mesh(np.eye(3), [("line", np.array([[0, 1], [1, 2]]))]).write(f)
    with pytest.raises(DataError, match=r"mesh=.*lines.vtu: holds no triangle cells"):
        triangles(read_mesh(f, f"mesh={f}").cells, f"mesh={f}")
    with pytest.raises(DataError, match="frame 3: a 2D scene needs its points in the z = 0"):
        points_in_dim(np.ones((4, 3)), 2, "frame 3")
    with pytest.raises(DataError, match="got 2D"):
        points_in_dim(np.ones((4, 2)), 3, "frame 3")
    assert points_in_dim(np.array([[1.0, 2.0, 0.0]]), 2, "x").shape == (1, 2)
    (tmp_path / "junk.vtu").write_text("not a mesh")
    with pytest.raises(DataError, match="junk.vtu: meshio cannot read it"):
        read_mesh(tmp_path / "junk.vtu", str(tmp_path / "junk.vtu"))
