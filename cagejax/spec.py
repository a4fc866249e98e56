"""Typed parameter specifications shared by shapes, hands and the config loader.

A family declares ``PARAMS = {name: Param(kind, default, doc)}``; :func:`coerce_params` turns a user's
mapping into checked Python values or raises :class:`ParamError` naming the key, the value and what is
allowed. Kinds: ``length`` (> 0 m), ``nonneg_length`` (>= 0 m), ``angle`` (rad), ``count`` (int >= 1),
``points`` (list of [x, y] in m), ``number`` (any finite float).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping


class ParamError(ValueError):
    """A bad value for one key: ``key`` (dotted, relative), ``value`` and ``allowed`` (text)."""

    def __init__(self, key: str, value: Any, allowed: str):
        self.key, self.value, self.allowed = key, value, allowed
        super().__init__(f"{key} = {value!r}: {allowed}")


_REQUIRED = object()


@dataclasses.dataclass(frozen=True)
class Param:
    kind: str
    default: Any = _REQUIRED
    doc: str = ""
    minimum: int = 1  # for counts

    @property
    def required(self) -> bool:
        return self.default is _REQUIRED

    def coerce(self, key: str, value: Any) -> Any:
        if self.kind == "count":
            if isinstance(value, bool) or not isinstance(value, int) or value < self.minimum:
                raise ParamError(key, value, f"must be an integer >= {self.minimum}")
            return value
        if self.kind == "points":
            ok = isinstance(value, (list, tuple)) and all(
                isinstance(p, (list, tuple)) and len(p) == 2 and all(_is_number(c) for c in p) for p in value)
            if not ok or len(value) < 3:
                raise ParamError(key, value, "must be a list of at least 3 [x, y] points in metres")
            return [[float(c) for c in p] for p in value]
        if not _is_number(value):
            raise ParamError(key, value, f"must be a number ({_KIND_TEXT[self.kind]})")
        value = float(value)
        if self.kind == "length" and not value > 0:
            raise ParamError(key, value, "must be a positive length in metres")
        if self.kind == "nonneg_length" and not value >= 0:
            raise ParamError(key, value, "must be a length >= 0 in metres")
        return value


_KIND_TEXT = {"length": "a positive length in metres", "nonneg_length": "a length >= 0 in metres",
              "angle": "an angle in radians", "number": "a finite number"}


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def coerce_params(specs: Mapping[str, Param], given: Mapping[str, Any] | None, prefix: str = "") -> dict:
    """Checked parameter values: unknown keys, missing required keys and bad values raise ParamError."""
    given = dict(given or {})
    allowed = ", ".join(specs)
    out = {}
    for key in given:
        if key not in specs:
            raise ParamError(prefix + key, given[key], f"unknown parameter; allowed: {allowed}")
    for key, spec in specs.items():
        if key in given:
            out[key] = spec.coerce(prefix + key, given[key])
        elif spec.required:
            raise ParamError(prefix + key, None, f"is required ({spec.doc or spec.kind})")
        elif spec.default is not None:
            out[key] = spec.default
        else:
            out[key] = None
    return out

