"""The results store of a sweep: one directory per run, resumable chunk by chunk.

Layout of ``DIR``::

    config.yaml     the resolved config (after --set overrides)
    store.json      fingerprint of the config and chunk size, the swept axes, versions
    results.zarr/   one 1-D zarr array per field (see cagejax.sweep.FIELDS) over the flattened
                    sweep points, chunked exactly like the sweep; coordinate arrays per axis
    done/           one marker per finished chunk, created after its data (atomic rename)
    summary.json    written (atomically) when the sweep is complete

A chunk counts as finished only once its marker exists, so a sweep killed at any point (Ctrl-C,
``kill -9``) and started again recomputes at most the chunks that had no marker, and ends with the
same arrays as an uninterrupted run. A different config (or chunk size) in an existing directory is
refused; ``overwrite`` starts afresh (it never removes a directory that is not a results store). :meth:`SweepStore.dataset` gives the labelled xarray Dataset (dims =
swept parameters).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile

import numpy as np
import yaml

from .sweep import FIELDS, FLOAT_FIELDS, SweepSpec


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
    """Identity of a sweep's results: the config, the order of its axes (the layout) and the chunks."""
    blob = json.dumps({"config": config, "axes": list(spec.names), "chunk_size": chunk_size, "fields": list(FIELDS)},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class SweepStore:
    def __init__(self, path: str, spec: SweepSpec, chunk_size: int):
        self.path, self.spec, self.chunk_size = path, spec, chunk_size
        import zarr
        self.group = zarr.open_group(os.path.join(path, "results.zarr"), mode="a")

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
            if old.get("fingerprint") != fp:
                raise StoreError(f"{path}: holds the results of a different config (or chunk size, or of an "
                                 "older cagejax); "
                                 "use another --out directory or pass --overwrite to replace them")
        elif os.path.isdir(path) and os.listdir(path):
            raise StoreError(f"{path}: exists and is not a cagejax results directory; use another --out directory")
        if not os.path.exists(meta_path):
            os.makedirs(os.path.join(path, "done"), exist_ok=True)
            cls._create_arrays(path, spec, chunk_size)
            atomic_write(os.path.join(path, "config.yaml"), yaml.safe_dump(config, sort_keys=False))
            meta = {"fingerprint": fp, "chunk_size": chunk_size, "axes": list(spec.names),
                    "shape": list(spec.shape), "versions": versions or {}}
            atomic_write(meta_path, json.dumps(meta, indent=2))
        return cls(path, spec, chunk_size)

    @staticmethod
    def _create_arrays(path: str, spec: SweepSpec, chunk_size: int) -> None:
        import zarr
        g = zarr.open_group(os.path.join(path, "results.zarr"), mode="w")
        for f in FIELDS:
            fill = np.nan if f in FLOAT_FIELDS else -1
            g.create_array(f, shape=(spec.size,), chunks=(chunk_size,), dtype="f8" if f in FLOAT_FIELDS else "i8",
                           fill_value=fill)
        for name, vals in zip(spec.names, spec.values):
            a = g.create_array(f"axis_{name}", shape=(len(vals),), chunks=(max(1, len(vals)),), dtype="f8")
            a[:] = np.asarray(vals)

    def finished(self) -> set[int]:
        """Indices of the chunks whose data are complete."""
        d = os.path.join(self.path, "done")
        return {int(n[:-5]) for n in os.listdir(d) if n.endswith(".done")}

    def write_chunk(self, index: int, rows: list[dict]) -> None:
        """Store chunk ``index`` (its rows in point order), then mark it finished."""
        start = index * self.chunk_size
        for f in FIELDS:
            self.group[f][start:start + len(rows)] = np.asarray([r[f] for r in rows])
        atomic_write(os.path.join(self.path, "done", f"{index}.done"), "")

    def arrays(self) -> dict:
        """``{field: array of the sweep's shape}`` as stored."""
        return {f: np.asarray(self.group[f][:]).reshape(self.spec.shape) for f in FIELDS}

    def dataset(self):
        """The results as an xarray Dataset: dims = swept parameters, one variable per field."""
        import xarray as xr
        coords = {n: np.asarray(v) for n, v in zip(self.spec.names, self.spec.values)}
        data = {f: (self.spec.names, v) for f, v in self.arrays().items()}
        with open(os.path.join(self.path, "config.yaml"), encoding="utf-8") as fh:
            cfg = fh.read()
        from .caging import VERDICTS
        return xr.Dataset(data, coords=coords, attrs={"config": cfg, "verdicts": list(VERDICTS),
                                                      "conditions": "1 true, 0 false, -1 unknown"})

    def write_summary(self, summary: dict) -> None:
        atomic_write(os.path.join(self.path, "summary.json"), json.dumps(summary, indent=2))


def load(path: str):
    """Reopen a results directory: ``(scene, spec, store)`` from its resolved ``config.yaml`` and
    ``store.json``; a directory that is not one is a :class:`StoreError`."""
    from .config import load_sweep
    meta_path = os.path.join(path, "store.json")
    if not os.path.isfile(meta_path) or not os.path.isfile(os.path.join(path, "config.yaml")):
        raise StoreError(f"{path}: not a cagejax results directory (no store.json / config.yaml); "
                         "give the --out directory of cagejax sweep or run")
    with open(meta_path, encoding="utf-8") as f:
        meta = json.load(f)
    scene, spec, _ = load_sweep(os.path.join(path, "config.yaml"))
    store = SweepStore(path, spec, int(meta["chunk_size"]))
    missing = [f for f in FIELDS if f not in store.group]
    if missing:
        raise StoreError(f"{path}: written by an older cagejax (no {', '.join(missing)}); run the sweep again "
                         "with --overwrite")
    return scene, spec, store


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
