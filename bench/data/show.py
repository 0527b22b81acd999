"""Pictures of one object: a rerun recording (.rrd) and a matplotlib PNG.

Both draw the mesh, its surface cloud, and positive (green) / negative (red) grasps as
ACRONYM gripper markers (stem, cross-bar, two fingers) made of line strips.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from grasp_bench.bench.data.acronym import GraspFile
from grasp_bench.sim.gripper import CONTROL_POINTS

__all__ = ["marker_strips", "write_rerun", "write_png"]

GREEN = (40, 180, 60)
RED = (220, 50, 40)


def marker_strips(grasps: np.ndarray) -> np.ndarray:
    """The gripper marker of each grasp as two 4-point polylines (the one marker writer: data
    pictures and report recordings both draw it).

    Strip 0 is the stem (base -> palm, palm repeated to 4 points), strip 1 the U of
    fingertip +x -> knuckle +x -> knuckle -x -> fingertip -x.

    Args:
        grasps: (n, 4, 4).
    Returns:
        (n, 2, 4, 3) points in the grasps' frame.
    """
    p = CONTROL_POINTS  # base, palm, knuckle+x, knuckle-x, tip+x, tip-x
    local = np.stack([p[[0, 1, 1, 1]], p[[4, 2, 3, 5]]])  # (2, 4, 3)
    grasps = np.asarray(grasps, dtype=np.float64)
    world = np.einsum("nij,skj->nski", grasps[:, :3, :3], local) + grasps[:, None, None, :3, 3]
    return world


def _pick(g: GraspFile, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    pos, neg = g.positives, g.negatives
    pos = pos[rng.choice(len(pos), min(n, len(pos)), replace=False)] if len(pos) else pos
    neg = neg[rng.choice(len(neg), min(n, len(neg)), replace=False)] if len(neg) else neg
    return pos, neg


def write_rerun(g: GraspFile, path: Path, n_grasps: int = 40, seed: int = 0) -> Path:
    """Write `path` (.rrd) with entities mesh, cloud, grasps/positive, grasps/negative."""
    import rerun as rr

    mesh = g.mesh()
    pos, neg = _pick(g, n_grasps, np.random.default_rng(seed))
    rec = rr.RecordingStream("grasp-bench-data", recording_id=g.object_id)
    rec.save(str(path))
    rec.log("object/mesh", rr.Mesh3D(vertex_positions=mesh.vertices,
                                     triangle_indices=mesh.faces,
                                     vertex_normals=mesh.vertex_normals,
                                     albedo_factor=(180, 180, 200, 255)), static=True)  # fmt: skip
    if "cloud/points" in g.extras:
        rec.log("object/cloud", rr.Points3D(g.extras["cloud/points"], radii=0.0008,
                                            colors=(60, 60, 220)), static=True)  # fmt: skip
    for name, grasps, color in (("positive", pos, GREEN), ("negative", neg, RED)):
        if len(grasps):
            strips = marker_strips(grasps).reshape(-1, 4, 3)
            rec.log(f"grasps/{name}", rr.LineStrips3D(strips, colors=color, radii=0.0005),
                    static=True)  # fmt: skip
    rec.flush()
    return path


def write_png(g: GraspFile, path: Path, n_grasps: int = 15, seed: int = 0) -> Path:
    """Write a matplotlib 3-D view: mesh (grey), cloud (blue), grasps (green / red)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    mesh = g.mesh()
    pos, neg = _pick(g, n_grasps, np.random.default_rng(seed))
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="3d")
    ax.add_collection3d(Poly3DCollection(mesh.triangles, facecolor=(0.7, 0.7, 0.75, 0.35),
                                         edgecolor=(0.4, 0.4, 0.45, 0.15), linewidth=0.2))  # fmt: skip
    if "cloud/points" in g.extras:
        c = g.extras["cloud/points"]
        ax.scatter(c[:, 0], c[:, 1], c[:, 2], s=1, c="tab:blue")
    for grasps, color in ((neg, "tab:red"), (pos, "tab:green")):
        for strips in marker_strips(grasps):
            for s in strips:
                ax.plot(s[:, 0], s[:, 1], s[:, 2], color=color, linewidth=1)
    pts = np.vstack([mesh.vertices, *(m.reshape(-1, 3) for m in (marker_strips(pos),
                                                                 marker_strips(neg)))])  # fmt: skip
    centre, half = pts.mean(axis=0), (pts.max(axis=0) - pts.min(axis=0)).max() / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_title(f"{g.object_id[:40]}\n{int(g.success.sum())}/{len(g.success)} positive "
                 f"({g.label_source}); shown: {len(pos)} green, {len(neg)} red", fontsize=9)  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
