"""Test helpers: independent NumPy references for 3D solids (not used by the package).

A solid is a list of pieces (its union); each piece has a random sampler of its surface and an
analytic membership test. The union's boundary is sampled by keeping the piece-surface points that
are not strictly inside another piece. Distances to the surface are then measured against a dense
random cloud with a k-d tree: the cloud distance never underestimates the true distance to the
surface, and overestimates it by at most the cloud's covering radius.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree


@dataclasses.dataclass
class Piece:
    sample: Callable[[np.random.Generator, int], np.ndarray]   # (rng, n) -> [n', 3] surface points
    inside: Callable[[np.ndarray], np.ndarray]                 # [N, 3] -> [N] bool (closed set)
    area: float                                                # surface area (m²), to share samples


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def basis(u):
    u = unit(u)
    a = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = unit(a - a @ u * u)
    return e1, np.cross(u, e1), u


def local(p, c, u):
    """Axial coordinate and radial distance about the axis through ``c`` along ``u``."""
    d = np.asarray(p, np.float64) - c
    t = d @ u
    return t, np.linalg.norm(d - t[:, None] * u, axis=1)


def sphere(c, r) -> Piece:
    c = np.asarray(c, np.float64)

    def sample(rng, n):
        v = rng.normal(size=(n, 3))
        return c + r * v / np.linalg.norm(v, axis=1, keepdims=True)
    return Piece(sample, lambda p: np.linalg.norm(p - c, axis=1) <= r, 4 * np.pi * r * r)


def box(c, h, rot=np.eye(3)) -> Piece:
    c, h, rot = np.asarray(c, np.float64), np.asarray(h, np.float64), np.asarray(rot, np.float64)
    areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]]) * 8

    def sample(rng, n):
        axis = rng.choice(3, size=n, p=areas / areas.sum())
        q = rng.uniform(-1, 1, size=(n, 3)) * h
        q[np.arange(n), axis] = rng.choice([-1.0, 1.0], size=n) * h[axis]
        return c + q @ rot.T

    def inside(p):
        q = (p - c) @ rot
        return np.all(np.abs(q) <= h, axis=1)
    return Piece(sample, inside, float(areas.sum()))


def annulus(c, u, r0, r1) -> Piece:
    """Flat annulus (a disc if ``r0 = 0``) in the plane through ``c`` normal to ``u``; inside = never."""
    c = np.asarray(c, np.float64)
    e1, e2, _ = basis(u)

    def sample(rng, n):
        rho = np.sqrt(rng.uniform(r0 * r0, r1 * r1, n))
        phi = rng.uniform(0, 2 * np.pi, n)
        return c + rho[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    return Piece(sample, lambda p: np.zeros(len(p), bool), np.pi * (r1 * r1 - r0 * r0))


def tube_side(a, b, r) -> Piece:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    e1, e2, u = basis(b - a)
    length = np.linalg.norm(b - a)

    def sample(rng, n):
        t = rng.uniform(0, length, n)
        phi = rng.uniform(0, 2 * np.pi, n)
        return a + t[:, None] * u + r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    return Piece(sample, lambda p: np.zeros(len(p), bool), 2 * np.pi * r * length)


def cylinder(a, b, r) -> list[Piece]:
    """Solid cylinder with flat caps through ``a`` and ``b``: its three surface pieces, each with the
    cylinder's membership test."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    u = unit(b - a)
    length = np.linalg.norm(b - a)
    mid = 0.5 * (a + b)

    def inside(p):
        t, rho = local(p, mid, u)
        return (np.abs(t) <= length / 2) & (rho <= r)
    return [dataclasses.replace(q, inside=inside) for q in
            (tube_side(a, b, r), annulus(a, u, 0, r), annulus(b, u, 0, r))]


def tube(a, b, r_in, r_out) -> list[Piece]:
    """Hollow cylinder (open tube) between ``a`` and ``b``."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    u = unit(b - a)
    length = np.linalg.norm(b - a)
    mid = 0.5 * (a + b)

    def inside(p):
        t, rho = local(p, mid, u)
        return (np.abs(t) <= length / 2) & (rho <= r_out) & (rho >= r_in)
    return [dataclasses.replace(q, inside=inside) for q in
            (tube_side(a, b, r_out), tube_side(a, b, r_in), annulus(a, u, r_in, r_out),
             annulus(b, u, r_in, r_out))]


def capsule(a, b, r) -> list[Piece]:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)

    def inside(p):
        e = b - a
        t = np.clip((p - a) @ e / max(e @ e, 1e-300), 0, 1)
        return np.linalg.norm(p - a - t[:, None] * e, axis=1) <= r
    u = unit(b - a)

    def cap(c, sign):
        full = sphere(c, r)

        def sample(rng, n):
            p = full.sample(rng, 2 * n)
            return p[sign * ((p - c) @ u) >= 0]
        return Piece(sample, inside, full.area / 2)
    return [dataclasses.replace(tube_side(a, b, r), inside=inside), cap(a, -1.0), cap(b, 1.0)]


def torus(c, u, R, r) -> Piece:
    c = np.asarray(c, np.float64)
    e1, e2, u = basis(u)

    def sample(rng, n):
        phi = rng.uniform(0, 2 * np.pi, n)
        psi = rng.uniform(0, 2 * np.pi, n)
        rho = R + r * np.cos(psi)
        return c + rho[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2) + \
            (r * np.sin(psi))[:, None] * u

    def inside(p):
        t, rho = local(p, c, u)
        return (rho - R) ** 2 + t * t <= r * r
    return Piece(sample, inside, 4 * np.pi * np.pi * R * r)


def ellipsoid(radii) -> Piece:
    radii = np.asarray(radii, np.float64)

    def sample(rng, n):
        v = rng.normal(size=(n, 3))
        return radii * v / np.linalg.norm(v, axis=1, keepdims=True)
    a, b, c = radii
    area = 4 * np.pi * ((a ** 1.6 * b ** 1.6 + a ** 1.6 * c ** 1.6 + b ** 1.6 * c ** 1.6) / 3) ** (1 / 1.6)
    return Piece(sample, lambda p: np.sum((p / radii) ** 2, axis=1) <= 1.0, area)


def flatten(*items) -> list[Piece]:
    out = []
    for it in items:
        out += it if isinstance(it, list) else [it]
    return out


def union_surface(pieces: list[Piece], n: int, rng: np.random.Generator, tol: float = 1e-9) -> np.ndarray:
    """About ``n`` random points on the boundary of the union of the pieces' solids (shared in
    proportion to area): a piece's surface point is dropped when it lies in the union's interior
    (all six axis moves by ``tol`` stay inside the union), so faces shared by two solids drop out
    and coplanar outer faces stay."""
    total = sum(q.area for q in pieces)
    solids = list({id(q.inside): q.inside for q in pieces}.values())
    out = []
    for q in pieces:
        pts = q.sample(rng, max(16, int(n * q.area / total)))
        others = np.zeros(len(pts), bool)
        for f in solids:
            if f is not q.inside:
                others |= f(pts)
        idx = np.nonzero(others)[0]
        for d in np.concatenate([np.eye(3), -np.eye(3)]) * tol:
            if len(idx):
                moved = pts[idx] + d
                inside = np.zeros(len(idx), bool)
                for f in solids:
                    inside |= f(moved)
                idx = idx[inside]
        keep = np.ones(len(pts), bool)
        keep[idx] = False
        out.append(pts[keep])
    return np.concatenate(out)


def compare_sdf(values, pieces, pts, rng, cloud_n=400_000, cover=2.5e-4, exact_outside=True,
                exact_inside=True, factor=None, f32=2e-6):
    """``values`` (an SDF at ``pts``) has the sign of the reference membership, never overstates the
    distance to the union's surface, and where it is meant to be exact, equals it to the cloud's
    covering radius ``cover`` (with ``factor``: is at least ``factor`` times the distance everywhere)."""
    cloud = union_surface(pieces, cloud_n, rng)
    d = cloud_distance(cloud, pts)
    inside = union_inside(pieces, pts)
    v = np.asarray(values, np.float64)
    bad = ~(((v <= f32) | ~inside) & ((v >= -f32) | inside))
    assert not bad.any(), (f"wrong sign at {int(bad.sum())} of {len(v)} points, e.g. {pts[bad][:3].tolist()}: "
                           f"value {v[bad][:3].tolist()}, inside {inside[bad][:3].tolist()}, cloud distance {d[bad][:3].tolist()}")
    assert np.all(np.abs(v) <= d + f32), f"overstates by {np.max(np.abs(v) - d):.2e} m"
    if factor is not None:
        assert np.all(np.abs(v) >= factor * (d - cover)), "understates beyond the stated factor"
        return
    want = (~inside & exact_outside) | (inside & exact_inside)
    assert want.sum() > 20
    err = np.max(d[want] - np.abs(v[want]))
    assert err <= cover, f"understates by {err:.2e} m"


def queries(pieces, rng, n=300, margin=0.02):
    """Random points in the union's bounding box grown by ``margin``."""
    cloud = union_surface(pieces, 20_000, rng)
    lo, hi = cloud.min(0) - margin, cloud.max(0) + margin
    return rng.uniform(lo, hi, size=(n, 3))


def union_inside(pieces: list[Piece], pts: np.ndarray) -> np.ndarray:
    res = np.zeros(len(pts), bool)
    for q in pieces:
        res |= q.inside(pts)
    return res


def cloud_distance(cloud: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return cKDTree(cloud).query(pts)[0]


def projection_check(f, pieces, pts, delta=2e-5, sides=(True, True)):
    """Exactness of ``f`` (``[N, 3]`` float32 → ``[N]``) to ``delta``, finer than any cloud: for an
    exact SDF the point ``q = p − f(p) ∇f(p)`` is on the surface, so the reference membership flips
    across ``q`` along ``∇f`` and the distance from ``p`` to the surface is at most ``|f(p)| + delta``.
    ``sides``: check points (outside, inside)."""
    import jax
    import jax.numpy as jnp
    x = jnp.asarray(pts, jnp.float32)
    v = np.asarray(jax.jit(f)(x), np.float64)
    g = np.asarray(jax.jit(jax.vmap(jax.grad(lambda p: f(p[None])[0])))(x), np.float64)
    q = pts - v[:, None] * g
    use = (np.abs(v) > 4 * delta) & np.where(v > 0, sides[0], sides[1])
    assert use.sum() > 20
    assert np.allclose(np.linalg.norm(g[use], axis=1), 1.0, atol=1e-4)
    ok = union_inside(pieces, q - delta * g) & ~union_inside(pieces, q + delta * g)
    assert ok[use].all(), f"{(~ok[use]).sum()} projections miss the surface"
