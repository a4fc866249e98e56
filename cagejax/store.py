"""The results store of a sweep: one directory per run, resumable chunk by chunk.

Layout of ``DIR``::

    config.yaml     the resolved config (after --set overrides)
    store.json      fingerprint of the config and chunk size, the layout, the swept axes, versions
    results.zarr/   the sweep in its shape, as xarray writes a Dataset (zarr v3, consolidated
                    metadata): dims = the swept parameters in config order, their values as
                    coordinates, one variable per field of cagejax.sweeps.FIELDS (the certified
                    intervals as NAME_lo / NAME_hi); the verdict names, the codes of every
                    integer field and the scene's dimension (2 or 3) in the attributes
    done/           one marker per finished chunk, created after its data (atomic rename)
    summary.json    written (atomically) when the sweep is complete

A dim is named as the config's ``sweep:`` key names the parameter: ``width``, ``theta1`` (the
joint angles of a 3D finger hand, in rad as the hand takes them: ``units`` says so), or for a
``primitives`` hand a dotted path such as ``rigid.3.box.half_size.0`` (zarr and xarray take such
names as they are; read them by item, ``ds["rigid.3.box.half_size.0"]``, ``ds.sel({name: value})``,
not as attributes).

``xarray.open_zarr(DIR + "/results.zarr")`` opens it with plain xarray (no cagejax needed);
:func:`open_dataset` (``cagejax.load``) is the same with a check that ``DIR`` is a results directory
of this layout.

Chunks: a sweep chunk is a rectangular block of the grid (:func:`cagejax.sweeps.chunks`) and the zarr
chunks of every variable are exactly those blocks, so each sweep chunk is written as one zarr chunk
per variable that no other sweep chunk touches (processes of a distributed run never write the same
file). Within a chunk the verdict is written last: a point whose ``verdict`` is not
``NOT_COMPUTED`` has all its fields. A chunk counts as finished only once its marker in ``done/``
exists, so a sweep killed at any point (Ctrl-C, ``kill -9``), even in the middle of a chunk's
writes, and started again recomputes (and rewrites in full) at most the chunks that had no marker,
and ends with the same arrays as an uninterrupted run. A different config (or chunk size) in an
existing directory is refused, and so is a directory of an older layout; ``overwrite`` starts afresh
(it never removes a directory that is not a results store).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import warnings

import numpy as np
import yaml

from .sweeps import BOUNDS, FIELDS, FLOAT_FIELDS, NOT_COMPUTED, SweepSpec, block_shape, chunks

# Version of the directory layout. 1 (no "layout" key in store.json): every field one flat 1-D array
# over the sweep points, with no dimension names. 2: the sweep in its shape, readable by plain xarray.
LAYOUT = 2
CONDITIONS = ("grasp", "caged", "soft_deformation", "interference")
_DTYPES = {**{f: "f8" for f in FLOAT_FIELDS}, **{f: "i1" for f in ("verdict",) + CONDITIONS},
           "cells_evaluated": "i8"}
_UNITS = {"escape_clearance": "m", "capture_measure": "m2 rad", "deformation_depth": "m",
          "pose_tolerance_translation": "m", "pose_tolerance_rotation": "rad", "pose_tolerance_ball": "m",
          **{f"{b}_{end}": "m" for b in BOUNDS for end in ("lo", "hi")}}
# capture_measure of a 3D check of an object whose rotations do not matter (the sphere): a volume
CAPTURE_UNITS_3D = "m3"
_BOUND_TEXT = {"interference_clearance": "the clearance of the object's pose to the rigid parts (interference "
                                         "iff negative)",
               "escape_clearance": "the escape clearance (caged iff negative)",
               "deformation_depth": "the deformation depth (the soft parts deform iff positive)"}
_DESCRIPTIONS = {
    "verdict": "certified verdict of the point (code: index in the dataset's 'verdicts' attribute)",
    "grasp": "caging-based grasp (1 true, 0 false, -1 unknown)",
    "caged": "object caged by the rigid parts (1 true, 0 false, -1 unknown)",
    "soft_deformation": "the soft parts deform at the object's pose (1 true, 0 false, -1 unknown)",
    "interference": "the object's pose interferes with the rigid parts (1 true, 0 false, -1 unknown)",
    "escape_clearance": "largest clearance of a path to the distant set (negative: penetration needed "
                        "to escape), NaN where undefined",
    "capture_measure": "volume of the nominal inescapable set of the object's pose (over a full turn of "
                       "theta), NaN where undefined",
    "deformation_depth": "how far the soft parts are squeezed at the best pose of the cage, NaN where undefined",
    "pose_tolerance_translation": "certified tolerance of the final static pose in translation, NaN where undefined",
    "pose_tolerance_rotation": "certified tolerance of the final static pose in rotation, NaN where undefined",
    "pose_tolerance_ball": "certified tolerance of the final static pose as a ball in the (x, y, rho*theta) "
                           "metric, NaN where undefined",
    "cells_evaluated": "cells whose clearance bounds were evaluated for the point",
    **{f"{b}_{end}": f"certified {'lower' if end == 'lo' else 'upper'} bound of {text} (+-inf: open on that "
                     "side; NaN where the engine gives no interval or the measure is undefined)"
       for b, text in _BOUND_TEXT.items() for end in ("lo", "hi")},
}


class StoreError(ValueError):
    """A results directory that cannot be used as asked (message names the directory)."""


def atomic_write(path: str, text: str) -> None:
    """Write ``text`` to ``path`` so that it is either absent, old or complete, never half-written."""
    d = os.path.dirname(path) or "."
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def fingerprint(config: dict, spec: SweepSpec, chunk_size: int) -> str:
    """Identity of a sweep's results: the config, the order of its axes, the chunks and the layout."""
    blob = json.dumps({"config": config, "axes": list(spec.names), "chunk_size": chunk_size, "fields": list(FIELDS),
                       "layout": LAYOUT, "block": list(block_shape(spec.shape, chunk_size))},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _older_layout(path: str, meta: dict) -> StoreError | None:
    if meta.get("layout") == LAYOUT:
        return None
    return StoreError(f"{path}: written by an older cagejax (layout {meta.get('layout', 1)}: results.zarr "
                      f"holds flat arrays without dimension names; this cagejax writes layout {LAYOUT}); "
                      "run the sweep again with --overwrite")


_CREATED_FIRST = {"results.zarr", "done", "config.yaml"}   # what SweepStore.open writes before store.json


def _unfinished_creation(path: str) -> bool:
    """True if ``path`` holds only what an interrupted :meth:`SweepStore.open` leaves behind (the empty
    arrays, the done folder with no marker, the config, temporary files): safe to create afresh."""
    names = os.listdir(path)
    if not all(n in _CREATED_FIRST or n.startswith(".tmp-") for n in names):
        return False
    done = os.path.join(path, "done")
    return not os.path.isdir(done) or not os.listdir(done)


def _is_3d(config_text: str) -> bool:
    """Whether a resolved config (YAML text) has a 3D object."""
    from .shapes3d import SHAPES_3D
    obj = (yaml.safe_load(config_text) or {}).get("object") or {}
    return isinstance(obj, dict) and obj.get("shape") in SHAPES_3D


def stored_chunk_size(path: str) -> int | None:
    """The chunk size of the sweep stored in ``path`` (None where there is none to resume)."""
    try:
        with open(os.path.join(path, "store.json"), encoding="utf-8") as f:
            size = json.load(f).get("chunk_size")
    except (OSError, ValueError):
        return None
    return size if isinstance(size, int) and size >= 1 else None


class SweepStore:
    """A results directory open for writing one sweep's chunks (see the module docstring)."""

    def __init__(self, path: str, spec: SweepSpec, chunk_size: int):
        self.path, self.spec, self.chunk_size = path, spec, chunk_size
        self.regions = chunks(spec, chunk_size)
        self.block = block_shape(spec.shape, chunk_size)

    @classmethod
    def open(cls, path: str, config: dict, spec: SweepSpec, chunk_size: int, overwrite: bool = False,
             versions: dict | None = None) -> "SweepStore":
        """Create ``path`` for this sweep, or reopen it to resume the same sweep."""
        fp = fingerprint(config, spec, chunk_size)
        meta_path = os.path.join(path, "store.json")
        if overwrite and os.path.exists(path):
            if os.path.isdir(path) and os.listdir(path) and not os.path.exists(meta_path):
                raise StoreError(f"{path}: exists and is not a cagejax results directory; not removing it")
            shutil.rmtree(path)
        elif os.path.exists(meta_path):
            with open(meta_path, encoding="utf-8") as f:
                old = json.load(f)
            err = _older_layout(path, old)
            if err is not None:
                raise err
            if old.get("fingerprint") != fp:
                raise StoreError(f"{path}: holds the results of a different config (or chunk size, or of an "
                                 "older cagejax); "
                                 "use another --out directory or pass --overwrite to replace them")
        elif os.path.isdir(path) and os.listdir(path):
            if not _unfinished_creation(path):
                raise StoreError(f"{path}: exists and is not a cagejax results directory; use another --out directory")
            shutil.rmtree(path)      # a store whose creation was interrupted: no chunk of it was ever written
        if not os.path.exists(meta_path):
            os.makedirs(os.path.join(path, "done"), exist_ok=True)
            text = yaml.safe_dump(config, sort_keys=False)
            cls._create_arrays(path, spec, chunk_size, text)
            atomic_write(os.path.join(path, "config.yaml"), text)
            meta = {"fingerprint": fp, "layout": LAYOUT, "chunk_size": chunk_size, "axes": list(spec.names),
                    "shape": list(spec.shape), "block": list(block_shape(spec.shape, chunk_size)),
                    "versions": versions or {}}
            atomic_write(meta_path, json.dumps(meta, indent=2))    # last: the directory is now a store
        return cls(path, spec, chunk_size)

    @staticmethod
    def _create_arrays(path: str, spec: SweepSpec, chunk_size: int, config_text: str) -> None:
        """The empty Dataset: every variable over the swept dims, chunked in the sweep's blocks and
        filled with NaN / ``NOT_COMPUTED`` (no chunk is stored until it is written)."""
        import zarr
        from .caging import VERDICTS
        block = block_shape(spec.shape, chunk_size)
        g = zarr.open_group(os.path.join(path, "results.zarr"), mode="w", zarr_format=3)
        g.attrs.update({
            "title": "cagejax sweep results", "verdicts": list(VERDICTS),
            "dimension": 3 if _is_3d(config_text) else 2,
            "conditions": "1 true, 0 false, -1 unknown", "not_computed": NOT_COMPUTED,
            "not_computed_meaning": f"integer fields are {NOT_COMPUTED} and float fields NaN at points whose "
                                    "chunk is not computed yet; a point's verdict is written after its other fields",
            "config": config_text})
        units = spec.units or ("",) * len(spec.names)
        for name, vals, unit in zip(spec.names, spec.values, units):
            a = g.create_array(name, shape=(len(vals),), chunks=(len(vals),), dtype="f8", dimension_names=(name,),
                               attributes={"units": unit} if unit else {})
            a[:] = np.asarray(vals, np.float64)
        three = _is_3d(config_text)
        for f in FIELDS:
            attrs = {"description": _DESCRIPTIONS[f]}
            if f == "verdict":
                attrs.update(flag_values=list(range(len(VERDICTS))), flag_meanings=" ".join(VERDICTS))
            elif f in CONDITIONS:
                attrs.update(flag_values=[-1, 0, 1], flag_meanings="unknown false true")
            if f in _UNITS:
                attrs["units"] = _UNITS[f]
            if three and f == "capture_measure":
                attrs.update(units=CAPTURE_UNITS_3D, description="volume of the nominal inescapable set of the "
                             "object's pose (3D: translations of an object whose rotations do not matter), NaN "
                             "where undefined")
            if three and f.startswith("pose_tolerance"):
                attrs["description"] += " (not computed by 3D checks: NaN)"
            g.create_array(f, shape=spec.shape, chunks=block, dtype=_DTYPES[f], dimension_names=spec.names,
                           fill_value=np.nan if f in FLOAT_FIELDS else NOT_COMPUTED, attributes=attrs)
        with warnings.catch_warnings():     # zarr: consolidated metadata is not in the v3 spec (xarray reads it)
            warnings.simplefilter("ignore")
            zarr.consolidate_metadata(os.path.join(path, "results.zarr"))

    def finished(self) -> set[int]:
        """Indices of the chunks whose data are complete."""
        d = os.path.join(self.path, "done")
        return {int(n[:-5]) for n in os.listdir(d) if n.endswith(".done")}

    def write_chunk(self, index: int, rows: list[dict]) -> None:
        """Store chunk ``index`` (its rows: the points of its block in C order): every field but the
        verdict, then the verdict, then the marker that it is finished."""
        import zarr
        region = self.regions[index]
        shape = tuple(r.stop - r.start for r in region)
        if len(rows) != int(np.prod(shape)):
            raise ValueError(f"chunk {index} has {int(np.prod(shape))} points, not {len(rows)}")
        group = zarr.open_group(os.path.join(self.path, "results.zarr"), mode="r+")
        for f in [f for f in FIELDS if f != "verdict"] + ["verdict"]:
            group[f][region] = np.asarray([r[f] for r in rows], _DTYPES[f]).reshape(shape)
        atomic_write(os.path.join(self.path, "done", f"{index}.done"), "")

    def dataset(self):
        """The results as an xarray Dataset (:func:`open_dataset`)."""
        return open_dataset(self.path)

    def write_summary(self, summary: dict) -> None:
        atomic_write(os.path.join(self.path, "summary.json"), json.dumps(summary, indent=2))


def _meta(path: str) -> dict:
    """``store.json`` of a results directory of this layout, else a :class:`StoreError`."""
    meta_path = os.path.join(path, "store.json")
    if not os.path.isfile(meta_path) or not os.path.isfile(os.path.join(path, "config.yaml")):
        raise StoreError(f"{path}: not a cagejax results directory (no store.json / config.yaml); "
                         "give the --out directory of cagejax sweep or run")
    with open(meta_path, encoding="utf-8") as f:
        meta = json.load(f)
    err = _older_layout(path, meta)
    if err is not None:
        raise err
    return meta


def open_dataset(path: str):
    """The sweep in results directory ``path`` as an :class:`xarray.Dataset` (``cagejax.load``):
    dims = the swept parameters in config order, their values (m or rad) as coordinates, one variable
    per field (verdict codes index ``ds.attrs['verdicts']``; conditions 1 true, 0 false, -1 unknown;
    points not computed yet hold ``NOT_COMPUTED`` / NaN). Read lazily, each variable cached once
    read. A directory that is not a results directory, or of an older layout, is a
    :class:`StoreError`."""
    import xarray as xr
    _meta(path)
    ds = xr.open_zarr(os.path.join(path, "results.zarr"), consolidated=True, chunks=None)
    missing = [f for f in FIELDS if f not in ds]
    if missing:
        raise StoreError(f"{path}: written by an older cagejax (no {', '.join(missing)}); run the sweep again "
                         "with --overwrite")
    return ds


def load(path: str):
    """Reopen a results directory for the CLI: ``(scene, spec, store)`` from its resolved
    ``config.yaml`` and ``store.json`` (for the results alone, :func:`open_dataset`); a directory that
    is not one, or of an older layout, is a :class:`StoreError`."""
    from .config import load_sweep
    meta = _meta(path)
    scene, spec, _ = load_sweep(os.path.join(path, "config.yaml"))
    open_dataset(path)                           # every field present
    return scene, spec, SweepStore(path, spec, int(meta["chunk_size"]))


def read_summary(path: str) -> dict:
    """``summary.json`` of a results directory; a :class:`StoreError` if the sweep is not finished."""
    f = os.path.join(path, "summary.json")
    if not os.path.exists(f):
        raise StoreError(f"{path}: the sweep is not finished (no summary.json); run cagejax sweep again")
    with open(f, encoding="utf-8") as fh:
        return json.load(fh)


def update_summary(path: str, key: str, value) -> None:
    """Set ``key`` in a finished sweep's ``summary.json`` (atomically; the other entries are kept)."""
    summary = read_summary(path)
    summary[key] = value
    atomic_write(os.path.join(path, "summary.json"), json.dumps(summary, indent=2))
