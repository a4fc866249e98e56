"""Candidates from a sweep: the most robust grasps, and negative controls just outside the region.

Robustness of a certified ``grasp`` point = its distance to the nearest sweep point that is not a
certain grasp, in grid steps of the swept axes (so every axis counts alike), then its penetration
needed to escape (``-escape_clearance``). Negative controls are certain non-grasps (``cage_only``,
``not_caged``) next to the region: the configurations that physics should see fail; where the sweep
has a ``not_caged`` point, the nearest one is always among them (an object that must escape).

The same for 2D and 3D sweeps; a column that is NaN in every row picked (the pose tolerances of a 3D
sweep, the certified intervals of an engine that gives none) is left out of the rows.
"""

from __future__ import annotations

import csv
import io

import numpy as np

from .caging import VERDICTS

GRASP = VERDICTS.index("grasp")
NOT_CAGED = VERDICTS.index("not_caged")
CONTROL_VERDICTS = (VERDICTS.index("cage_only"), NOT_CAGED)
# the measures a row carries, in this order, where the Dataset has them (the first two always)
ALWAYS = ("escape_clearance", "deformation_depth")
MEASURES = ALWAYS + ("pose_tolerance_translation", "pose_tolerance_rotation",
                     "escape_clearance_lo", "escape_clearance_hi", "deformation_depth_lo", "deformation_depth_hi")


def pick(ds, k: int = 5, controls: int = 3) -> list[dict]:
    """Rows ``{role, rank, <axis values>, verdict, region_distance, escape_clearance, …}`` of the ``k``
    most robust grasps and up to ``controls`` negative controls of a sweep Dataset."""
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
        order = [i for i in np.argsort(gap, kind="stable") if flat[i] in CONTROL_VERDICTS]
        ctrl = order[:controls]
        escaping = [i for i in order if flat[i] == NOT_CAGED]
        if controls and escaping and not any(flat[i] == NOT_CAGED for i in ctrl):
            ctrl = ctrl[:controls - 1] + escaping[:1]   # physics must see an object escape, not only stay
        out += [row(i, "negative_control", n + 1) for n, i in enumerate(ctrl)]
    empty = [f for f in measures if f not in ALWAYS and all(np.isnan(r[f]) for r in out)]
    return [{k: v for k, v in r.items() if k not in empty} for r in out]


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
