"""Antipodal grasp candidates in the ACRONYM style, filtered by an open-hand collision check.

Sampling (after NVIDIA's graspsampling `AntipodalSampler`, the one behind ACRONYM):
1. draw a surface point p with its outward normal n (area-weighted);
2. cast a ray from just inside p along -n; the exit points of the solid along it (hits whose
   face normal points along the ray) are chord ends; keep, at random, either the first exit
   or the farthest one within `MAX_OPENING` (so both thin walls and whole bodies get pinched);
3. the grasp x axis is the chord direction, the grasp centre its midpoint, at
   `GRASP_CENTER_Z` along +z from the hand origin;
4. the approach axis z is rotated about the chord by `orientations` evenly spaced angles
   (with a random phase per chord).
Candidates whose open hand intersects the mesh (python-fcl, the simulator's own hand
geometry) are dropped; all survivors go to the simulator, which labels them.
"""

from __future__ import annotations

import numpy as np
import trimesh

from grasp_bench.sim.gripper import GRASP_CENTER_Z, MAX_OPENING
from grasp_bench.sim.precheck import PreChecker

__all__ = ["sample_chords", "chord_grasps", "collision_free", "antipodal_candidates"]

_EPS = 1e-5


def sample_chords(
    mesh: trimesh.Trimesh, n: int, rng: np.random.Generator, max_width: float = MAX_OPENING
) -> tuple[np.ndarray, np.ndarray]:
    """Antipodal chords of a watertight mesh.

    Returns:
        (a (m, 3), b (m, 3)): chord end points, m <= n (rays without a valid exit are dropped).
    """
    points, faces = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    normals = mesh.face_normals[faces]
    origins = points - _EPS * normals
    locs, ray_idx, tri_idx = mesh.ray.intersects_location(
        origins, -normals, multiple_hits=True
    )
    depth = np.einsum("ij,ij->i", locs - origins[ray_idx], -normals[ray_idx])
    exiting = np.einsum("ij,ij->i", mesh.face_normals[tri_idx], -normals[ray_idx]) > 0
    ok = exiting & (depth > 1e-4) & (depth <= max_width)
    pick_far = rng.random(n) < 0.5
    a, b = [], []
    for i in range(n):
        hits = np.flatnonzero(ok & (ray_idx == i))
        if len(hits) == 0:
            continue
        j = hits[np.argmax(depth[hits])] if pick_far[i] else hits[np.argmin(depth[hits])]
        a.append(points[i])
        b.append(locs[j])
    if not a:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.asarray(a), np.asarray(b)


def chord_grasps(
    a: np.ndarray, b: np.ndarray, orientations: int, rng: np.random.Generator
) -> np.ndarray:
    """Hand poses pinching each chord.

    Args:
        a, b: (m, 3) chord ends.
        orientations: rotations about the chord per chord.
    Returns:
        (m * orientations, 4, 4) grasp poses, chord-major.
    """
    x = b - a
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    centre = 0.5 * (a + b)
    # Any unit vector perpendicular to x, then rotate it about x.
    helper = np.where(np.abs(x[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(x, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(x, u)
    phase = rng.uniform(0, 2 * np.pi, len(x))
    angles = phase[:, None] + np.arange(orientations)[None] * (2 * np.pi / orientations)
    z = np.cos(angles)[..., None] * u[:, None] + np.sin(angles)[..., None] * v[:, None]
    xs = np.broadcast_to(x[:, None], z.shape)
    T = np.zeros((len(x), orientations, 4, 4))
    T[..., :3, 0] = xs
    T[..., :3, 1] = np.cross(z, xs)
    T[..., :3, 2] = z
    T[..., :3, 3] = centre[:, None] - GRASP_CENTER_Z * z
    T[..., 3, 3] = 1.0
    return T.reshape(-1, 4, 4)


def collision_free(mesh: trimesh.Trimesh, grasps: np.ndarray) -> np.ndarray:
    """(n,) bool: the open hand at each pose does not intersect the mesh."""
    checker = PreChecker(mesh.vertices, mesh.faces)
    return np.array([not checker.hand_collides(g) for g in grasps], dtype=bool)


def antipodal_candidates(
    mesh: trimesh.Trimesh,
    n: int,
    rng: np.random.Generator,
    orientations: int = 6,
    max_rounds: int = 10,
) -> np.ndarray:
    """About n collision-free antipodal grasps (fewer when the object offers fewer).

    Chords are drawn in rounds until n collision-free grasps are found or `max_rounds` rounds
    have run; the result is trimmed to n, keeping the draw order (deterministic for the rng).

    Returns:
        (k, 4, 4) float64 grasp poses in the mesh frame, k <= n.
    """
    found: list[np.ndarray] = []
    total = 0
    for _ in range(max_rounds):
        need = n - total
        if need <= 0:
            break
        n_chords = max(16, int(np.ceil(3 * need / orientations)))
        a, b = sample_chords(mesh, n_chords, rng)
        if len(a) == 0:
            continue
        grasps = chord_grasps(a, b, orientations, rng)
        grasps = grasps[collision_free(mesh, grasps)]
        found.append(grasps)
        total += len(grasps)
    if not found:
        return np.zeros((0, 4, 4))
    return np.concatenate(found)[:n]
