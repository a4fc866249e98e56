"""Candidates from a sweep: the most robust grasps, and negative controls physics can confirm.

Robustness of a certified ``grasp`` point = its distance to the nearest sweep point that is not a
certain grasp, in grid steps of the swept axes (so every axis counts alike), then its penetration
needed to escape (``-escape_clearance``). The same for 2D and 3D sweeps; a column that is NaN in every
row picked (the pose tolerances of a 3D sweep, the certified intervals of an engine that gives none)
is left out of the rows.

**Negative controls** are certain non-grasps (``cage_only``, ``not_caged``) that ``cagejax run`` /
``cagejax verify`` send to physics (docs/physics.md) to see the other side of the claim: a
``not_caged`` object should escape, a ``cage_only`` one should stay caged but not be held. A control
is *decisive* when its certificate has a margin of at least ``margin`` (m) on the side physics has to
find:

- ``not_caged``: escape clearance ``≥ margin``, a passage at least that wide all the way out;
- ``cage_only``: escape clearance ``≤ -margin``, an escape needs the object to penetrate the rigid
  parts at least that deep.

The controls are the decisive ones nearest the grasp region (grid steps to the nearest ``grasp``
point), then, if fewer than ``controls`` are decisive, the nearest others; so with no decisive point
the rule is the plain "nearest certain non-grasps". Where the sweep has a ``not_caged`` point one is
always among them (if none came in that order, the first ``not_caged`` point of it takes the last
place): physics must see an object escape, not only stay.

Why a margin. Near the edge of the region the certificates are right but physics cannot show them.
The escape of a ``not_caged`` point just outside may run through a passage a fraction of a millimetre
wide that needs a turn; the protocol's loads are straight (docs/physics.md, *Limits*), so the object
stays and the agreement counts a disagreement that says nothing about either side. Fig4's width sweep
(``configs/fig4_cross_parallel_gripper.yaml``) is the case: 49–51 mm are certainly ``not_caged`` with
escape clearances of 0.06, 0.51 and 0.94 mm, and under every load the cross stays; from 52 mm (1.33 mm)
on it escapes. :data:`DEFAULT_MARGIN` is 1 mm, the length below which the physics model does not
resolve the geometry: MuJoCo's rigid contacts are soft, their impedance ramping over the first
millimetre of penetration (solimp width 0.001 m in :mod:`cagejax.sim.model`), and the 3D models'
shapes deviate from the certified ones by up to 0.5 mm. So a passage or a wall thinner than that is
one the simulation may not have; a wider one is no promise that straight loads find the way out (on
fig4 width 51.5 mm, 1.12 mm, still stays), which is why the margin is a setting
(``candidates.control_margin`` in a config, see :func:`parse`). An escape that needs no turn is found
through narrower passages (the sweep tests' disc of radius 20 mm in the parallel gripper leaves at 57 mm with
0.36 mm, and at 56 mm, ``unknown`` with -0.017 mm, too: the soft contacts let it through); there the
margin only moves the controls a step or two farther out (59 mm). The hold tolerance (docs/physics.md:
the soft thickness, at least 5 % of the object's circumradius; 6 mm for fig4) is no measure here: it
bounds how far a held object may move, not how narrow a passage physics can find, and as a margin it
would leave fig4 without a decisive control (its widest escape clearance is 2.8 mm).

The margin is read off the nominal ``escape_clearance``, not its certified interval
(``escape_clearance_lo`` / ``_hi``): the sparse engine refines a condition only until it is certain,
so for a ``not_caged`` point the lower bound ends just above zero whatever the passage (fig4 52 mm:
0.03 mm, with 1.33 mm nominal; 51 mm: 0.09 mm) and for a ``cage_only`` one the upper bound just below;
selecting by them would select by where refinement stopped. The verdicts themselves stay certified.

``cage_only`` controls and the two agreements (:func:`cagejax.sim.confusion`). The *cage* agreement
(caged ⇔ not escaped) scores them right: a ``cage_only`` object that escapes contradicts its
certificate; but a cage that takes less penetration to leave than the soft contacts give under a load
(the disc above) is one the simulation may not have, which the margin avoids. The *grasp* agreement
(``grasp`` ⇔ held or squeezed in every test) expects a ``cage_only`` object not to be held, but
``held`` means "back within the hold tolerance after the load": a cage whose free region lies within
the hold tolerance of the reference pose reads ``held`` in physics although the soft parts do not
immobilise the object, so a tight ``cage_only`` control may disagree there without either side being
wrong. That is a limit of what physics resolves, not of the choice here (the agreement is left as it
is). A decisive ``not_caged`` control is the sharper test, of both agreements at once (it must
escape: neither caged nor held), and one is always included.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from .caging import VERDICTS

GRASP = VERDICTS.index("grasp")
NOT_CAGED = VERDICTS.index("not_caged")
CAGE_ONLY = VERDICTS.index("cage_only")
CONTROL_VERDICTS = (CAGE_ONLY, NOT_CAGED)
# the measures a row carries, in this order, where the Dataset has them (the first two always)
ALWAYS = ("escape_clearance", "deformation_depth")
MEASURES = ALWAYS + ("pose_tolerance_translation", "pose_tolerance_rotation",
                     "escape_clearance_lo", "escape_clearance_hi", "deformation_depth_lo", "deformation_depth_hi")


DEFAULT_MARGIN = 1e-3     # m: see the module docstring (the physics model's contact resolution)
DEFAULT_CONTROLS = 3
SETTINGS = ("controls", "control_margin")


def decisive(verdict: np.ndarray, escape_clearance: np.ndarray, margin: float) -> np.ndarray:
    """Which points are decisive negative controls: ``not_caged`` with escape clearance ``≥ margin``
    or ``cage_only`` with escape clearance ``≤ -margin`` (m; NaN is never decisive)."""
    esc = np.asarray(escape_clearance, float)
    with np.errstate(invalid="ignore"):
        return ((verdict == NOT_CAGED) & (esc >= margin)) | ((verdict == CAGE_ONLY) & (-esc >= margin))


def pick(ds, k: int = 5, controls: int = DEFAULT_CONTROLS, margin: float = DEFAULT_MARGIN) -> list[dict]:
    """Rows ``{role, rank, <axis values>, verdict, region_distance, escape_clearance, …}`` of the ``k``
    most robust grasps and up to ``controls`` negative controls of a sweep Dataset: the decisive ones
    (certificate margin ``margin`` m, :func:`decisive`) nearest the grasp region first, then the
    nearest others, with a ``not_caged`` one among them where the sweep has one (module docstring)."""
    if not (isinstance(margin, (int, float)) and np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin = {margin!r}: must be a length >= 0 in metres")
    dims = list(ds["verdict"].dims)
    verdict = ds["verdict"].values.astype(int)
    idx = np.argwhere(np.ones(verdict.shape, bool))                # every point, C order
    flat = verdict.ravel()
    inside = flat == GRASP
    outside_idx = idx[~inside]
    if len(outside_idx):
        d = np.sqrt(((idx[:, None, :] - outside_idx[None, :, :]) ** 2).sum(-1)).min(1)
    else:
        d = np.full(len(idx), np.inf)
    esc = ds["escape_clearance"].values.ravel()
    measures = {f: ds[f].values.ravel() for f in MEASURES if f in ds}

    def row(i, role, rank):
        r = {"role": role, "rank": rank}
        for a, name in enumerate(dims):
            r[name] = float(ds[name].values[idx[i, a]])
        r.update({"verdict": VERDICTS[flat[i]], "region_distance": float(d[i]) if inside[i] else 0.0})
        r.update({f: float(v[i]) for f, v in measures.items()})
        return r

    best = sorted(np.nonzero(inside)[0], key=lambda i: (-d[i], np.nan_to_num(esc[i], nan=np.inf)))[:k]
    out = [row(i, "candidate", n + 1) for n, i in enumerate(best)]
    if inside.any():
        grasp_idx = idx[inside]
        gap = np.sqrt(((idx[:, None, :] - grasp_idx[None, :, :]) ** 2).sum(-1)).min(1)
        good = decisive(flat, esc, margin)
        nearest = [i for i in np.argsort(gap, kind="stable") if flat[i] in CONTROL_VERDICTS]
        order = [i for i in nearest if good[i]] + [i for i in nearest if not good[i]]
        ctrl = order[:controls]
        escaping = [i for i in order if flat[i] == NOT_CAGED]
        if controls and escaping and not any(flat[i] == NOT_CAGED for i in ctrl):
            ctrl = ctrl[:controls - 1] + escaping[:1]   # physics must see an object escape, not only stay
        out += [row(i, "negative_control", n + 1) for n, i in enumerate(ctrl)]
    empty = [f for f in measures if f not in ALWAYS and all(np.isnan(r[f]) for r in out)]
    return [{k: v for k, v in r.items() if k not in empty} for r in out]


def parse(raw) -> dict:
    """The keyword arguments of :func:`pick` from a config's ``candidates:`` mapping (None: the
    defaults): ``controls`` (an integer >= 0, default 3) and ``control_margin`` (m, a number >= 0,
    default :data:`DEFAULT_MARGIN`; 0 = the nearest certain non-grasps, as before margins). Errors are
    :class:`cagejax.spec.ParamError` with key ``candidates.<name>``."""
    from .spec import ParamError
    out = {"controls": DEFAULT_CONTROLS, "margin": DEFAULT_MARGIN}
    if raw is None:
        return out
    if not isinstance(raw, dict):
        raise ParamError("candidates", raw, f"must be a mapping with keys {', '.join(SETTINGS)}")
    for name, v in raw.items():
        key = f"candidates.{name}"
        if name == "controls":
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ParamError(key, v, "must be an integer >= 0 (how many negative controls physics verifies)")
            out["controls"] = v
        elif name == "control_margin":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise ParamError(key, v, "must be a length >= 0 in metres (the escape clearance a not_caged "
                                         "control needs, the penetration a cage_only one needs)")
            out["margin"] = float(v)
        else:
            raise ParamError(key, v, f"unknown key; allowed: {', '.join(SETTINGS)}")
    return out


def read(path: str) -> list[dict]:
    """The rows of a ``candidates.csv`` (numbers as floats, ``rank`` as an int)."""
    with open(path, encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        d = {}
        for k, v in r.items():
            if k in ("role", "verdict"):
                d[k] = v
            elif k == "rank":
                d[k] = int(v)
            else:
                d[k] = float(v)
        out.append(d)
    return out


def to_csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def write(path: str, rows: list[dict]) -> None:
    """``candidates.csv``, written atomically."""
    from .store import atomic_write
    atomic_write(path, to_csv(rows))
