"""Procedural object families for the embedded dataset: one generator per ACRONYM category.

Every generator takes a numpy Generator and returns a watertight Trimesh in metres, resting on
z = 0 (its own frame; the grasps are stored in it). Dimensions are drawn uniformly from
ranges chosen to match household objects a Panda hand (0.08 m opening) can hold somewhere.
Axisymmetric parts are revolved 2-D profiles; the rest are trimesh primitives joined with
manifold3d booleans. How each category is approximated is tabulated in `bench/data/README.md`.

Each ID category also has a wide mode (`make_object(..., wide=True)`, `shapes_wide.WIDE_FAMILIES`)
that draws more: tapers and curved profiles, handle shapes and placements, wall thickness,
optional parts. Only large training sets use it; the narrow generators' draws never change, so
the shipped objects stay bit-identical. The mesh-building helpers both modes share are in
`shape_parts`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh
from trimesh.creation import box, cylinder, icosphere, torus

from grasp_bench.bench.data.shape_parts import (
    Rng,
    _SECTIONS,
    _arc,
    _at,
    _diff,
    _inter,
    _revolve,
    _rot,
    _rounded_slab,
    _u,
    _union,
)
from grasp_bench.bench.data.shapes_wide import WIDE_FAMILIES

__all__ = ["FAMILIES", "ID_FAMILIES", "OOD_FAMILIES", "make_object"]


def mug(rng: Rng) -> trimesh.Trimesh:
    """Hollow cylinder with a bottom and a torus-segment handle."""
    r, h, t, tb = _u(rng, 0.035, 0.045), _u(rng, 0.08, 0.105), _u(rng, 0.003, 0.006), 0.008
    body = _revolve([(0, 0), (r, 0), (r, h), (r - t, h), (r - t, tb), (0, tb)])
    rh = _u(rng, 0.022, min(0.032, h / 2 - 0.012))
    handle = torus(rh, _u(rng, 0.005, 0.008), major_sections=32, minor_sections=12)
    _at(handle, (r, 0.0, h / 2), _rot((1, 0, 0), np.pi / 2))  # ring in the xz plane
    # Keep only the part outside mid-wall, so that no cut face touches the cavity.
    handle = _inter(handle, _at(box((0.2, 0.2, h)), (r - t / 2 + 0.1, 0.0, h / 2)))
    return _union(body, handle)


def cup(rng: Rng) -> trimesh.Trimesh:
    """Tapered hollow cylinder (wider at the rim) with a bottom."""
    rb, h, t = _u(rng, 0.025, 0.033), _u(rng, 0.07, 0.11), _u(rng, 0.002, 0.004)
    rt = rb + _u(rng, 0.006, 0.014)
    return _revolve([(0, 0), (rb, 0), (rt, h), (rt - t, h), (rb - t, 0.006), (0, 0.006)])


def bowl(rng: Rng) -> trimesh.Trimesh:
    """Hollowed spherical cap (cut below the equator) on a low ring foot."""
    R, t = _u(rng, 0.06, 0.085), _u(rng, 0.003, 0.006)
    cut = _u(rng, 0.15, 0.45)  # rim height above the sphere centre, as a fraction of R
    a_rim = np.arcsin(cut)
    a_foot = -np.pi / 2 + 0.35
    outer = _arc(R, 0.0, a_foot, a_rim)
    inner = _arc(R - t, 0.0, a_rim, -np.pi / 2, 14)
    z_foot = outer[0][1] - 0.006
    prof = [(0.0, z_foot), (outer[0][0], z_foot)] + outer + inner
    mesh = _revolve([(max(p[0], 0.0), p[1]) for p in prof])
    mesh.apply_translation((0, 0, -z_foot))
    return mesh


def bottle(rng: Rng) -> trimesh.Trimesh:
    """Cylinder body, conical shoulder, cylindrical neck with a lip."""
    r, hb = _u(rng, 0.028, 0.038), _u(rng, 0.12, 0.18)
    rn, hs, hn = _u(rng, 0.011, 0.015), _u(rng, 0.03, 0.05), _u(rng, 0.03, 0.05)
    z1, z2 = hb, hb + hs
    return _revolve(
        [(0, 0), (r - 0.004, 0), (r, 0.004), (r, z1), (rn, z2), (rn, z2 + hn - 0.006),
         (rn + 0.002, z2 + hn - 0.004), (rn + 0.002, z2 + hn), (0, z2 + hn)]
    )  # fmt: skip


def shampoo(rng: Rng) -> trimesh.Trimesh:
    """Oval bottle with rounded shoulders and a cylindrical cap."""
    r, h, rc, hc = _u(rng, 0.03, 0.04), _u(rng, 0.12, 0.18), _u(rng, 0.012, 0.016), 0.025
    shoulder = _arc(r * 0.5, h - r * 0.5, 0.0, np.pi / 2, 8)
    prof = [(0, 0), (r - 0.006, 0), (r, 0.006), (r, h - r * 0.5)]
    prof += [(0.5 * r + p[0], p[1]) for p in shoulder[1:]] + [(0, h)]
    body = _revolve(prof)
    body.apply_scale((1.0, _u(rng, 0.45, 0.7), 1.0))  # oval cross-section
    cap = _at(cylinder(rc, hc, sections=_SECTIONS), (0.0, 0.0, h + hc / 2 - 0.002))
    return _union(body, cap)


def cap(rng: Rng) -> trimesh.Trimesh:
    """Baseball cap: a hollow hemispherical dome and a thin curved-front brim."""
    R, t, tb = _u(rng, 0.055, 0.075), _u(rng, 0.003, 0.005), 0.004
    dome = _revolve(_arc(R - t, 0.0, np.pi / 2, 0.0) + _arc(R, 0.0, 0.0, np.pi / 2))
    lb = _u(rng, 0.045, 0.07)
    brim = cylinder(R + lb, tb, sections=_SECTIONS)
    brim.apply_scale((1.0, 0.85, 1.0))
    _at(brim, (0.0, 0.0, tb / 2))
    front = _at(box((2 * (R + lb), 2 * (R + lb), 4 * tb)), (R + lb, 0.0, 0.0))
    inside = cylinder(R - t, 4 * tb, sections=_SECTIONS)
    return _union(dome, _diff(_inter(brim, front), inside))


def book(rng: Rng) -> trimesh.Trimesh:
    """Closed hardcover: page block between two covers, rounded spine along one long edge."""
    w, hgt, d = _u(rng, 0.11, 0.17), _u(rng, 0.16, 0.24), _u(rng, 0.012, 0.045)
    c = 0.0025  # cover thickness and overhang
    pages = _at(box((w - c, hgt - 2 * c, d - 2 * c)), ((w - c) / 2 + c, 0.0, d / 2))
    covers = [_at(box((w, hgt, c)), (w / 2, 0.0, z)) for z in (c / 2, d - c / 2)]
    spine = _at(cylinder(d / 2, hgt, sections=24), (c, 0.0, d / 2), _rot((1, 0, 0), np.pi / 2))
    spine = _inter(spine, _at(box((d, hgt, d)), (c - d / 2, 0.0, d / 2)))
    return _union(pages, *covers, spine, _at(box((c, hgt, d)), (c / 2, 0.0, d / 2)))


def cellphone(rng: Rng) -> trimesh.Trimesh:
    """Thin rounded slab with a slightly raised camera bump."""
    w, hgt, d = _u(rng, 0.065, 0.08), _u(rng, 0.13, 0.165), _u(rng, 0.007, 0.011)
    body = _rounded_slab(w, hgt, d, _u(rng, 0.006, 0.012))
    bump = _rounded_slab(0.022, 0.022, 0.0015, 0.004)
    bump.apply_translation((-w / 2 + 0.018, hgt / 2 - 0.018, d - 0.0002))
    return _union(body, bump)


def hammer(rng: Rng) -> trimesh.Trimesh:
    """Cylindrical handle with a box head carrying a round face and a tapered claw."""
    lh, rh = _u(rng, 0.22, 0.32), _u(rng, 0.011, 0.016)
    lhead, s = _u(rng, 0.09, 0.13), _u(rng, 0.018, 0.026)
    handle = _at(cylinder(rh, lh, sections=24), (0.0, 0.0, lh / 2))
    head = _at(box((lhead * 0.55, s, s)), (0.0, 0.0, lh + s / 2 - 0.004))
    face = cylinder(s * 0.6, lhead * 0.2, sections=24)
    _at(face, (lhead * 0.35, 0.0, lh + s / 2 - 0.004), _rot((0, 1, 0), np.pi / 2))
    x0 = -lhead * 0.275
    claw = trimesh.convex.convex_hull(
        np.array([[x0, sy * s / 2, lh - 0.004 + z] for sy in (-1, 1) for z in (0, s)]
                 + [[x0 - lhead * 0.45, sy * s / 4, lh - 0.004 + s * 0.2] for sy in (-1, 1)])
    )  # fmt: skip
    return _union(handle, head, face, claw)


def scissors(rng: Rng) -> trimesh.Trimesh:
    """Two crossed tapered blades (slightly open) with two ring handles, lying flat."""
    lb, t = _u(rng, 0.08, 0.12), _u(rng, 0.003, 0.005)
    wb, ang = _u(rng, 0.008, 0.013), _u(rng, 0.12, 0.3)
    rr, rw = _u(rng, 0.013, 0.017), _u(rng, 0.003, 0.0045)
    parts = []
    for side in (-1, 1):
        blade = trimesh.convex.convex_hull(
            np.array([[0, -wb / 2, 0], [0, wb / 2, 0], [lb, 0.0015, 0], [lb, -0.0015, 0],
                      [0, -wb / 2, t], [0, wb / 2, t], [lb, 0.0015, t], [lb, -0.0015, t],
                      [-0.03, -wb / 3, 0], [-0.03, wb / 3, 0], [-0.03, -wb / 3, t],
                      [-0.03, wb / 3, t]])
        )  # fmt: skip
        ring = torus(rr, rw, major_sections=28, minor_sections=10)
        ring.apply_scale((1.2, 1.0, t / (2 * rw)))
        ring.apply_translation((-0.03 - rr * 1.1, 0.0, t / 2))
        arm = _union(blade, ring)
        R = _rot((0, 0, 1), side * ang / 2)
        arm.apply_transform(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
        arm.apply_translation((0.0, 0.0, t if side > 0 else 0.0))  # the blades are stacked
        parts.append(arm)
    pivot = _at(cylinder(0.004, 2 * t, sections=16), (0.0, 0.0, t))
    return _union(*parts, pivot)


# ---- OOD categories ------------------------------------------------------------------------


def donut(rng: Rng) -> trimesh.Trimesh:
    """Torus, slightly flattened."""
    mesh = torus(_u(rng, 0.03, 0.045), _u(rng, 0.014, 0.022), major_sections=40, minor_sections=16)
    mesh.apply_scale((1.0, 1.0, _u(rng, 0.75, 1.0)))
    return mesh


def pencil(rng: Rng) -> trimesh.Trimesh:
    """Long hexagonal prism with a conical sharpened tip, lying along x."""
    L, r, lt = _u(rng, 0.14, 0.19), _u(rng, 0.0035, 0.0045), _u(rng, 0.015, 0.022)
    body = _at(cylinder(r, L, sections=6), (0.0, 0.0, L / 2))
    tip = _at(trimesh.creation.cone(r, lt, sections=6), (0.0, 0.0, L))
    mesh = _union(body, tip)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
    return mesh


def car(rng: Rng) -> trimesh.Trimesh:
    """Toy car: body slab, tapered cabin, four wheels."""
    L, W, H = _u(rng, 0.1, 0.15), _u(rng, 0.045, 0.065), _u(rng, 0.018, 0.026)
    rw = _u(rng, 0.011, 0.015)
    z0 = rw * 0.8
    body = _at(box((L, W, H)), (0.0, 0.0, z0 + H / 2))
    cl, ch = L * _u(rng, 0.4, 0.55), H * _u(rng, 0.7, 1.0)
    ztop = z0 + H
    cabin = trimesh.convex.convex_hull(
        np.array([[sx * cl / 2, sy * W * 0.45, ztop - 0.001] for sx in (-1, 1) for sy in (-1, 1)]
                 + [[sx * cl * 0.32, sy * W * 0.4, ztop + ch] for sx in (-1, 1) for sy in (-1, 1)])
    )  # fmt: skip
    wheels = [
        _at(cylinder(rw, W * 0.18, sections=20), (sx * L * 0.32, sy * (W / 2), rw),
            _rot((1, 0, 0), np.pi / 2))
        for sx in (-1, 1) for sy in (-1, 1)
    ]  # fmt: skip
    return _union(body, cabin, *wheels)


def laptop(rng: Rng) -> trimesh.Trimesh:
    """Base slab and lid slab hinged along their back edge, opened by an angle."""
    w, dep, t = _u(rng, 0.2, 0.3), _u(rng, 0.14, 0.2), _u(rng, 0.006, 0.012)
    opening = _u(rng, np.deg2rad(60), np.deg2rad(120))
    base = _at(box((w, dep, t)), (0.0, 0.0, t / 2))
    lid = box((w, dep, t * 0.6))
    lid.apply_translation((0.0, dep / 2, t * 0.3))  # hinge line at the lid's y = 0 edge
    lid.apply_transform(trimesh.transformations.rotation_matrix(np.pi - opening, (-1, 0, 0)))
    lid.apply_translation((0.0, dep / 2, t))
    hinge = _at(cylinder(t * 0.6, w, sections=16), (0.0, dep / 2, t), _rot((0, 1, 0), np.pi / 2))
    return _union(base, lid, hinge)


def rubikscube(rng: Rng) -> trimesh.Trimesh:
    """3 x 3 x 3 cubelets with grooves between them, on a slightly smaller core."""
    s = _u(rng, 0.05, 0.06)
    g = 0.0012  # groove width
    c = s / 3
    cubelets = [
        _at(box((c - g,) * 3), (i * c, j * c, k * c + s / 2))
        for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
        if (i, j, k) != (0, 0, 0)
    ]  # fmt: skip
    core = _at(box((s - 0.003,) * 3), (0.0, 0.0, s / 2))
    return _union(core, *cubelets)


def spoon(rng: Rng) -> trimesh.Trimesh:
    """Shallow ellipsoid bowl (a hollowed half-ellipsoid) joined to a flat tapered handle."""
    a, b, dep, t = _u(rng, 0.022, 0.03), _u(rng, 0.015, 0.02), _u(rng, 0.008, 0.012), 0.002
    outer = icosphere(subdivisions=3)
    outer.apply_scale((a, b, dep))
    inner = icosphere(subdivisions=3)
    inner.apply_scale((a - t, b - t, dep - t))
    top = _at(box((3 * a, 3 * b, 2 * dep)), (0.0, 0.0, dep))
    bowl_ = _diff(outer, inner, top)
    lh = _u(rng, 0.1, 0.14)
    handle = trimesh.convex.convex_hull(
        np.array([[a * 0.8, sy * 0.004, z] for sy in (-1, 1) for z in (-0.002, 0.0)]
                 + [[a + lh, sy * 0.009, z + 0.012] for sy in (-1, 1) for z in (-0.003, 0.0)])
    )  # fmt: skip
    mesh = _union(bowl_, handle)
    mesh.apply_translation((0.0, 0.0, -mesh.bounds[0, 2]))
    return mesh


ID_FAMILIES: dict[str, Callable[[Rng], trimesh.Trimesh]] = {
    "Book": book, "Bottle": bottle, "Bowl": bowl, "Cap": cap, "CellPhone": cellphone,
    "Cup": cup, "Hammer": hammer, "Mug": mug, "Scissors": scissors, "Shampoo": shampoo,
}  # fmt: skip
OOD_FAMILIES: dict[str, Callable[[Rng], trimesh.Trimesh]] = {
    "Car": car, "Donut": donut, "Laptop": laptop, "Pencil": pencil,
    "RubiksCube": rubikscube, "Spoon": spoon,
}  # fmt: skip
FAMILIES = {**ID_FAMILIES, **OOD_FAMILIES}


def make_object(category: str, rng: Rng, wide: bool = False) -> trimesh.Trimesh:
    """One random instance of a category, watertight, in metres.

    `wide` draws from the ID categories' wide mode (more sizes, proportions and structure, for
    large training sets); the default narrow mode makes the shipped objects.

    Raises:
        KeyError: unknown category (or an OOD category with `wide`).
        ValueError: the boolean result is not watertight (a bug in a family's ranges).
    """
    mesh = (WIDE_FAMILIES if wide else FAMILIES)[category](rng)
    check = mesh.copy()
    check.merge_vertices()  # as after an OBJ round trip: coincident vertices get merged
    if not check.is_watertight or mesh.volume <= 0:
        raise ValueError(f"{category}: generated mesh is not a watertight solid")
    return mesh
