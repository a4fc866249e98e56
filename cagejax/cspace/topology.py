"""Connectivity on grids: the bottleneck (max-min) fill, generic over the number of axes.

``bottleneck_fill(c, start)`` returns, for every cell, the best value over face-connected cell paths
from a seed of the smallest ``c`` along the path (a widest-path / minimax problem); ``start`` holds
``c`` on the seeds and ``-inf`` elsewhere (:func:`seeded`). Thresholding it gives flood fills:
``fill >= τ`` is the set reachable from the seeds through cells with ``c >= τ``. Any ``start`` between
the seeded array and the true fill (a *warm start*, e.g. ``0`` on cells known to be reachable through
positive cells) converges to the same fill, in fewer passes.
With the certified lower/upper clearances this yields the under-/over-approximated components; with
the nominal clearance, the escape clearance; :func:`widest_path` extracts a path that attains it.

It iterates directional sweeps (forward and backward along every axis, periodic axes wrapping) until
nothing changes — never a fixed number of passes, which would under-merge long corridors. Each sweep
is a loop over one axis of ``x = max(x, min(c, x_prev))`` (:func:`_axis_pass`). ``stop`` lets a caller end early as
soon as the answer it needs is known (``fill > stop_above`` somewhere in ``stop``).

The same code runs on boolean arrays (max = or, min = and, lowest = False): a plain flood fill of
the passable cells ``c``, with a quarter of the memory traffic, for callers that only threshold.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax


def _leading(a, axis: int):
    """``a`` with ``axis`` moved to the front and the other axes flattened: ``[n_axis, rest]``."""
    return jnp.moveaxis(a, axis, 0).reshape(a.shape[axis], -1)


def _transposed(axis: int, w) -> bool:
    """Whether the sweeps along ``axis`` run on the transposed layout of :func:`_leading`: measured
    fastest on XLA:CPU for axis 0 (a free reshape, 2.5-3.5x) and for float arrays along every axis
    (1.4-2x); boolean arrays transpose slowly and sweep their other axes in place."""
    return axis == 0 or w.dtype != jnp.bool_


def _axis_pass(w, c, c_lead, axis: int, periodic: bool):
    """A forward and a backward sweep of ``x = max(x, min(c, x_prev))`` along ``axis`` (a periodic
    axis starts from the value at its other end). ``c_lead``: ``_leading(c, axis)``, or None where
    :func:`_transposed` is false: then leading axes run an in-place ``fori_loop`` over slices, and the
    last (contiguous) axis a ``lax.scan`` over the transposed array."""
    if c_lead is not None:
        wt = _leading(w, axis)                  # [n, rest]: contiguous rows, swept in place
        wt = _sweep(_sweep(wt, c_lead, 0, False, periodic), c_lead, 0, True, periodic)
        return jnp.moveaxis(wt.reshape((w.shape[axis],) + tuple(np.delete(w.shape, axis))), 0, axis)
    for reverse in (False, True):
        w = _sweep(w, c, axis, reverse, periodic)
    return w


def _sweep(w, c, axis: int, reverse: bool, periodic: bool):
    """One directional sweep along ``axis`` on the array's own layout (see :func:`_axis_pass`)."""
    n = w.shape[axis]
    if axis < w.ndim - 1:
        def body(k, w):
            i = n - 1 - k if reverse else k
            j = i + 1 if reverse else i - 1
            j = j % n if periodic else j
            prev = lax.dynamic_index_in_dim(w, j, axis, keepdims=True)
            cur = lax.dynamic_index_in_dim(w, i, axis, keepdims=True)
            ci = lax.dynamic_index_in_dim(c, i, axis, keepdims=True)
            return lax.dynamic_update_index_in_dim(w, jnp.maximum(cur, jnp.minimum(ci, prev)), i, axis)
        return lax.fori_loop(0 if periodic else 1, n, body, w)
    wt = jnp.moveaxis(w, axis, 0)
    ct = jnp.moveaxis(c, axis, 0)
    if periodic:
        init = wt[0] if reverse else wt[-1]
    else:
        init = jnp.full(wt.shape[1:], _lowest(wt.dtype), wt.dtype)

    def step(carry, x):
        wi, ci = x
        new = jnp.maximum(wi, jnp.minimum(ci, carry))
        return new, new

    _, out = lax.scan(step, init, (wt, ct), reverse=reverse)
    return jnp.moveaxis(out, 0, axis)


def _lowest(dtype):
    return False if dtype == jnp.bool_ else -jnp.inf


def seeded(c, seed):
    """The start of a fill from the cells where ``seed`` is True."""
    return jnp.where(seed, c, _lowest(c.dtype))


@partial(jax.jit, static_argnames=("periodic",))
def bottleneck_fill(c, start, stop, stop_above, periodic: tuple[bool, ...]):
    """Converged max-min fill of ``c`` from ``start`` (see the module docstring).

    ``stop`` (bool mask) and ``stop_above`` (scalar): end as soon as some cell of ``stop`` has a value
    ``> stop_above`` (pass ``+inf`` to always converge). Returns ``(fill, passes, converged)``; cells not
    reached hold ``-inf``.
    """
    w0 = start
    c_lead = [_leading(c, a) if _transposed(a, c) else None for a in range(c.ndim)]   # loop-invariant

    def one_pass(w):
        for axis, per in enumerate(periodic):
            w = _axis_pass(w, c, c_lead[axis], axis, per)
        return w

    def done(w):
        return jnp.any(stop & (w > stop_above))

    def cond(state):
        w, prev_changed, _ = state
        return prev_changed & ~done(w)

    def body(state):
        w, _, n = state
        w2 = one_pass(w)
        return w2, jnp.any(w2 != w), n + 1

    w, changed, passes = lax.while_loop(cond, body, (w0, jnp.bool_(True), jnp.int32(0)))
    return w, passes, ~changed


def _neighbours(flat, shape, periodic):
    """Flat indices of the face neighbours of the cells ``flat`` (numpy; periodic axes wrap, cells
    beyond the edge of another axis are left out)."""
    coords = np.unravel_index(flat, shape)
    out = []
    for axis, per in enumerate(periodic):
        for step in (-1, 1):
            moved = list(coords)
            moved[axis] = coords[axis] + step
            if per:
                moved[axis] %= shape[axis]
            else:
                inside = (moved[axis] >= 0) & (moved[axis] < shape[axis])
                moved = [m[inside] for m in moved]
            out.append(np.ravel_multi_index(tuple(moved), shape))
    return np.concatenate(out)


def widest_path(c, fill, seed, goal, periodic: tuple[bool, ...]):
    """A witness of a bottleneck fill (numpy, generic over the axes). ``value`` = the largest ``fill``
    on the ``goal`` cells; the path is a shortest face-connected cell path from a ``seed`` cell to a
    goal cell through cells with ``c >= value`` — so its smallest ``c`` is ``value``. Returns
    ``(cells[L, ndim], value)``, or ``(None, -inf)`` if no goal cell is reached."""
    value = float(np.max(np.where(goal, fill, -np.inf)))
    if not np.isfinite(value):
        return None, -np.inf
    ok = (c >= value) & (fill >= value)
    start = seed & ok
    if not start.any():                     # a warm-started seed whose own cell is below the value
        start = seed
        ok = ok | seed
    target = (goal & ok).ravel()
    ok = ok.ravel()
    dist = np.full(fill.size, -1, np.int64)
    front = np.flatnonzero(start)                # breadth-first, one frontier of flat indices at a time
    dist[front] = 0
    k = 0
    while not target[front].any():
        k += 1
        nb = np.unique(_neighbours(front, fill.shape, periodic))
        front = nb[ok[nb] & (dist[nb] < 0)]
        if not len(front):
            return None, -np.inf
        dist[front] = k
    dist = dist.reshape(fill.shape)
    cur = np.array(np.unravel_index(front[target[front]][0], fill.shape))
    path = [cur]
    for k in range(dist[tuple(cur)] - 1, -1, -1):   # walk back along decreasing distance
        for axis, step in ((a, d) for a in range(fill.ndim) for d in (-1, 1)):
            nb = cur.copy()
            nb[axis] += step
            if periodic[axis]:
                nb[axis] %= fill.shape[axis]
            elif not 0 <= nb[axis] < fill.shape[axis]:
                continue
            if dist[tuple(nb)] == k:
                cur = nb
                break
        path.append(cur)
    return np.array(path[::-1]), value
