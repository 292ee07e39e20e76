"""ArUco markers on the frame around the sheet: their layout in the scene frame, their
texture (for the virtual camera) and the camera pose estimated from an image of them.

Marker layout: square markers lying flat on the plane z = ``z`` (the sheet's rest plane),
edges along the scene's x and y axes, corners listed as OpenCV does (top-left, top-right,
bottom-right, bottom-left, seen from above with +y up the image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from peach.errors import DataError

REAL_EXTRA = "the ArUco board needs OpenCV: pip install 'peach[real]'"


def _cv2():
    try:
        import cv2
    except ImportError as exc:
        raise DataError(f"{REAL_EXTRA} (or give the camera extrinsics)") from exc
    return cv2


@dataclass(frozen=True)
class MarkerBoard:
    """Markers ``ids`` with centres ``centres`` [M, 2] (x, y in metres) on the plane z = ``z``;
    ``size`` is a marker's black square (metres), ``margin`` the white border around it as a
    fraction of ``size``."""

    ids: tuple[int, ...] = (0, 1, 2, 3)
    centres: tuple[tuple[float, float], ...] = (
        (-0.175, -0.175),
        (0.175, -0.175),
        (0.175, 0.175),
        (-0.175, 0.175),
    )
    size: float = 0.05
    z: float = 0.0
    margin: float = 0.25
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if len(self.ids) != len(self.centres) or not self.ids:
            raise ValueError("MarkerBoard needs one centre per marker id, and at least one")
        if self.size <= 0:
            raise ValueError(f"MarkerBoard.size must be > 0, got {self.size}")

    def corners(self) -> np.ndarray:
        """Scene-frame corners of every marker [M, 4, 3], in OpenCV's order."""
        h = 0.5 * self.size
        offsets = np.array([[-h, h], [h, h], [h, -h], [-h, -h]])
        c = np.asarray(self.centres, dtype=np.float64)[:, None, :] + offsets[None]
        return np.concatenate([c, np.full(c.shape[:2] + (1,), self.z)], axis=-1)

    def bits(self, marker: int) -> np.ndarray:
        """The marker's cells, black border included: [n + 2, n + 2] bool (True = white)."""
        cv2 = _cv2()
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        n = d.markerSize + 2
        return cv2.aruco.generateImageMarker(d, int(self.ids[marker]), n) > 127

    def albedo(self, points: np.ndarray, marker: np.ndarray) -> np.ndarray:
        """Grey level in [0, 1] of scene points [P, 3] on the (white-bordered) tile of
        ``marker`` [P]: the marker pattern inside its black square, white around it."""
        out = np.ones(len(points))
        c = np.asarray(self.centres, dtype=np.float64)
        for m in np.unique(marker):
            sel = marker == m
            cells = self.bits(int(m))
            n = cells.shape[0]
            # (col, row) in cells; image rows run down the marker, i.e. along -y
            rel = (points[sel, :2] - c[m]) / self.size + 0.5
            col = np.floor(rel[:, 0] * n).astype(int)
            row = np.floor((1.0 - rel[:, 1]) * n).astype(int)
            inside = (col >= 0) & (col < n) & (row >= 0) & (row < n)
            val = np.ones(int(sel.sum()))
            val[inside] = cells[row[inside], col[inside]]
            out[sel] = val
        return out

    def tiles(self) -> tuple[np.ndarray, np.ndarray]:
        """Triangles of the white-bordered tiles: vertices [4M, 3], faces [2M, 3] (the faces
        of marker m are 2m and 2m + 1)."""
        h = 0.5 * self.size * (1.0 + 2.0 * self.margin)
        offsets = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
        c = np.asarray(self.centres, dtype=np.float64)[:, None, :] + offsets[None]
        v = np.concatenate([c, np.full(c.shape[:2] + (1,), self.z)], axis=-1).reshape(-1, 3)
        base = 4 * np.arange(len(self.ids))[:, None]
        f = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
        return v, f


def estimate_pose(
    rgb: np.ndarray,
    camera,
    board: MarkerBoard,
    min_markers: int = 2,
    threshold_px: float = 3.0,
    source: str = "frame",
) -> tuple[np.ndarray, dict]:
    """World-from-camera [4, 4] from the board's markers in ``rgb`` [H, W, 3] uint8: marker
    detection (corners refined on the marker contours), ``cv2.solvePnPRansac`` on all detected corners, then
    Levenberg-Marquardt refinement on every corner within ``threshold_px`` of the fit.
    Returns the pose and a summary (markers found, inliers, reprojection error in pixels)."""
    cv2 = _cv2()
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    params = cv2.aruco.DetectorParameters()
    # contour refinement fits lines to the marker's edges: on the rig's renders 0.08 degrees
    # and 0.9 mm of pose error, against 0.20 degrees and 2.1 mm with sub-pixel corner search
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_CONTOUR
    detector = cv2.aruco.ArucoDetector(d, params)
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    corners, ids, _ = detector.detectMarkers(gray)
    known = {int(i): k for k, i in enumerate(board.ids)}
    found = [] if ids is None else [(int(i), c) for i, c in zip(ids.ravel(), corners, strict=True)]
    found = [(i, c) for i, c in found if i in known]
    if len(found) < min_markers:
        raise DataError(
            f"{source}: found {len(found)} of the board's markers {list(board.ids)} "
            f"({board.dictionary}); at least {min_markers} are needed for the extrinsics"
        )
    obj = np.concatenate([board.corners()[known[i]] for i, _ in found])
    img = np.concatenate([c.reshape(4, 2) for _, c in found]).astype(np.float64)
    K, dist = camera.matrix, np.zeros(5)
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        obj, img, K, dist, reprojectionError=threshold_px, flags=cv2.SOLVEPNP_SQPNP
    )
    if not ok or inliers is None or len(inliers) < 4:
        raise DataError(f"{source}: solvePnPRansac found no consistent camera pose")
    # RANSAC's inliers are those of its best minimal sample: refine on them, then take every
    # corner the refined pose explains and refine again
    inl = inliers.ravel()
    for _ in range(3):
        rvec, tvec = cv2.solvePnPRefineLM(obj[inl], img[inl], K, dist, rvec, tvec)
        proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
        res = np.linalg.norm(proj.reshape(-1, 2) - img, axis=1)
        new = np.flatnonzero(res < threshold_px)
        if len(new) < 4 or np.array_equal(new, inl):
            break
        inl = new
    err = float(res[inl].mean())
    R, _ = cv2.Rodrigues(rvec)
    pose = np.eye(4)  # solvePnP gives camera-from-world; invert it
    pose[:3, :3] = R.T
    pose[:3, 3] = -R.T @ tvec.ravel()
    info = {"markers": sorted(i for i, _ in found), "inliers": len(inl), "reproj_px": err}
    return pose, info
