"""Point-to-mesh distance: analytic cases, and ~0 for the stored clouds against their own
meshes on the real tiny generators (the clouds are ray-cast from those surfaces)."""

import numpy as np
import pytest
from conftest import run_cli

from peach.data.dataset import TaskStore
from peach.sensing.point_to_mesh import object_surface, point_to_surface


def test_distance_to_a_square_outline_in_2d():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    cells = np.array([[0, 1, 2], [0, 2, 3]])
    surface = object_surface(cells, np.zeros(4, int), dim=2)
    assert len(surface) == 4  # the diagonal is shared, so not on the outline
    pts = np.array([[0.5, 0.5], [0.5, -0.2], [1.3, 1.4], [0.1, 0.5]])
    d = point_to_surface(pts, pos, surface)
    np.testing.assert_allclose(d, [0.5, 0.2, 0.5, 0.1], atol=1e-12)


def test_distance_to_a_flat_shell_in_3d_and_colliders_left_out():
    pos = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [5, 5, 5.0]])
    cells = np.array([[0, 1, 2], [0, 2, 3], [2, 3, 4]])
    node_type = np.array([0, 1, 0, 0, 2])  # the third triangle touches a collider node
    surface = object_surface(cells, node_type, dim=3)
    assert surface.tolist() == [[0, 1, 2], [0, 2, 3]]
    pts = np.array([[0.5, 0.5, 0.3], [0.2, 0.7, -0.1], [2.0, 0.5, 0.0], [2.0, 2.0, 1.0]])
    d = point_to_surface(pts, pos, surface)
    np.testing.assert_allclose(d, [0.3, 0.1, 1.0, np.sqrt(3.0)], atol=1e-12)


def test_a_mesh_without_object_cells_is_refused():
    with pytest.raises(ValueError, match="types 0, 1"):
        object_surface(np.array([[0, 1, 2]]), np.array([2, 2, 2]), dim=2)


@pytest.mark.parametrize("scene", ["deforming_block", "sheet_deformation"])
def test_stored_clouds_lie_on_their_own_surface(scene, tmp_path):
    run_cli("peach-data", f"scene={scene}", "preset=tiny", f"data_dir={tmp_path}", "jobs=1",
            "progress=false")  # fmt: skip
    store = TaskStore(tmp_path / scene / "tiny" / "train.h5")
    rec = store.traj(0, 0)
    dim = rec["mesh_pos"].shape[-1]
    surface = object_surface(rec["cells"], rec["node_type"], dim)
    size = np.ptp(rec["mesh_pos"][0], axis=0).max()
    for j in (0, len(rec["pc_frames"]) - 1):
        t = int(rec["pc_frames"][j])
        pts = rec["pc_pos"][j][rec["pc_type"][j] == 0]
        d_own = point_to_surface(pts, rec["mesh_pos"][t], surface)
        d_other = point_to_surface(pts, rec["mesh_pos"][0] + 0.05 * size, surface)
        assert d_own.max() < 1e-4 * size  # the cloud was ray-cast from this surface
        assert d_other.mean() > 10 * d_own.mean() + 1e-3 * size  # and a moved one is far
