"""The rigid ball: its surface mesh and the kinematic sphere-to-sheet contact with friction.

Contact is *kinematic* (hard, no penalty).  After the explicit predictor, every point of the
sheet inside the sphere is found as the closest point of each nearby triangle to the ball's
centre: a node, a point on an edge or a point inside a face (node-only checks let a small ball
slip between nodes once the sheet under it is strongly stretched).  Those points are pushed
back onto the sphere along the radial normal and the ball the other way, with impulses that
conserve linear momentum and leave no active point inside.  Sticking friction then removes
each contact point's tangential velocity relative to the ball, capped by Coulomb's law
|J_t| <= mu J_n.  The ball only translates (rotation is not modelled), so friction acts on
its centre of mass.
"""

from __future__ import annotations

import numpy as np
import trimesh

from peach.sensing.sdf3d import closest_point_barycentric


def ball_mesh(radius: float, subdivisions: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Icosphere about the origin: ``offsets [V, 3]`` (m) and outward ``faces [F, 3]``.

    Subdivision 2 gives 162 nodes and 320 triangles, 1 gives 42 and 80.
    """
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def closest_points(tri: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of triangles ``tri [K, 3, 3]`` to the point ``p [3]``.

    Returns the points ``[K, 3]`` and their barycentric weights ``[K, 3]`` (the contact
    impulses are spread over the triangle's nodes with them).
    """
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v, w, _ = closest_point_barycentric(p, a, b, c)
    bary = np.stack([1 - v - w, v, w], axis=1)
    return np.einsum("ka,kai->ki", bary, tri), bary


def _contacts(
    x: np.ndarray, cells: np.ndarray, centre: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Distinct penetrating contact points of the triangles ``cells [K, 3]`` (candidates).

    Returns ``nodes [k, 3]`` (node indices of each point's triangle), ``weights [k, 3]``
    (barycentric, zero for nodes not involved), unit ``normals [k, 3]`` (ball centre ->
    point) and ``depth [k]`` (> 0).  A point at a node or on an edge is shared by several
    triangles: it is kept once.
    """
    empty = (np.zeros((0, 3), np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    tri = x[cells]
    # a triangle is at least (centroid distance - largest vertex offset) from the centre
    cen = tri.mean(1)
    off = tri - cen[:, None]
    bound = np.sqrt(np.einsum("kai,kai->ka", off, off).max(1))
    dc = cen - centre
    maybe = np.einsum("ki,ki->k", dc, dc) < (radius + bound) ** 2
    if not maybe.any():
        return empty
    cells, tri = cells[maybe], tri[maybe]
    q, bary = closest_points(tri, centre)
    d = q - centre
    dist = np.sqrt(np.einsum("ki,ki->k", d, d))
    pen = dist < radius * (1 - 1e-12)
    if not pen.any():
        return empty
    nodes, bary, d, dist = cells[pen], bary[pen], d[pen], dist[pen]
    # canonical key: the involved node ids (weight > eps) sorted, the others -1
    eps = 1e-9
    key = np.sort(np.where(bary > eps, nodes, -1), axis=1) + 1
    base = int(nodes.max()) + 2
    code = (key[:, 0] * base + key[:, 1]) * base + key[:, 2]
    _, first = np.unique(code, return_index=True)
    nodes, bary, d, dist = nodes[first], bary[first], d[first], dist[first]
    bary = np.where(bary > eps, bary, 0.0)
    bary /= bary.sum(1, keepdims=True)
    n = d / np.maximum(dist, 1e-300)[:, None]
    return nodes, bary, n, radius - dist


def _local(nodes: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct nodes ``uniq [L]`` of the contact points and the weight matrix ``W [k, L]``."""
    uniq, loc = np.unique(nodes, return_inverse=True)
    W = np.zeros((len(nodes), len(uniq)))
    W[np.arange(len(nodes))[:, None], loc.reshape(nodes.shape)] = w  # a row's nodes differ
    return uniq, W


def sphere_contact(
    x: np.ndarray,
    v: np.ndarray,
    inv_mass: np.ndarray,
    cells: np.ndarray,
    centre: np.ndarray,
    velocity: np.ndarray,
    ball_mass: float,
    radius: float,
    dt: float,
    friction: float,
    reach: float,
    n_iter: int = 3,
    tol: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Momentum-conserving corrector of one explicit step, in place on ``x``, ``v``.

    ``x [N, 3]`` predicted sheet positions at t_{n+1}, ``v [N, 3]`` their velocities at
    t_{n+1/2}, ``inv_mass [N]`` inverse lumped masses (0 for clamped nodes), ``cells [T, 3]``
    the sheet triangles, ``centre [3]`` / ``velocity [3]`` the ball's predicted centre and
    velocity, ``reach`` an upper bound of the triangles' edge lengths (m): only triangles
    with a node within radius + reach of the centre can touch the ball.  Returns the
    corrected ``(centre, velocity, n_contacts)``.

    Normal part: a contact point with barycentric weights w_ka on nodes a moves by
    sum_a w_ka dx_a; with mass-weighted corrections dx_a = (1/m_a) sum_k w_ka lambda_k n_k and
    dX = -(1/M) sum_k lambda_k n_k, removing the depths p needs
    (W D^-1 W^T o N N^T + N N^T / M) lambda = p, solved densely (a few dozen contacts) with
    lambda >= 0 by dropping the points the solve would pull inwards.  A finite correction
    moves the points over the curved surface, leaving depths of about p^2 / R: points and
    normals are refreshed and the solve repeated (at most ``n_iter`` times) while that
    estimate exceeds ``tol * radius`` or points were dropped; what is left is removed in the
    next step.
    """
    d = x - centre
    near = np.einsum("ij,ij->i", d, d) < (radius + reach) ** 2
    if not near.any():
        return centre, velocity, 0
    cand = cells[near[cells].any(axis=1)]
    last = None
    for _ in range(n_iter):
        nodes, w, n, p = _contacts(x, cand, centre, radius)
        if p.size == 0:
            break
        uniq, W = _local(nodes, w)
        lam, keep = _solve_normal(W, n, p, inv_mass[uniq], ball_mass)
        if lam.size == 0:
            break
        W, n = W[keep], n[keep]
        imp = lam[:, None] * n  # [k, 3]
        dx = inv_mass[uniq][:, None] * (W.T @ imp)  # [L, 3]
        dX = -imp.sum(0) / ball_mass
        x[uniq] += dx
        v[uniq] += dx / dt
        centre = centre + dX
        velocity = velocity + dX / dt
        last = (uniq, W, n, lam)
        if keep.all() and p.max() ** 2 < tol * radius * radius:
            break
    if last is None:
        return centre, velocity, 0
    if friction > 0:
        centre, velocity = _friction(
            x, v, inv_mass, centre, velocity, ball_mass, dt, friction, last
        )
    return centre, velocity, len(last[3])


def _solve_normal(
    W: np.ndarray, n: np.ndarray, p: np.ndarray, inv_m: np.ndarray, ball_mass: float
) -> tuple[np.ndarray, np.ndarray]:
    """lambda >= 0 of the coupled normal corrections (see ``sphere_contact``) and the mask
    [k] of the points kept.  ``W [k, L]``, ``n [k, 3]``, ``p [k]``, ``inv_m [L]``."""
    keep = np.ones(len(p), bool)
    while True:
        Wk, nk = W[keep], n[keep]
        nn = nk @ nk.T
        A = ((Wk * inv_m) @ Wk.T) * nn + nn / ball_mass
        lam = np.linalg.solve(A + 1e-12 * np.trace(A) / len(A) * np.eye(len(A)), p[keep])
        ok = lam > 0
        if ok.all():
            return lam, keep
        if not ok.any():
            return np.zeros(0), keep & False
        keep[np.flatnonzero(keep)[~ok]] = False


def _friction(x, v, inv_mass, centre, velocity, ball_mass, dt, friction, contacts):
    """Sticking impulses per contact point with its effective mass, capped by mu J_n; a node
    shared by several points gets the mean of their corrections (Jacobi, no overshoot)."""
    uniq, W, n, lam = contacts
    im = inv_mass[uniq]
    u = W @ v[uniq] - velocity  # relative velocity of the contact points [k, 3]
    ut = u - np.einsum("ki,ki->k", u, n)[:, None] * n
    inv_eff = (W * W) @ im + 1.0 / ball_mass
    jt = -ut / inv_eff[:, None]
    mag = np.linalg.norm(jt, axis=1)
    jt *= np.minimum(1.0, friction * lam / dt / np.maximum(mag, 1e-300))[:, None]
    count = np.maximum((W > 0).sum(0), 1)
    dv = (im / count)[:, None] * (W.T @ jt)  # [L, 3]
    v[uniq] += dv
    x[uniq] += dt * dv
    # the ball takes the opposite of the momentum the sheet received
    m = np.where(im > 0, 1.0 / np.maximum(im, 1e-300), 0.0)
    dP = (m[:, None] * dv).sum(0)
    return centre - dt * dP / ball_mass, velocity - dP / ball_mass
