"""Boundary samples (host side, NumPy): point sets on a shape's boundary such that every boundary
point lies within ``spacing / 2`` of a sample (the sampling term of the certified cell bound)."""

from __future__ import annotations

import numpy as np


def polyline(vertices: np.ndarray, spacing: float, closed: bool = True) -> np.ndarray:
    """Samples on the edges of a polyline, vertices included, at most ``spacing`` apart along each edge."""
    v = np.asarray(vertices, np.float64)
    a = v
    b = np.roll(v, -1, axis=0) if closed else v[1:]
    a = a[: len(b)]
    out = []
    for p, q in zip(a, b):
        n = max(1, int(np.ceil(np.linalg.norm(q - p) / spacing)))
        t = np.arange(n)[:, None] / n
        out.append(p + t * (q - p))
    if not closed:
        out.append(v[-1:])
    return np.concatenate(out, 0)


def ellipse(a: float, b: float, spacing: float) -> np.ndarray:
    """Samples on the ellipse ``(a cos t, b sin t)``; the arc between neighbours is at most ``spacing``
    long because the curve's speed never exceeds ``max(a, b)``."""
    n = max(8, int(np.ceil(2 * np.pi * max(a, b) / spacing)))
    t = 2 * np.pi * np.arange(n) / n
    return np.stack([a * np.cos(t), b * np.sin(t)], 1)


def pad_to_multiple(points: np.ndarray, multiple: int = 64) -> np.ndarray:
    """Repeat the first sample so the count is a multiple of ``multiple`` (few jit shapes)."""
    n = len(points)
    m = -(-n // multiple) * multiple
    return np.concatenate([points, np.repeat(points[:1], m - n, 0)], 0)
