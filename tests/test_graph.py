"""Static graph edges: mesh edges, scripted-collider proximity (type 2), rigid bodies (type 3)."""

from __future__ import annotations

import numpy as np

from peach.data.graph import collider_edges, median_edge_length, mesh_edges, rigid_edges


def _collider_reference(mesh_pos, node_type, radius):
    """The type-2 rule written out with loops: collider node c, object node o are linked when
    the collider's path ever comes within radius of o's initial position."""
    pairs = []
    for c in np.flatnonzero(node_type == 2):
        for o in np.flatnonzero(node_type != 2):
            if np.linalg.norm(mesh_pos[:, c] - mesh_pos[0, o], axis=-1).min() < radius:
                pairs.append((c, o))
    return {(int(a), int(b)) for a, b in pairs} | {(int(b), int(a)) for a, b in pairs}


def _pairs(e: np.ndarray) -> set[tuple[int, int]]:
    return {(int(a), int(b)) for a, b in e.T}


def test_mesh_edges_unique_both_ways():
    cells = np.array([[0, 1, 2], [1, 3, 2]])
    e = mesh_edges(cells)
    assert e.shape == (2, 10) and _pairs(e) == _pairs(e[::-1])
    assert np.isclose(median_edge_length(np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), e), 1.0)


def test_scripted_collider_edges_unchanged():
    rng = np.random.default_rng(0)
    T, N = 6, 30
    pos = np.repeat(rng.uniform(0, 1, (1, N, 2)), T, axis=0)
    node_type = np.zeros(N, np.int8)
    node_type[:3] = 1
    node_type[20:] = 2
    pos[:, 20:] += np.linspace(0, 0.5, T)[:, None, None] * np.array([0.0, -1.0])  # moves down
    e = collider_edges(pos, node_type, 0.2)
    assert e.shape[1] > 0 and _pairs(e) == _collider_reference(pos, node_type, 0.2)
    # type-2 edges come first and in the original order even when rigid nodes exist
    node_type3 = node_type.copy()
    node_type3[10:13] = 3
    e3 = collider_edges(pos, node_type3, 0.2)
    ref = _collider_reference(pos, node_type3, 0.2)
    assert _pairs(e3[:, : len(ref)]) == ref


def test_rigid_edges_use_the_initial_footprint_only():
    # a flat sheet (z = 0) on a 5 x 5 grid and a rigid body of 3 nodes above its middle
    g = np.linspace(-1, 1, 5)
    X, Y = np.meshgrid(g, g)
    sheet = np.stack([X.ravel(), Y.ravel(), np.zeros(25)], 1)
    body = np.array([[0.0, 0.0, 2.0], [0.1, 0.0, 2.5], [-1.0, -1.0, 3.0]])
    pos0 = np.concatenate([sheet, body])
    node_type = np.concatenate([np.zeros(25, np.int8), np.full(3, 3, np.int8)])
    node_type[0] = 1  # a clamped corner (-1, -1) is an object node too
    e = rigid_edges(pos0, node_type, 0.3)
    sheet_of = {}
    for a, b in e.T:
        if a >= 25:
            sheet_of.setdefault(int(a), set()).add(int(b))
    # node 25 over (0, 0) and node 26 over (0.1, 0): the centre sheet node, whatever the height
    assert sheet_of[25] == {12} and sheet_of[26] == {12}
    assert sheet_of[27] == {0}  # over the clamped corner: clamped nodes are object nodes
    assert _pairs(e) == _pairs(e[::-1])
    assert not any(a >= 25 and b >= 25 for a, b in e.T)  # no rigid-rigid edges
    # only frame 0 matters: a later frame that moves the body changes nothing
    T = np.stack([pos0, pos0 + np.array([0.5, 0.5, -1.0])])
    assert _pairs(collider_edges(T, node_type, 0.3)) == _pairs(e)
    # a radius beyond the grid spacing (0.5) adds the four neighbours of the centre node
    wide = {b for a, b in rigid_edges(pos0, node_type, 0.6).T if a == 25}
    assert wide == {12, 7, 11, 13, 17}
    assert rigid_edges(pos0, np.zeros(28, np.int8), 0.3).shape == (2, 0)


def test_rigid_edges_ignore_scripted_colliders():
    pos0 = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.05, 0.0, 2.0]])
    node_type = np.array([0, 2, 3], np.int8)
    assert _pairs(rigid_edges(pos0, node_type, 0.3)) == {(2, 0), (0, 2)}


def test_trampoline_record_links_the_ball_to_the_sheet_under_it():
    from peach_plugins.scenes.trampoline import Trampoline

    sc = Trampoline()
    preset = sc.preset("tiny")
    rng = np.random.default_rng(0)
    rec = sc.generate_trajectory(sc.sample_params(rng, "train", preset), rng, preset)
    pos, nt = rec["mesh_pos"].astype(np.float64), rec["node_type"]
    h = median_edge_length(pos[0], mesh_edges(rec["cells"]))
    e = collider_edges(pos, nt, h)
    ball, sheet = e[0][nt[e[0]] == 3], e[1][nt[e[0]] == 3]
    assert len(ball) > 0 and set(np.unique(nt[sheet])) <= {0, 1}
    centre = pos[0, nt == 3].mean(0)
    radius = np.linalg.norm(pos[0, nt == 3] - centre, axis=1).max()
    # every linked sheet node lies within the ball's footprint widened by h, and the sheet
    # node right under the ball is linked
    off = np.linalg.norm(pos[0, sheet, :2] - centre[:2], axis=1)
    assert off.max() < radius + h
    under = np.argmin(np.linalg.norm(pos[0, nt != 3, :2] - centre[:2], axis=1))
    assert under in set(sheet.tolist())
