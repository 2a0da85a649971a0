"""Procedural household objects built from convex pieces, part by part.

Every object is a dict ``part name -> list of convex pieces``; each piece is the
convex hull of a point set, so it is a valid Drake ``Convex`` collision shape and
a compliant-hydroelastic one. The object frame O has z up, z = 0 the plane the
object rests on, and the origin near the middle of its footprint. Lengths are
metres at scale 1 (the catalog scales instances within each class's size range).

This module is used only to (re)generate the catalog's assets
(``python -m handover_drake.models.generate``); the simulator reads the files.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import trimesh

Piece = trimesh.Trimesh
Parts = dict[str, list[Piece]]


# ---------------------------------------------------------------- point sets


def _hull(points: np.ndarray) -> Piece:
    """Convex hull of a point set as a watertight mesh."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def _ring(radius: float, z: float, n: int, center=(0.0, 0.0), phase: float = 0.0,
          a0: float = 0.0, a1: float = 2 * np.pi, closed: bool = True) -> np.ndarray:
    """Points on a horizontal circle (or arc from a0 to a1) at height z."""
    count = n if closed else n + 1
    angles = a0 + phase + (a1 - a0) * np.arange(count) / n
    return np.column_stack([center[0] + radius * np.cos(angles),
                            center[1] + radius * np.sin(angles),
                            np.full(count, z)])


def cylinder(radius: float, z0: float, z1: float, n: int = 24, center=(0.0, 0.0)) -> Piece:
    """Upright cylinder (n-gon prism) from z0 to z1."""
    return _hull(np.vstack([_ring(radius, z0, n, center), _ring(radius, z1, n, center)]))


def frustum(r0: float, r1: float, z0: float, z1: float, n: int = 24, center=(0.0, 0.0)) -> Piece:
    """Upright truncated cone, radius r0 at z0 and r1 at z1."""
    return _hull(np.vstack([_ring(r0, z0, n, center), _ring(r1, z1, n, center)]))


def box(center, size) -> Piece:
    """Axis-aligned box."""
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return _hull(c + corners * h)


def lying_prism(radius: float, x0: float, x1: float, n: int = 8, y: float = 0.0,
                z_bottom: float = 0.0) -> Piece:
    """An n-gon prism along x resting on one flat face at z_bottom."""
    angles = np.pi / n + 2 * np.pi * np.arange(n) / n - np.pi / 2
    apothem = radius * np.cos(np.pi / n)
    yz = np.column_stack([y + radius * np.cos(angles), z_bottom + apothem + radius * np.sin(angles)])
    return _hull(np.vstack([np.column_stack([np.full(n, x0), yz]),
                            np.column_stack([np.full(n, x1), yz])]))


def blob(center, radii, z_cut: float | None = None, n: int = 14) -> Piece:
    """Ellipsoid, optionally flattened below z_cut (a stable base)."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n, endpoint=False), np.linspace(0, np.pi, n // 2 + 1))
    unit = np.column_stack([(np.cos(u) * np.sin(v)).ravel(), (np.sin(u) * np.sin(v)).ravel(),
                            np.cos(v).ravel()])
    points = np.asarray(center, float) + unit * np.asarray(radii, float)
    if z_cut is not None:
        points[:, 2] = np.maximum(points[:, 2], z_cut)
    return _hull(points)


def wall(profile: list[tuple[float, float]], thickness: float, sectors: int = 12,
         center=(0.0, 0.0), a0: float = 0.0, a1: float = 2 * np.pi) -> list[Piece]:
    """A thin revolved wall split into convex angular sectors.

    ``profile`` lists (outer radius, z) from bottom to top.
    """
    pieces = []
    step = (a1 - a0) / sectors
    for k in range(sectors):
        lo, hi = a0 + k * step, a0 + (k + 1) * step
        points = []
        for radius, z in profile:
            for r in (radius, radius - thickness):
                points.append(_ring(r, z, 2, center, a0=lo, a1=hi, closed=False))
        pieces.append(_hull(np.vstack(points)))
    return pieces


def tube_path(path: np.ndarray, radius: float, n: int = 10, flat_bottom: float | None = None) -> list[Piece]:
    """Convex segments of a round tube swept along a polyline (one hull per segment)."""
    pieces = []
    for p, q in zip(path[:-1], path[1:]):
        axis = (q - p) / np.linalg.norm(q - p)
        helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.cross(axis, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        angles = 2 * np.pi * np.arange(n) / n
        circle = np.outer(np.cos(angles), e1) + np.outer(np.sin(angles), e2)
        points = np.vstack([p + radius * circle, q + radius * circle])
        if flat_bottom is not None:
            points[:, 2] = np.maximum(points[:, 2], flat_bottom)
        pieces.append(_hull(points))
    return pieces


def _arc(radius: float, a0: float, a1: float, n: int, center, plane: str = "xz") -> np.ndarray:
    t = np.linspace(a0, a1, n + 1)
    c = np.asarray(center, float)
    if plane == "xz":
        return np.column_stack([c[0] + radius * np.cos(t), np.full_like(t, c[1]), c[2] + radius * np.sin(t)])
    return np.column_stack([c[0] + radius * np.cos(t), c[1] + radius * np.sin(t), np.full_like(t, c[2])])


# ---------------------------------------------------------------- the classes


def bowl() -> Parts:
    profile_body = [(0.045, 0.0), (0.062, 0.012), (0.074, 0.028), (0.079, 0.043)]
    profile_rim = [(0.079, 0.043), (0.080, 0.055)]
    return {"body": [cylinder(0.045, 0.0, 0.004, 24)] + wall(profile_body, 0.004, 12),
            "rim": wall(profile_rim, 0.004, 12)}


def cup() -> Parts:
    return {"body": [cylinder(0.028, 0.0, 0.004, 20)] + wall([(0.028, 0.0), (0.037, 0.08)], 0.003, 10),
            "rim": wall([(0.037, 0.08), (0.038, 0.092)], 0.003, 10)}


def mug() -> Parts:
    handle_path = _arc(0.03, -np.pi / 2, np.pi / 2, 6, (0.04, 0.0, 0.048))
    return {"body": [cylinder(0.04, 0.0, 0.005, 24)] + wall([(0.04, 0.0), (0.04, 0.08)], 0.005, 12),
            "rim": wall([(0.04, 0.08), (0.04, 0.092)], 0.005, 12),
            "handle": tube_path(handle_path, 0.007, 8)}


def flashlight() -> Parts:
    return {"body": [lying_prism(0.016, -0.08, 0.04, 8)],
            "head": [lying_prism(0.023, 0.04, 0.08, 10)]}


def banana() -> Parts:
    t = np.linspace(-0.9, 0.9, 9)
    path = np.column_stack([0.09 * np.sin(t), 0.09 * (np.cos(t) - np.cos(0.9)) - 0.03, np.full_like(t, 0.016)])
    body = tube_path(path[1:-1], 0.017, 10, flat_bottom=0.003)
    tip = tube_path(np.vstack([path[-2], path[-1], path[-1] + [0.012, -0.01, 0.004]]), 0.007, 8,
                    flat_bottom=0.009)
    return {"body": body + tube_path(path[:2], 0.012, 10, flat_bottom=0.004), "tip": tip}


def power_drill() -> Parts:
    return {"handle": [box((0.0, 0.0, 0.016), (0.085, 0.065, 0.032)),
                       box((0.0, 0.0, 0.092), (0.038, 0.045, 0.12))],
            "trigger": [box((0.026, 0.0, 0.128), (0.016, 0.014, 0.026))],
            "body": [_hull(np.vstack([_ring(0.032, 0.0, 16)[:, [2, 0, 1]] + [-0.06, 0.0, 0.182],
                                      _ring(0.028, 0.0, 16)[:, [2, 0, 1]] + [0.07, 0.0, 0.182]])),
                     _hull(np.vstack([_ring(0.013, 0.0, 12)[:, [2, 0, 1]] + [0.07, 0.0, 0.182],
                                      _ring(0.009, 0.0, 12)[:, [2, 0, 1]] + [0.11, 0.0, 0.182]]))]}


def can(radius: float, height: float, lid_m: float, recess_m: float, rim_m: float = 0.005) -> Parts:
    """A food can: the body, and its end (the lid) with the panel recessed `recess_m` inside a raised rim
    `rim_m` across. A real can's end is seamed onto the body: the double seam and the countersink's wall
    stand 4-7 mm above the panel and about 5 mm across (YCB's master chef and tuna cans both have it). A
    parallel gripper too narrow for the can pinches that rim from above, one finger in the recess."""
    return {"body": [cylinder(radius, 0.0, height - lid_m, 28)],
            "lid": [cylinder(radius - rim_m, height - lid_m, height - recess_m, 28)]
            + wall([(radius, height - lid_m), (radius, height)], rim_m, 14)}


def chef_can() -> Parts:
    return can(0.051, 0.14, 0.012, 0.006)


def fish_can() -> Parts:
    return can(0.043, 0.033, 0.006, 0.004)


def screwdriver() -> Parts:
    return {"handle": [lying_prism(0.015, -0.09, 0.01, 8)],
            "shaft": [lying_prism(0.0035, 0.01, 0.1, 8, z_bottom=0.0115)]}


def scissors() -> Parts:
    blade_a = _hull([[-0.03, -0.012, 0.0], [-0.03, 0.012, 0.0], [0.1, 0.0, 0.0], [0.1, 0.004, 0.0],
                     [-0.03, -0.012, 0.004], [-0.03, 0.012, 0.004], [0.1, 0.0, 0.004], [0.1, 0.004, 0.004]])
    blade_b = _hull([[-0.03, -0.012, 0.004], [-0.03, 0.012, 0.004], [0.1, 0.0, 0.004], [0.1, -0.004, 0.004],
                     [-0.03, -0.012, 0.008], [-0.03, 0.012, 0.008], [0.1, 0.0, 0.008], [0.1, -0.004, 0.008]])
    handles = []
    for y in (0.022, -0.022):
        loop = _arc(0.016, 0.0, 2 * np.pi, 6, (-0.036, y * 0.9, 0.005), plane="xy")
        handles += tube_path(loop, 0.0045, 8, flat_bottom=0.0)
    return {"blades": [blade_a, blade_b], "handles": handles}


def pear() -> Parts:
    return {"body": [blob((0.0, 0.0, 0.032), (0.033, 0.033, 0.034), z_cut=0.004),
                     blob((0.0, 0.0, 0.07), (0.021, 0.021, 0.026))],
            "stem": [cylinder(0.003, 0.094, 0.112, 8)]}


def strawberry() -> Parts:
    body = _hull(np.vstack([_ring(0.006, 0.0, 10), _ring(0.016, 0.012, 12), _ring(0.021, 0.028, 14),
                            _ring(0.018, 0.038, 14)]))
    return {"body": [body], "leaves": [cylinder(0.014, 0.038, 0.043, 10)]}


def _clamp(length: float) -> Parts:
    s = length / 0.1
    # Two handles splayed from a spring pivot, two jaws closed in front of it.
    handle_a = _hull([[-0.05 * s, 0.012 * s, 0.0], [-0.05 * s, 0.024 * s, 0.0], [0.0, 0.0, 0.0], [0.0, 0.01 * s, 0.0],
                      [-0.05 * s, 0.012 * s, 0.014 * s], [-0.05 * s, 0.024 * s, 0.014 * s], [0.0, 0.0, 0.014 * s],
                      [0.0, 0.01 * s, 0.014 * s]])
    handle_b = _hull([[-0.05 * s, -0.012 * s, 0.0], [-0.05 * s, -0.024 * s, 0.0], [0.0, 0.0, 0.0], [0.0, -0.01 * s, 0.0],
                      [-0.05 * s, -0.012 * s, 0.014 * s], [-0.05 * s, -0.024 * s, 0.014 * s], [0.0, 0.0, 0.014 * s],
                      [0.0, -0.01 * s, 0.014 * s]])
    pivot = cylinder(0.011 * s, 0.0, 0.018 * s, 16)
    jaws = box((0.028 * s, 0.0, 0.008 * s), (0.05 * s, 0.014 * s, 0.016 * s))
    return {"handles": [handle_a, handle_b, pivot], "jaws": [jaws]}


def small_clamp() -> Parts:
    return _clamp(0.09)


def medium_clamp() -> Parts:
    return _clamp(0.12)


def large_clamp() -> Parts:
    return _clamp(0.16)


def mustard_bottle() -> Parts:
    def stadium(z: float, half_x: float, radius: float) -> np.ndarray:
        return np.vstack([_ring(radius, z, 12, (-half_x, 0.0)), _ring(radius, z, 12, (half_x, 0.0))])
    body = _hull(np.vstack([stadium(0.0, 0.022, 0.03), stadium(0.14, 0.022, 0.03), stadium(0.165, 0.01, 0.018)]))
    return {"body": [body], "cap": [frustum(0.014, 0.01, 0.165, 0.19, 12, center=(0.012, 0.0))]}


def hammer() -> Parts:
    return {"handle": [box((-0.02, 0.0, 0.0125), (0.2, 0.026, 0.025))],
            "head": [box((0.095, 0.0, 0.015), (0.03, 0.11, 0.03))]}


def knife() -> Parts:
    blade = _hull([[0.0, -0.011, 0.0], [0.0, 0.011, 0.0], [0.1, -0.011, 0.0], [0.12, 0.004, 0.0],
                   [0.0, -0.011, 0.003], [0.0, 0.011, 0.003], [0.1, -0.011, 0.003], [0.12, 0.004, 0.003]])
    return {"handle": [box((-0.05, 0.0, 0.0085), (0.1, 0.022, 0.017))], "blade": [blade]}


def frying_pan() -> Parts:
    profile = [(0.08, 0.0), (0.09, 0.01), (0.096, 0.04)]
    handle = _hull(np.vstack([box((0.145, 0.0, 0.045), (0.11, 0.022, 0.014)).vertices,
                              box((0.094, 0.0, 0.036), (0.01, 0.028, 0.012)).vertices]))
    return {"pan": [cylinder(0.08, 0.0, 0.005, 28)] + wall(profile, 0.004, 14), "handle": [handle]}


def apple() -> Parts:
    return {"body": [blob((0.0, 0.0, 0.036), (0.038, 0.038, 0.034), z_cut=0.006)],
            "stem": [cylinder(0.0025, 0.068, 0.085, 8)]}


def orange() -> Parts:
    return {"body": [blob((0.0, 0.0, 0.036), (0.037, 0.037, 0.036), z_cut=0.005)],
            "stem": [cylinder(0.006, 0.070, 0.074, 8)]}


def lemon() -> Parts:
    return {"body": [blob((0.0, 0.0, 0.026), (0.04, 0.027, 0.027), z_cut=0.004)],
            "tip": [blob((0.043, 0.0, 0.026), (0.008, 0.008, 0.008))]}


def spray_bottle() -> Parts:
    def stadium(z: float, half_x: float, radius: float) -> np.ndarray:
        return np.vstack([_ring(radius, z, 12, (-half_x, 0.0)), _ring(radius, z, 12, (half_x, 0.0))])
    bottle = [_hull(np.vstack([stadium(0.0, 0.02, 0.032), stadium(0.15, 0.02, 0.032),
                               stadium(0.175, 0.0, 0.016)])),
              cylinder(0.014, 0.175, 0.195, 16)]
    head = [box((0.012, 0.0, 0.215), (0.07, 0.03, 0.04))]
    trigger = [box((0.04, 0.0, 0.18), (0.012, 0.016, 0.035))]
    return {"bottle": bottle, "head": head, "trigger": trigger}


def toy_plane() -> Parts:
    return {"body": [lying_prism(0.015, -0.09, 0.08, 10)],
            "wings": [box((0.005, 0.0, 0.012), (0.045, 0.2, 0.006))],
            "tail": [box((-0.08, 0.0, 0.04), (0.03, 0.006, 0.04)), box((-0.082, 0.0, 0.01), (0.025, 0.07, 0.005))]}


def spatula() -> Parts:
    return {"handle": [box((-0.06, 0.0, 0.007), (0.14, 0.02, 0.014))],
            "blade": [box((0.05, 0.0, 0.002), (0.08, 0.06, 0.004))]}


SHAPES: dict[str, Callable[[], Parts]] = {
    "bowl": bowl,
    "cup": cup,
    "mug": mug,
    "flashlight": flashlight,
    "banana": banana,
    "power_drill": power_drill,
    "chef_can": chef_can,
    "fish_can": fish_can,
    "screwdriver": screwdriver,
    "scissors": scissors,
    "pear": pear,
    "strawberry": strawberry,
    "small_clamp": small_clamp,
    "medium_clamp": medium_clamp,
    "large_clamp": large_clamp,
    "mustard_bottle": mustard_bottle,
    "hammer": hammer,
    "knife": knife,
    "frying_pan": frying_pan,
    "apple": apple,
    "orange": orange,
    "lemon": lemon,
    "spray_bottle": spray_bottle,
    "toy_plane": toy_plane,
    "spatula": spatula,
}
