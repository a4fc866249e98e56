"""Clearance of the object against the hand parts, and the certified cell bounds built from it.

For a configuration ``q`` (object pose in the hand frame) and one set of hand parts ``H``:

- ``obj(q)  = min_{p ∈ S} sdf_H(T_q p)`` over the object's boundary samples ``S`` (spacing ``h``);
- ``out(q)  = min_k max_{r ∈ R_k} sdf_O(T_q⁻¹ r)`` over each part ``k``'s reference points ``R_k``;
- ``in(q)   = min_k min_{r ∈ R_k} sdf_O(T_q⁻¹ r)``.

**Certificate.** Let δ bound how far any object point moves between the cell centre and any
configuration of the cell (:meth:`Grid.motion_bound`). SDFs are 1-Lipschitz and never overstate a
distance, so for every ``q'`` in the cell:

- ``obj - h/2 - δ > 0`` ⇒ no boundary point of ``O(q')`` lies in ``H``; and ``out - δ > 0`` ⇒ every part
  has a point outside ``O(q')``. A part is connected and misses ``∂O(q')``, so it lies wholly outside
  ``O(q')``: the cell is **certainly free**. Hence ``lower = min(obj - h/2, out) - δ``.
- ``obj + δ < 0`` ⇒ a boundary point of ``O(q')`` lies inside ``H``; ``in + δ < 0`` ⇒ a point of a part
  lies inside ``O(q')``: the cell is **certainly blocked**. Hence ``upper = min(obj, in) + δ``.
- In addition every cell whose translation box is farther than the object's circumradius ``ρ`` from the
  parts' bounding box is free: ``lower >= dist(box, bbox) - ρ``. This certifies the ``Qdist`` ring.

Testing the hand's reference points against the object's SDF matters: an object can swallow a small
part whole without any of its own boundary samples entering the part.

**Rounding.** The kernels compute in float32, in the hand frame only (coordinates of the size of the
hand and the object). Every bound carries the allowance of :func:`rounding_allowance`, which follows
from the largest coordinate magnitudes of the grid, the parts and the object.

The nominal clearance ``c = min(obj, out)`` (clipped to ``[lower, upper]``) feeds the continuous
measures. Each evaluation costs ``M`` point-SDF evaluations of the hand (``M`` = samples) plus
``4 × parts`` of the object, per part set.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from jax import lax

from ..geometry import Parts

CHUNKS = (256, 4096)  # configurations per jitted evaluation: few compiled shapes per scene structure
UNIT_ROUNDOFF = 2.0 ** -24   # float32: a rounded operation errs by at most this times its result's magnitude
ROUNDING_OPS = 16            # rounded operations on the longest chain of a bound (see rounding_allowance)
N_RAW = 6             # obj, out, in for rigid parts, then for rigid + soft parts
_FAR = 1e6            # where inactive parts are moved (m)
_BLOCK = 16           # boundary samples per scan step (sample counts are padded to a multiple of it)


def rounding_allowance(lower, upper, part_boxes, radius: float) -> float:
    """The float32 rounding allowance (m) added to every certified bound, from the magnitudes the
    kernels actually meet: ``T`` = the largest translation coordinate of the grid box ``[lower,
    upper]`` (hand frame), ``Θ`` = its largest angle (0 without a θ axis), ``B`` = the largest
    coordinate of the parts' boxes ``part_boxes[..., 2, 2]``, ``ρ`` = the object's circumradius::

        allowance = u · (T + B + ρ) · (ROUNDING_OPS + Θ),     u = 2⁻²⁴ (float32 unit roundoff)

    Derivation (first order in ``u``; every operand and intermediate coordinate is at most
    ``T + B + ρ`` in magnitude, since a sample lies within ρ of the object's origin, a cell centre
    within ``T`` of the hand's, and a reference point within ``B``):

    - the configuration is rounded to float32: the translation by ``u·T``, the angle by ``u·Θ``, which
      turns every point about the object's origin by ``u·Θ`` rad and so moves it by at most
      ``u·Θ·(T + B + ρ)`` (samples by ``ρ`` times that, reference points seen from the object by
      ``T + B`` times that): the ``Θ`` term;
    - every other step is one rounded operation on values of that magnitude, each erring by ``u``
      times it: cos and sin (2 each, XLA's float32 cos/sin are within 2 ulp), the rotation and the
      translation of a point (3), the offset to a part and its half-size (2), the squared distance and
      its square root (3), for the object's SDF at a reference point its own few operations (4),
      then the bound's subtractions of ``h/2``, δ and the minimum (2): at most 16 in a row.

    So at the paper's scales (a 4 cm object in a 6 cm gripper) the allowance is about 2e-7 m, for a
    0.4 m object among 0.1 m robots about 1e-6 m, and it grows with the scene, never with where the
    hand is placed (the kernels never see the hand's world pose)."""
    lo, hi = np.asarray(lower, np.float64), np.asarray(upper, np.float64)
    t = float(np.max(np.abs(np.concatenate([lo[:2], hi[:2]]))))
    theta = float(np.max(np.abs(np.concatenate([lo[2:], hi[2:]])))) if len(lo) > 2 else 0.0
    b = float(np.max(np.abs(np.asarray(part_boxes, np.float64)))) if np.size(part_boxes) else 0.0
    return UNIT_ROUNDOFF * (t + b + float(radius)) * (ROUNDING_OPS + theta)


def mirror_pairs(parts: Parts) -> tuple[Parts, Parts]:
    """One hand's parts split for the sample kernel (host side): ``(plain, mirrored)``. Each pair of
    primitives that are exact mirror images about the hand frame's ``x = 0`` (equal rows but for the
    sign of the centre's x, equal activity) becomes one *mirrored* primitive, the member with centre
    ``x > 0``: at a point with ``x >= 0`` it is the nearer of the two (|x - c| <= x + c), so the SDF of
    the pair's union at ``(x, y)`` is its SDF at ``(|x|, y)`` — exact, for half the work (the fingers,
    tips and pads of a parallel gripper). The other primitives stay *plain*."""
    def split(rows, active):
        rows, active = np.asarray(rows), np.asarray(active)
        used, mirrored = np.zeros(len(rows), bool), []
        for i in range(len(rows)):
            if used[i] or not rows[i, 0] > 0:
                continue
            twin = rows[i].copy()
            twin[0] = -twin[0]
            for j in range(len(rows)):
                if not used[j] and j != i and active[j] == active[i] and np.array_equal(rows[j], twin):
                    used[i] = used[j] = True
                    mirrored.append(i)
                    break
        return [k for k in range(len(rows)) if not used[k]], mirrored

    (pb, mb), (pd, md) = split(parts.boxes, parts.box_active), split(parts.discs, parts.disc_active)
    take = lambda b, d: Parts(parts.boxes[np.array(b, int)], parts.box_active[np.array(b, int)],  # noqa: E731
                              parts.discs[np.array(d, int)], parts.disc_active[np.array(d, int)])
    return take(pb, pd), take(mb, md)


def _hand_min_over_samples(part_sets, samples, c, s, tx, ty):
    """``[min_{p ∈ samples} sdf_parts(T p) for parts in part_sets]`` for poses ``cos, sin, tx, ty``
    (each ``[C]``) against one hand's part sets, each given as ``(plain, mirrored)``
    (:func:`mirror_pairs`: a mirrored primitive is evaluated at ``(|x|, y)`` in the hand frame).

    One ``lax.scan`` over blocks of ``_BLOCK`` samples serves every part set and carries elementwise
    minima over the configurations: for boxes one value per sample and box, the (negative) inside
    value ``max(qx, qy)`` where the sample is inside the box and the squared outside distance
    elsewhere, so the least of them is the deepest inside value if any sample is inside a box and the
    least squared distance otherwise (one square root per configuration at the end); for discs the
    least squared distance to each centre. One value per box keeps each box's terms in one XLA
    fusion (two minima made XLA:CPU compute them twice). Everything stays
    vectorised over configurations, and a block's rows are folded elementwise: XLA:CPU's fused
    reductions are an order of magnitude slower, and blocks make larger fusions than single samples
    (1.5x faster, measured)."""
    far_box, far_disc = jnp.array([_FAR, _FAR, 0.0, 0.0]), jnp.array([_FAR, _FAR, 0.0])
    sets = [[(jnp.where(p.box_active[..., None], p.boxes, far_box)[..., None],
              jnp.where(p.disc_active[..., None], p.discs, far_disc)[..., None], m) for m, p in enumerate(pair)]
            for pair in part_sets]
    n = c.shape[0]

    def body(carry, blk):                                  # blk: [K, 2] samples
        wx = c * blk[:, 0:1] - s * blk[:, 1:2] + tx            # [K, C]
        wy = s * blk[:, 0:1] + c * blk[:, 1:2] + ty
        xs = (wx, jnp.abs(wx))                                 # plain, mirrored
        new = []
        for (v, dsq), groups in zip(carry, sets):
            bv = None
            dd = []
            for bx, dc, m in groups:
                x = xs[m]
                for k in range(bx.shape[0]):
                    qx = jnp.abs(x - bx[k, 0]) - bx[k, 2]
                    qy = jnp.abs(wy - bx[k, 1]) - bx[k, 3]
                    ox, oy = jnp.maximum(qx, 0.0), jnp.maximum(qy, 0.0)
                    inside = jnp.maximum(qx, qy)            # < 0 only inside the box, where ox = oy = 0
                    e = jnp.where(inside < 0, inside, ox * ox + oy * oy)
                    bv = e if bv is None else jnp.minimum(bv, e)
                dd += [(x - dc[k, 0]) ** 2 + (wy - dc[k, 1]) ** 2 for k in range(dc.shape[0])]
            for r in range(wx.shape[0]):                       # fold the block's rows elementwise
                if bv is not None:
                    v = jnp.minimum(v, bv[r])
                dsq = tuple(jnp.minimum(dsq[k], dd[k][r]) for k in range(len(dd)))
            new.append((v, dsq))
        return tuple(new), None

    inf = jnp.full((n,), jnp.inf, c.dtype)             # float32 in the engine (float64 in a reference run)
    radii = [[dc[k, 2] for _, dc, _ in groups for k in range(dc.shape[0])] for groups in sets]
    init = tuple((inf, (inf,) * len(r)) for r in radii)
    final, _ = lax.scan(body, init, samples.reshape(-1, _BLOCK, 2))
    out = []
    for (v, dsq), groups, rad in zip(final, sets, radii):
        val = jnp.where(v < 0, v, jnp.sqrt(v)) if sum(bx.shape[0] for bx, _, _ in groups) else inf
        for k, r in enumerate(rad):
            val = jnp.minimum(val, jnp.sqrt(dsq[k]) - r)
        out.append(val)
    return out


def _object_terms(shape, parts: Parts, c, s, tx, ty):
    """``out`` and ``in`` (``[C]`` each): per part, the max / min of the object's SDF over the part's
    reference points, then the min over active parts."""
    refs = parts.reference_points()                      # [P, 4, 2]
    rx, ry = refs[..., 0, None] - tx, refs[..., 1, None] - ty        # [P, 4, C]
    d = shape.sdf_xy(c * rx + s * ry, -s * rx + c * ry)   # [P, 4, C]
    hi, lo = d[:, 0], d[:, 0]
    for j in range(1, d.shape[1]):
        hi, lo = jnp.maximum(hi, d[:, j]), jnp.minimum(lo, d[:, j])
    act = parts.active()[:, None]                        # [P, 1]
    hi, lo = jnp.where(act, hi, jnp.inf), jnp.where(act, lo, jnp.inf)
    out, inn = jnp.full(c.shape, jnp.inf), jnp.full(c.shape, jnp.inf)
    for k in range(d.shape[0]):
        out, inn = jnp.minimum(out, hi[k]), jnp.minimum(inn, lo[k])
    return out, inn


@jax.jit
def raw_clearance(shape, rigid: Parts, soft: Parts, sampled, samples, configs):
    """``[6, C]``: obj, out, in for the rigid parts, then for rigid ∪ soft, at hand-frame
    configurations ``configs[C, d]`` (``d = 2``: x, y with θ = 0; ``d = 3``: x, y, θ) of the object;
    ``rigid`` and ``soft``: one hand's parts (hand frame), ``sampled``: the same as the sample kernel
    takes them, ``(mirror_pairs(rigid), mirror_pairs(soft))``. Pure and traceable."""
    q = configs.T
    tx, ty = q[0], q[1]
    if q.shape[0] == 3:
        c, s = jnp.cos(q[2]), jnp.sin(q[2])
    else:
        c, s = jnp.ones_like(tx), jnp.zeros_like(tx)
    obj_r, obj_soft = _hand_min_over_samples(sampled, samples, c, s, tx, ty)
    obj_s = jnp.minimum(obj_r, obj_soft)
    out_r, in_r = _object_terms(shape, rigid, c, s, tx, ty)
    out_s, in_s = _object_terms(shape, soft, c, s, tx, ty)
    return jnp.stack([obj_r, out_r, in_r, obj_s, jnp.minimum(out_r, out_s), jnp.minimum(in_r, in_s)])


@dataclasses.dataclass(frozen=True)
class Geometry:
    """Everything the clearance needs for ``H`` hand configurations sharing one object (parts in the
    hand frame, one :class:`Parts` per hand, all of the same sizes; configurations in the hand frame)."""
    shape: object
    rigid: tuple[Parts, ...]
    soft: tuple[Parts, ...]
    sampled: tuple               # per hand: (mirror_pairs(rigid), mirror_pairs(soft))
    samples: jnp.ndarray          # [M, 2] object boundary samples (object frame), padded
    spacing: float                # h (m)
    radius: float                 # ρ: object circumradius about its origin (m)
    bbox_rigid: np.ndarray        # [H, 2, 2]: [[xmin, ymin], [xmax, ymax]] of each hand's rigid parts (hand frame)
    bbox_all: np.ndarray          # … of rigid ∪ soft parts
    rounding: float               # float32 rounding allowance added to every bound (m): rounding_allowance


def sdf_evaluations_per_config(geom: Geometry) -> int:
    """Point-SDF evaluations of one configuration: every boundary sample against every primitive the
    sample kernel evaluates (rigid and soft; a mirror pair counts once, inactive parts of a hand count:
    they are evaluated too), plus 4 reference points per part against the object."""
    sampled = sum(p.count for pair in geom.sampled[0] for p in pair)
    return int(geom.samples.shape[0]) * sampled + 4 * (geom.rigid[0].count + geom.soft[0].count)


@functools.cache
def _sharding(chunk: int):
    """How a chunk's configurations are laid out: split along a 1-D mesh of the local devices (the
    most that divide ``chunk``), or None on one device. Each configuration is computed on its own, so
    the results do not depend on the layout."""
    devices = jax.local_devices()
    n = max(k for k in range(1, len(devices) + 1) if chunk % k == 0)
    if n == 1:
        return None
    mesh = jax.sharding.Mesh(np.array(devices[:n]), ("configs",))
    return jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("configs", None))


def evaluate(geom: Geometry, configs: np.ndarray, which: np.ndarray | None = None,
             cells: tuple[np.ndarray, float] | None = None) -> np.ndarray:
    """Raw clearance terms ``[6, N]`` at ``configs[N, d]`` against hands ``which[N]`` (default: hand
    0), in fixed chunks (the last one of each hand padded). Each chunk holds one hand's
    configurations, so its parts broadcast (parts gathered per configuration cost 1.5x the kernel
    time, measured). With ``cells = (half_widths, delta)`` the configurations are cell centres and the
    result is their certified :func:`bounds` instead, computed on the device in the same pass. With
    several local devices (GPUs, or CPU host devices via
    ``XLA_FLAGS=--xla_force_host_platform_device_count=N``) each chunk's configuration axis is sharded
    over them (:func:`_sharding`)."""
    n = len(configs)
    which = np.zeros(n, np.int32) if which is None else np.asarray(which, np.int32)
    hands = np.unique(which)
    pending = []                      # dispatch every chunk before reading any back (async dispatch)
    for h in hands:
        sel = np.nonzero(which == h)[0] if len(hands) > 1 else slice(None)
        pending.append((sel, _dispatch(geom, int(h), configs[sel], cells)))
    out = np.empty((N_RAW, n), np.float32)
    for sel, (count, chunks) in pending:
        out[:, sel] = np.concatenate([np.asarray(r) for r in chunks], 1)[:, :count]
    return out


def _dispatch(geom: Geometry, hand: int, configs: np.ndarray, cells) -> tuple[int, list]:
    """Start the kernel (and the bounds) on hand ``hand``'s configurations, chunk by chunk."""
    n = len(configs)
    chunk = CHUNKS[0] if n <= CHUNKS[0] else CHUNKS[1]
    layout = _sharding(chunk)
    if cells is not None:
        extra = _bound_args(geom, hand, cells[0], cells[1])
    pending = []
    for s in range(0, n, chunk):
        part = configs[s:s + chunk]
        if len(part) < chunk:
            part = np.concatenate([part, np.repeat(part[-1:], chunk - len(part), 0)], 0)
        part = jax.device_put(np.asarray(part, np.float32), layout)    # (jnp.asarray would stage a copy)
        raw = raw_clearance(geom.shape, geom.rigid[hand], geom.soft[hand], geom.sampled[hand], geom.samples,
                            part)
        pending.append(raw if cells is None else _bounds(raw, part, *extra))
    return n, pending


def _bound_args(geom: Geometry, hand: int, half_widths, delta):
    f32 = np.float32        # host values: the jitted call transfers them (jnp constructors dispatch op by op)
    return (np.asarray(half_widths, f32)[:2], f32(delta), f32(0.5 * geom.spacing), f32(geom.radius),
            np.asarray(geom.bbox_rigid[hand], f32), np.asarray(geom.bbox_all[hand], f32), f32(geom.rounding))


@jax.jit
def _bounds(raw, centres, hw, delta, h2, radius, bbox_rigid, bbox_all, eps):
    """``[6, C]`` lower, nominal, upper clearance (rigid, then rigid ∪ soft) from the raw terms
    (float32 throughout: ``eps`` = the geometry's :func:`rounding_allowance` covers its rounding)."""
    t = centres[:, :2]
    res = []
    for obj, out, inn, bbox in ((raw[0], raw[1], raw[2], bbox_rigid), (raw[3], raw[4], raw[5], bbox_all)):
        lower = jnp.minimum(obj - h2, out) - delta - eps
        gap = jnp.maximum(jnp.maximum(bbox[0] - (t + hw), (t - hw) - bbox[1]), 0.0)
        far = jnp.sqrt(gap[:, 0] ** 2 + gap[:, 1] ** 2)          # distance of the cell's box to the parts' box
        lower = jnp.maximum(lower, far - radius - eps)
        upper = jnp.minimum(obj, inn) + delta + eps
        nominal = jnp.clip(jnp.minimum(obj, out), lower, upper)
        res += [lower, nominal, upper]
    return jnp.stack(res)


def bounds(geom: Geometry, raw: np.ndarray, centres: np.ndarray, half_widths: np.ndarray,
           delta: float, which: np.ndarray | None = None) -> np.ndarray:
    """``[6, N]``: lower, nominal, upper clearance for rigid parts, then for rigid ∪ soft parts, of the
    cells with ``centres[N, d]``, ``half_widths[d]`` and motion bound ``delta`` (0 for a point),
    against hands ``which[N]`` (default: hand 0). In addition to the certificate of the module
    docstring, every cell whose translation box is farther than ρ from the parts' bounding box is
    free."""
    which = np.zeros(len(centres), np.int32) if which is None else np.asarray(which, np.int32)
    out = np.empty((N_RAW, len(centres)), np.float32)
    for h in np.unique(which):
        sel = which == h
        out[:, sel] = np.asarray(_bounds(jnp.asarray(raw[:, sel], jnp.float32), jnp.asarray(centres[sel], jnp.float32),
                                         *_bound_args(geom, int(h), half_widths, delta)))
    return out
