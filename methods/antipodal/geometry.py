"""Normals and antipodal pairs of a point cloud (numpy/scipy only)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from grasp_bench.methods.antipodal.hand import hand_hulls
from grasp_bench.methods.api import MAX_OPENING

__all__ = ["NEIGHBOURS", "FRICTION_DEG", "estimate_normals", "antipodal_pairs"]

NEIGHBOURS = 16
"""k of the PCA normal estimate (points, the point itself included)."""

FRICTION_DEG = 12.0
"""Half-angle of the cone around the pair axis each contact normal must lie in (deg). Chosen on
the `train` split (50 grasps per object): 20 deg gave 83.9 % SR, 12 deg 87.1 % (4 mm clearance)."""

MIN_WIDTH_M = 0.002
"""Shortest pair (m): closer points are neighbours on one surface, not two sides."""

FINGER_LINE_M = 0.006
"""Radius around the closing line within which a cloud point is inside an open finger at any
approach angle and depth (the finger is 21 mm wide and reaches 7 mm past the shallowest
midpoint, 21 mm before the deepest)."""

FALLBACK_PAIRS = 64
"""Pairs kept when none passes the cone test: the most nearly antipodal ones."""


def estimate_normals(cloud: np.ndarray, k: int = NEIGHBOURS) -> np.ndarray:
    """(N, 3) unit normals: the least-variance direction of each point's k nearest neighbours,
    oriented away from the cloud's centroid (right on convex parts, not inside a bowl: the cone
    test therefore reads the normals' lines, not their signs)."""
    cloud = np.asarray(cloud, dtype=np.float64)
    k = min(k, len(cloud))
    _, index = cKDTree(cloud).query(cloud, k=k)
    neighbours = cloud[index.reshape(len(cloud), k)]
    centred = neighbours - neighbours.mean(axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", centred, centred))
    normals = vectors[:, :, 0]  # eigh sorts ascending: the first is the least variance
    outward = np.einsum("ni,ni->n", normals, cloud - cloud.mean(axis=0))
    return normals * np.where(outward < 0, -1.0, 1.0)[:, None]


def _fingers_clear(tree: cKDTree, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(P,) bool: no cloud point within `FINGER_LINE_M` of the closing line where the open
    fingers sit (beyond both ends, 40-66 mm from the midpoint): a pair failing this collides
    at every approach angle and depth, so it is dropped before any is drawn (e.g. a mug's
    inner-wall pairs, whose outer walls are where the fingers would be)."""
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    bounds = hand_hulls()[1][0]  # the left finger's x extent, at +x
    reach = np.linspace(bounds[0, 0], bounds[1, 0], 3)
    axis = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    mid = 0.5 * (a + b)
    probes = mid[:, None, None] + np.array([-1.0, 1.0])[:, None, None] * reach[:, None] * axis[:, None, None]
    distance, _ = tree.query(probes.reshape(-1, 3), distance_upper_bound=FINGER_LINE_M)
    return np.isinf(distance).reshape(len(a), -1).all(axis=1)


def antipodal_pairs(cloud: np.ndarray, normals: np.ndarray,
                    friction_deg: float = FRICTION_DEG) -> tuple[np.ndarray, np.ndarray, bool]:  # fmt: skip
    """Pairs within the opening whose normals' lines both lie within `friction_deg` of the pair
    axis: (a (P, 3), b (P, 3), True). None pass: the `FALLBACK_PAIRS` nearest to passing and
    False; no two points 2-80 mm apart: one chord through the centroid (`_centroid_chord`).

    Signs are not read: an outward normal inside a cavity is unknowable from the centroid, and
    the rim of a bowl (outer wall against inner wall) is where it is grasped.
    """
    tree = cKDTree(cloud)
    pairs = tree.query_pairs(MAX_OPENING, output_type="ndarray")
    if len(pairs) == 0:
        return _centroid_chord(cloud)
    # Both lines within the cone of the axis implies them within twice its angle of each other:
    # a cheap first filter of the (often 10^5) pairs within reach.
    parallel = np.abs(np.einsum("ni,ni->n", normals[pairs[:, 0]], normals[pairs[:, 1]]))
    close = parallel >= np.cos(np.radians(2.0 * friction_deg))
    pairs = pairs[close] if close.any() else pairs
    a, b = cloud[pairs[:, 0]], cloud[pairs[:, 1]]
    width = np.linalg.norm(b - a, axis=1)
    axis = (b - a) / np.maximum(width, 1e-12)[:, None]
    score = np.minimum(np.abs(np.einsum("ni,ni->n", normals[pairs[:, 0]], axis)),
                       np.abs(np.einsum("ni,ni->n", normals[pairs[:, 1]], axis)))  # fmt: skip
    score[width <= MIN_WIDTH_M] = -np.inf
    good = np.flatnonzero(score >= np.cos(np.radians(friction_deg)))
    good = good[_fingers_clear(tree, a[good], b[good])]
    if len(good):
        return a[good], b[good], True
    best = np.argsort(-score, kind="stable")[:FALLBACK_PAIRS]
    best = best[width[best] > MIN_WIDTH_M]
    return (a[best], b[best], False) if len(best) else _centroid_chord(cloud)


def _centroid_chord(cloud: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """The last resort, for clouds with no two points 2-80 mm apart: one 4 cm chord through the
    centroid along the cloud's thinnest axis."""
    _, vectors = np.linalg.eigh(np.cov(cloud.T) if len(cloud) > 1 else np.eye(3))
    centre, half = cloud.mean(axis=0), 0.25 * MAX_OPENING * vectors[:, 0]
    return (centre - half)[None], (centre + half)[None], False
