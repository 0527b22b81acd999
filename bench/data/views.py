"""Per-object observations: surface clouds, SDF samples, single-view partial clouds.

Partial views: cameras sit on a Fibonacci sphere around the mesh centroid and cast a square
grid of parallel rays (an orthographic depth camera) over the object's bounding sphere; the
first hits are the observed points. A reference grasp counts as *observed* in a view when at
least `MIN_OBSERVED_POINTS` observed points fall inside its *centre region*: the slice of the
closing region (the box swept by the finger pads, `grasp_bench.sim.gripper.closing_region`)
within `CENTRE_HALF_DEPTH` of the grasp centre along the approach axis, i.e. the box of
extents (0.08, 0.021, 0.02) m about (0, 0, 0.10) in the grasp frame. So the surface the
fingers would squeeze, around where they would squeeze it, was seen by the camera.

SDF sign convention: negative inside the solid, positive outside (trimesh's is the opposite).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import trimesh

from grasp_bench.sim.gripper import GRASP_CENTER, closing_region

if TYPE_CHECKING:
    import h5py

__all__ = [
    "write_training_arrays",
    "MIN_OBSERVED_POINTS",
    "CENTRE_HALF_DEPTH",
    "surface_cloud",
    "sdf_samples",
    "fibonacci_sphere",
    "render_view",
    "view_rays",
    "first_hits",
    "views_from_hit_rays",
    "visible_points",
    "observed_grasps",
    "single_views",
]

MIN_OBSERVED_POINTS = 5
CENTRE_HALF_DEPTH = 0.01


def surface_cloud(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """(n, 3) float32 area-uniform surface samples."""
    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    return pts.astype(np.float32)


def sdf_samples(
    mesh: trimesh.Trimesh, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Points near and around the surface with their signed distances.

    Half are surface samples jittered by N(0, 5 mm), a quarter by N(0, 2 cm), a quarter uniform
    in the bounding box padded by 2 cm.

    Returns:
        (points (n, 3) float32, values (n,) float32), negative inside.
    """
    n_near, n_mid = n // 2, n // 4
    n_box = n - n_near - n_mid
    surf, _ = trimesh.sample.sample_surface(mesh, n_near + n_mid, seed=int(rng.integers(2**31)))
    sigma = np.r_[np.full(n_near, 0.005), np.full(n_mid, 0.02)][:, None]
    near = surf + rng.normal(size=surf.shape) * sigma
    lo, hi = mesh.bounds[0] - 0.02, mesh.bounds[1] + 0.02
    box = rng.uniform(lo, hi, size=(n_box, 3))
    pts = np.vstack([near, box])
    values = -trimesh.proximity.signed_distance(mesh, pts)
    return pts.astype(np.float32), values.astype(np.float32)


def fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def view_rays(mesh: trimesh.Trimesh, direction: np.ndarray, resolution: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """The ray grid of an orthographic camera looking at the centroid from `direction`.

    Args:
        direction: (3,) unit vector from the centroid towards the camera.
        resolution: rays per side of the square ray grid.
    Returns:
        origins (resolution**2, 3) and the common ray direction (3,), float64.
    """
    centre = mesh.bounding_sphere.primitive.center
    radius = mesh.bounding_sphere.primitive.radius
    d = -np.asarray(direction, dtype=float)
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    s = np.linspace(-radius, radius, resolution)
    gu, gv = np.meshgrid(s, s, indexing="ij")
    return centre - 2.0 * radius * d + gu.reshape(-1, 1) * u + gv.reshape(-1, 1) * v, d


def first_hits(mesh: trimesh.Trimesh, origins: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First hits of parallel rays: points (k, 3) float64 and the index (k,) of the ray each
    belongs to, ascending. Each ray's hit is computed on its own, so a subset of the rays gives
    the same points as the whole grid."""
    locs, ray_idx, _ = mesh.ray.intersects_location(
        origins, np.broadcast_to(direction, origins.shape), multiple_hits=False
    )
    order = np.argsort(ray_idx, kind="stable")  # the ray engine's hit order is not fixed
    return locs[order], ray_idx[order]


def render_view(mesh: trimesh.Trimesh, direction: np.ndarray, resolution: int = 64) -> np.ndarray:
    """Observed points of an orthographic camera looking at the centroid from `direction`.

    Args:
        direction: (3,) unit vector from the centroid towards the camera.
        resolution: rays per side of the square ray grid.
    Returns:
        (k, 3) float64 first-hit points, in ray order.
    """
    return first_hits(mesh, *view_rays(mesh, direction, resolution))[0]


def visible_points(points: np.ndarray, direction: np.ndarray, exponent: float = 2.0) -> np.ndarray:
    """Indices of the points a camera far along `direction` sees: the hidden-point-removal
    operator (Katz, Tal and Basri, "Direct visibility of point sets", 2007) on a surface sample.

    Each point is reflected through a large sphere about the camera (spherical flipping); the
    points whose reflections lie on the convex hull of the reflections and the camera are the
    visible ones. Far cheaper than ray casting (one convex hull), so that a fresh single view can
    be drawn for every training item.

    Args:
        points: (n, 3) surface sample (m). direction: (3,) unit vector from the object towards the
            camera, which sits at 10 bounding radii along it (nearly orthographic).
        exponent: the flipping sphere's radius is 10**exponent times the farthest point's distance
            (larger: more points count as visible; 2 keeps back-facing points of a 4096-point
            sample of the embedded objects under 3 %, 3 lets up to 15 % through).
    Returns:
        (k,) int indices into `points`, ascending.
    """
    from scipy.spatial import ConvexHull

    centre = points.mean(axis=0)
    radius = float(np.linalg.norm(points - centre, axis=1).max())
    camera = centre + 10.0 * max(radius, 1e-9) * np.asarray(direction, dtype=float)
    local = points - camera
    norms = np.maximum(np.linalg.norm(local, axis=1, keepdims=True), 1e-12)
    sphere = norms.max() * 10.0 ** exponent
    flipped = local + 2.0 * (sphere - norms) * local / norms
    hull = ConvexHull(np.vstack([flipped, np.zeros((1, 3))]))
    return np.sort(hull.vertices[hull.vertices < len(points)])


def observed_grasps(
    grasps: np.ndarray, points: np.ndarray, min_points: int = MIN_OBSERVED_POINTS
) -> np.ndarray:
    """(n,) bool: at least `min_points` of `points` (k, 3) lie in each grasp's centre region."""
    if len(grasps) == 0:
        return np.zeros(0, dtype=bool)
    extents, _ = closing_region()
    extents = np.array([extents[0], extents[1], 2 * CENTRE_HALF_DEPTH])
    centre = GRASP_CENTER
    R, t = grasps[:, :3, :3], grasps[:, :3, 3]
    # R^T (p - t) for every grasp and point, as a batched matmul (row vectors times R): about 3x
    # faster than the equivalent einsum, which matters as training cuts a view for every item.
    local = np.matmul(points[None] - t[:, None], R)
    inside = (np.abs(local - centre) <= extents / 2).all(axis=-1)
    return inside.sum(axis=1) >= min_points


def single_views(
    mesh: trimesh.Trimesh, grasps: np.ndarray, n_views: int, n_points: int, rng: np.random.Generator,
    with_hit_rays: bool = False,
) -> tuple[np.ndarray, ...]:
    """The stored single views of an object (`views/*` of a dataset's h5 files).

    Cameras on `fibonacci_sphere(n_views)`; each view's first hits (`render_view`) are resampled
    to `n_points` (with replacement when fewer, sorted in hit order); a view that sees nothing
    stays all zeros.

    Args:
        grasps: (n, 4, 4) the object's grasps, for the observed masks.
        with_hit_rays: also return which rays of each view's grid hit (what `views_from_hit_rays`
            rebuilds the points from).
    Returns:
        (directions (V, 3) float32, points (V, P, 3) float32, observed (V, n) bool:
        `observed_grasps` of each grasp in each view), and with `with_hit_rays` (V, R) bool.
    """
    dirs = fibonacci_sphere(n_views)
    points = np.zeros((n_views, n_points, 3), dtype=np.float32)
    observed = np.zeros((n_views, len(grasps)), dtype=bool)
    hit_rays = None
    for v, d in enumerate(dirs):
        origins, ray_dir = view_rays(mesh, d)
        hits, rays = first_hits(mesh, origins, ray_dir)
        if hit_rays is None:
            hit_rays = np.zeros((n_views, len(origins)), dtype=bool)
        hit_rays[v, rays] = True
        observed[v] = observed_grasps(grasps, hits)
        if len(hits):
            pick = rng.choice(len(hits), n_points, replace=len(hits) < n_points)
            points[v] = hits[np.sort(pick)]
    out = (dirs.astype(np.float32), points, observed)
    return (*out, hit_rays) if with_hit_rays else out


def views_from_hit_rays(
    mesh: trimesh.Trimesh, hit_rays: np.ndarray, n_points: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """`single_views`' directions and points without casting the whole ray grids: given which
    rays hit (V, R) bool, the same draws pick the same hits, and only the picked rays are cast.

    Returns:
        directions (V, 3) float32 and points (V, P, 3) float32, equal to `single_views`' for the
        mesh and generator state that `hit_rays` came from (the observed masks need every hit
        and are not rebuilt here).
    """
    n_views = len(hit_rays)
    dirs = fibonacci_sphere(n_views)
    points = np.zeros((n_views, n_points, 3), dtype=np.float32)
    for v, d in enumerate(dirs):
        rays = np.flatnonzero(hit_rays[v])
        if not len(rays):
            continue
        pick = rng.choice(len(rays), n_points, replace=len(rays) < n_points)
        wanted = rays[np.sort(pick)]
        origins, ray_dir = view_rays(mesh, d)
        unique, inverse = np.unique(wanted, return_inverse=True)
        hits, cast = first_hits(mesh, origins[unique], ray_dir)
        if not np.array_equal(cast, np.arange(len(unique))):
            raise ValueError(f"view {v}: {len(unique) - len(cast)} of the rays that hit the mesh miss it now")
        points[v] = hits[inverse]
    return dirs.astype(np.float32), points


def write_training_arrays(
    f: h5py.File, cloud: np.ndarray, sdf: tuple[np.ndarray, np.ndarray],
    views: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Write the arrays training reads beside an object's grasps (one definition of their keys,
    for `data build` and `data prepare`), gzip-compressed.

    Args:
        f: the object's h5 file, open for writing.
        cloud: (N, 3) surface sample -> `cloud/points`.
        sdf: (S, 3) points and (S,) signed distances -> `sdf/points`, `sdf/values`.
        views: (V, 3) directions, (V, P, 3) points and (V, n) observed masks -> `views/...`.
    """
    z = {"compression": "gzip", "shuffle": True}
    arrays = {"cloud/points": cloud, "sdf/points": sdf[0], "sdf/values": sdf[1],
              "views/directions": views[0], "views/points": views[1], "views/observed": views[2]}
    for key, data in arrays.items():
        f.create_dataset(key, data=data, **z)
