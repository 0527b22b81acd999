"""The wide mode of the embedded dataset's ID categories (`shapes.make_object(..., wide=True)`):
tapers and curved profiles, handle shapes and placements, wall thickness, optional parts, for
large training sets. The narrow generators (`shapes`) keep their draws untouched, so that the
shipped objects stay the objects they are.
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

__all__ = ["WIDE_FAMILIES"]


# ---- wide mode of the ID categories (large training sets) ---------------------------------
# The narrow generators above keep their draws untouched, so that the shipped objects stay
# the objects they are; these draw more (sizes, proportions and structure) for training.


def _pick(rng: Rng, options: tuple[str, ...]) -> str:
    return options[int(rng.integers(len(options)))]


def _side(rng: Rng, r_lo: float, r_hi: float, n: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """A side profile: heights s in [0, 1] and radii r(s), a straight taper plus a belly or waist.

    Bottom and top radii are drawn in [r_lo, r_hi]; the curve bows out or in by up to 12 %.
    """
    s = np.linspace(0.0, 1.0, n)
    r0, r1 = _u(rng, r_lo, r_hi), _u(rng, r_lo, r_hi)
    r = r0 + (r1 - r0) * s + _u(rng, -0.12, 0.12) * min(r0, r1) * np.sin(np.pi * s)
    return s, r


def _solid_side(s: np.ndarray, r: np.ndarray, h: float) -> trimesh.Trimesh:
    """Solid of revolution of the side profile (s, r) scaled to height h, closed top and bottom."""
    return _revolve([(0.0, 0.0)] + [(float(b), float(a * h)) for a, b in zip(s, r)] + [(0.0, h)])


def _cavity(s: np.ndarray, r: np.ndarray, h: float, t: float, tb: float) -> trimesh.Trimesh:
    """The inside of a vessel with that side: wall t, floor tb thick, open 1 cm above the rim."""
    prof = [(0.0, tb), (float(np.interp(tb / h, s, r)) - t, tb)]
    prof += [(float(b) - t, float(a * h)) for a, b in zip(s, r) if a * h > tb + 1e-4]
    return _revolve(prof + [(float(r[-1]) - t, h + 0.01), (0.0, h + 0.01)])


def mug_wide(rng: Rng) -> trimesh.Trimesh:
    """Mug: tapered or curved wall, round, tall-oval or angular handle at a random height."""
    h, t, tb = _u(rng, 0.07, 0.13), _u(rng, 0.0025, 0.007), _u(rng, 0.005, 0.012)
    s, r = _side(rng, 0.03, 0.05)
    rm, kind = _u(rng, 0.004, 0.008), _pick(rng, ("round", "oval", "angular"))
    kz = 1.0 if kind == "round" else _u(rng, 1.1, 1.6)
    span = min(_u(rng, 0.018, 0.03) * kz, (h - tb) / 2 - rm - 0.004)  # handle half-height
    zc = _u(rng, tb + span + rm + 0.002, h - span - rm - 0.002)
    reach = span if kind == "round" else _u(rng, 0.014, 0.03)  # stand-off from the wall
    if kind == "angular":  # a C of three bars, square section
        bar = _at(box((2 * rm, 2 * rm, 2 * (span + rm))), (reach, 0.0, 0.0))
        arms = [_at(box((reach + 0.02, 2 * rm, 2 * rm)), (reach / 2 - 0.01, 0.0, sz * span))
                for sz in (-1, 1)]  # fmt: skip
        handle = _union(bar, *arms)
    elif kind == "oval":  # elliptic ring of flat section
        up = _rot((1, 0, 0), np.pi / 2)
        ring = [_at(cylinder(1.0, w, sections=32), (0.0, 0.0, 0.0), up) for w in (2 * rm, 3 * rm)]
        ring[0].apply_scale((reach + rm, 1.0, span + rm))
        ring[1].apply_scale((reach - rm, 1.0, span - rm))
        handle = _diff(*ring)
    else:  # torus ring
        handle = torus(span, rm, major_sections=32, minor_sections=12)
        handle = _at(handle, (0.0, 0.0, 0.0), _rot((1, 0, 0), np.pi / 2))
    handle.apply_translation((float(np.interp(zc / h, s, r)), 0.0, zc))
    handle = _inter(handle, _at(box((0.3, 0.3, h)), (0.151, 0.0, h / 2)))  # the x > 0 half
    return _diff(_union(_solid_side(s, r, h), handle), _cavity(s, r, h, t, tb))


def cup_wide(rng: Rng) -> trimesh.Trimesh:
    """Cup: straight, flared or bellied wall (either way tapered), thin or thick, optional rim bead."""
    h, t, tb = _u(rng, 0.06, 0.14), _u(rng, 0.0015, 0.005), _u(rng, 0.003, 0.01)
    s, r = _side(rng, 0.022, 0.045)
    mesh = _diff(_solid_side(s, r, h), _cavity(s, r, h, t, tb))
    if rng.random() < 0.4:  # rolled rim, as on paper and plastic cups
        rb = _u(rng, 0.6, 1.0) * t + 0.001
        bead = torus(float(r[-1]) - t / 2, rb, major_sections=_SECTIONS, minor_sections=10)
        mesh = _union(mesh, _at(bead, (0.0, 0.0, h - rb)))
    return mesh


def bowl_wide(rng: Rng) -> trimesh.Trimesh:
    """Bowl: elliptic (shallow to deep) hollow cap, any rim height, foot disc of any size."""
    R, t = _u(rng, 0.05, 0.09), _u(rng, 0.0025, 0.008)
    Rz = R * _u(rng, 0.5, 1.1)  # vertical semi-axis: flat dish to deep bowl
    a_rim = float(np.arcsin(_u(rng, -0.05, 0.5)))  # rim height over the centre, / Rz
    a_foot = -np.pi / 2 + _u(rng, 0.2, 0.6)  # foot radius R sin(0.2 .. 0.6)
    ell = [(R * np.cos(a), Rz * np.sin(a)) for a in np.linspace(a_foot, a_rim, 14)]
    inner = [((R - t) * np.cos(a), (Rz - t) * np.sin(a)) for a in np.linspace(a_rim, -np.pi / 2, 14)]
    z_foot = min(ell[0][1], inner[-1][1] - 0.003) - _u(rng, 0.002, 0.012)
    prof = [(0.0, z_foot), (ell[0][0], z_foot)] + ell + inner
    mesh = _revolve([(max(float(p[0]), 0.0), float(p[1])) for p in prof])
    mesh.apply_translation((0, 0, -z_foot))
    return mesh


def bottle_wide(rng: Rng) -> trimesh.Trimesh:
    """Bottle: straight, tapered or waisted body, conical or round shoulder, any neck, optional lip,
    round or oval section."""
    hb, rn, hn = _u(rng, 0.09, 0.2), _u(rng, 0.009, 0.016), _u(rng, 0.015, 0.06)
    s, r = _side(rng, 0.022, 0.04, 7)
    top = float(r[-1])
    hs = _u(rng, 0.4, 1.5) * (top - rn) + 0.005  # shoulder height
    if _pick(rng, ("cone", "round")) == "round":
        a = np.linspace(0.0, np.pi / 2, 8)[1:]
        shoulder = [(rn + (top - rn) * np.cos(x), hb + hs * np.sin(x)) for x in a]
    else:
        shoulder = [(rn, hb + hs)]
    prof = [(0.0, 0.0), (float(r[0]) - 0.003, 0.0), (float(r[0]), 0.003)]
    prof += [(float(b), float(z * hb)) for z, b in zip(s[1:], r[1:])] + shoulder
    z2 = hb + hs + hn
    if rng.random() < 0.6:  # lip
        lip = _u(rng, 0.0015, 0.003)
        prof += [(rn, z2 - 0.007), (rn + lip, z2 - 0.005), (rn + lip, z2)]
    else:
        prof += [(rn, z2)]
    mesh = _revolve(prof + [(0.0, z2)])
    mesh.apply_scale((1.0, _u(rng, 0.65, 1.0) if rng.random() < 0.3 else 1.0, 1.0))
    return mesh


def shampoo_wide(rng: Rng) -> trimesh.Trimesh:
    """Shampoo: oval body of any flatness and taper, small to large shoulder round, flip or disc cap."""
    h, squash = _u(rng, 0.1, 0.2), _u(rng, 0.35, 0.8)
    s, r = _side(rng, 0.025, 0.045, 7)
    top = float(r[-1])
    rs = _u(rng, 0.2, 0.8) * top  # shoulder round radius
    shoulder = _arc(rs, h - rs, 0.0, np.pi / 2, 8)
    prof = [(0.0, 0.0), (float(r[0]) - 0.005, 0.0), (float(r[0]), 0.005)]
    prof += [(float(b), float(z * (h - rs))) for z, b in zip(s[1:], r[1:])]
    prof += [(top - rs + p[0], p[1]) for p in shoulder[1:]] + [(0.0, h)]
    body = _revolve(prof)
    body.apply_scale((1.0, squash, 1.0))
    if rng.random() < 0.5:  # round flip-top cap
        rc, hc = min(_u(rng, 0.01, 0.018), top - rs + 0.004), _u(rng, 0.015, 0.035)
        cap = cylinder(rc, hc, sections=_SECTIONS)
    else:  # wide oval disc cap following the body's section
        rc, hc = (top - rs) * _u(rng, 0.7, 1.0) + 0.004, _u(rng, 0.01, 0.025)
        cap = cylinder(rc, hc, sections=_SECTIONS)
        cap.apply_scale((1.0, squash, 1.0))
    return _union(body, _at(cap, (0.0, 0.0, h + hc / 2 - 0.002)))


def cap_wide(rng: Rng) -> trimesh.Trimesh:
    """Cap: low to high crown, any wall, short to long and narrow to wide brim, optional button."""
    R, t, tb = _u(rng, 0.05, 0.08), _u(rng, 0.0025, 0.005), _u(rng, 0.003, 0.006)
    dome = _revolve(_arc(R - t, 0.0, np.pi / 2, 0.0) + _arc(R, 0.0, 0.0, np.pi / 2))
    kz = _u(rng, 0.7, 1.1)  # crown height / radius
    dome.apply_scale((1.0, 1.0, kz))
    lb = _u(rng, 0.03, 0.08)
    brim = cylinder(R + lb, tb, sections=_SECTIONS)
    brim.apply_scale((1.0, _u(rng, 0.7, 1.0), 1.0))
    _at(brim, (0.0, 0.0, tb / 2))
    front = _at(box((2 * (R + lb), 2 * (R + lb), 4 * tb)), (R + lb, 0.0, 0.0))
    inside = cylinder(R - t, 4 * tb, sections=_SECTIONS)
    parts = [dome, _diff(_inter(brim, front), inside)]
    if rng.random() < 0.5:
        rbtn = _u(rng, 0.005, 0.009)
        parts.append(_at(icosphere(subdivisions=2, radius=rbtn), (0.0, 0.0, R * kz - 0.3 * rbtn)))
    return _union(*parts)


def book_wide(rng: Rng) -> trimesh.Trimesh:
    """Book: pocket to folio size, thin to thick, hardcover (round or flat spine) or paperback."""
    w, hgt, d = _u(rng, 0.09, 0.22), _u(rng, 0.13, 0.3), _u(rng, 0.006, 0.06)
    kind = _pick(rng, ("round", "flat", "paperback"))
    if kind == "paperback":
        return _at(box((w, hgt, d)), (w / 2, 0.0, d / 2))
    c, o = _u(rng, 0.0015, 0.004), _u(rng, 0.001, 0.004)  # cover thickness, overhang
    c = min(c, d / 4)
    pages = _at(box((w - o - c, hgt - 2 * o, d - 2 * c)), ((w - o + c) / 2, 0.0, d / 2))
    covers = [_at(box((w, hgt, c)), (w / 2, 0.0, z)) for z in (c / 2, d - c / 2)]
    back = _at(box((c, hgt, d)), (c / 2, 0.0, d / 2))
    if kind == "flat":
        return _union(pages, *covers, back)
    spine = _at(cylinder(d / 2, hgt, sections=24), (c, 0.0, d / 2), _rot((1, 0, 0), np.pi / 2))
    spine = _inter(spine, _at(box((d, hgt, d)), (c - d / 2, 0.0, d / 2)))
    return _union(pages, *covers, spine, back)


def cellphone_wide(rng: Rng) -> trimesh.Trimesh:
    """Phone: compact to phablet, thin to rugged, sharp to round corners, any camera bump or none."""
    w, hgt, d = _u(rng, 0.055, 0.09), _u(rng, 0.11, 0.18), _u(rng, 0.006, 0.014)
    rc = _u(rng, 0.003, min(0.016, w / 2 - 0.005))
    body = _rounded_slab(w, hgt, d, rc)
    if rng.random() < 0.2:
        return body
    bw, bh = _u(rng, 0.012, 0.04), _u(rng, 0.012, 0.04)
    bump = _rounded_slab(bw, bh, _u(rng, 0.0005, 0.003), min(bw, bh) * _u(rng, 0.1, 0.45))
    x = _pick(rng, ("left", "centre"))
    bx = 0.0 if x == "centre" else -w / 2 + bw / 2 + _u(rng, 0.004, 0.01) + 0.3 * rc
    bump.apply_translation((bx, hgt / 2 - bh / 2 - _u(rng, 0.004, 0.012) - 0.3 * rc, d - 0.0002))
    return _union(body, bump)


def hammer_wide(rng: Rng) -> trimesh.Trimesh:
    """Hammer: any handle length, thickness, taper and (oval) section; claw or ball-peen head."""
    lh, lhead, s = _u(rng, 0.18, 0.36), _u(rng, 0.07, 0.15), _u(rng, 0.014, 0.03)
    r1 = _u(rng, 0.35, 0.5) * s  # at the head, narrower than it
    handle = _revolve([(0.0, 0.0), (r1 * _u(rng, 0.9, 1.4), 0.0), (r1, lh), (0.0, lh)])
    handle.apply_scale((1.0, _u(rng, 0.6, 1.0), 1.0))
    zc = lh + s / 2 - 0.004
    head = _at(box((lhead * 0.55, s, s)), (0.0, 0.0, zc))
    face = cylinder(s * _u(rng, 0.5, 0.75), lhead * 0.2, sections=24)
    _at(face, (lhead * 0.35, 0.0, zc), _rot((0, 1, 0), np.pi / 2))
    x0 = -lhead * 0.275
    if _pick(rng, ("claw", "peen")) == "peen":
        peen = _at(icosphere(subdivisions=2, radius=s * _u(rng, 0.5, 0.7)), (x0 - 0.2 * s, 0.0, zc))
        return _union(handle, head, face, peen)
    drop = _u(rng, 0.0, 0.6) * s  # curved claws bend down towards the handle
    claw = trimesh.convex.convex_hull(
        np.array([[x0, sy * s / 2, lh - 0.004 + z] for sy in (-1, 1) for z in (0, s)]
                 + [[x0 - lhead * _u(rng, 0.3, 0.55), sy * s / 4, lh - 0.004 + s * 0.2 - drop]
                    for sy in (-1, 1)])
    )  # fmt: skip
    return _union(handle, head, face, claw)


def scissors_wide(rng: Rng) -> trimesh.Trimesh:
    """Scissors: short to long, closed to open, pointed or blunt blades, equal or unequal loops."""
    lb, t = _u(rng, 0.05, 0.14), _u(rng, 0.002, 0.005)
    wb, ang, tip = _u(rng, 0.006, 0.016), _u(rng, 0.02, 0.5), _u(rng, 0.0005, 0.004)
    shank, rw = _u(rng, 0.02, 0.04), _u(rng, 0.0025, 0.0045)
    loops = (_u(rng, 0.01, 0.02), _u(rng, 0.01, 0.022))
    parts = []
    for side, rr in zip((-1, 1), loops):
        blade = trimesh.convex.convex_hull(
            np.array([[x, sy * hw, z] for x, hw in ((0, wb / 2), (lb, tip / 2), (-shank, wb / 3))
                      for sy in (-1, 1) for z in (0, t)])
        )  # fmt: skip
        ring = torus(rr, rw, major_sections=28, minor_sections=10)
        ring.apply_scale((_u(rng, 1.0, 1.6), 1.0, t / (2 * rw)))
        ring.apply_translation((-shank - ring.extents[0] / 2 + 2 * rw, 0.0, t / 2))
        arm = _union(blade, ring)
        R = _rot((0, 0, 1), side * ang / 2)
        arm.apply_transform(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
        arm.apply_translation((0.0, 0.0, t if side > 0 else 0.0))
        parts.append(arm)
    pivot = _at(cylinder(_u(rng, 0.003, 0.005), 2 * t, sections=16), (0.0, 0.0, t))
    return _union(*parts, pivot)


WIDE_FAMILIES: dict[str, Callable[[Rng], trimesh.Trimesh]] = {
    "Book": book_wide, "Bottle": bottle_wide, "Bowl": bowl_wide, "Cap": cap_wide,
    "CellPhone": cellphone_wide, "Cup": cup_wide, "Hammer": hammer_wide, "Mug": mug_wide,
    "Scissors": scissors_wide, "Shampoo": shampoo_wide,
}  # fmt: skip
