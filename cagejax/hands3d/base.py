"""The 3D hand contract: the 2D one (:mod:`cagejax.hands.base`) with :class:`~cagejax.geometry.parts3d.Parts3D`.

A 3D hand family is a frozen dataclass registered as a pytree. Float parameters (and fixed-length lists
of floats, such as a finger's three link lengths) are array leaves, so a sweep can ``vmap`` over them;
structural ones (counts) are static metadata. It provides ``rigid_parts()`` and ``soft_parts()`` as
:class:`Parts3D` in the hand frame, both traceable, and ``check(prefix)`` for constraints between
parameters (host side, raising :class:`~cagejax.spec.ParamError` naming the key).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Mapping

import jax.numpy as jnp
import numpy as np

from ..geometry.parts3d import Parts3D
from ..hands.base import pytree_hand
from ..shapes3d.base import LengthsParam
from ..spec import Param, coerce_params

__all__ = ["Hand3D", "LengthsParam", "pytree_hand"]


def _shortest(x) -> float:
    """A float32 as the shortest decimal that round-trips it (0.03 reads 0.03)."""
    return float(str(np.float32(x)))


class Hand3D:
    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]]
    STATIC: ClassVar[tuple[str, ...]] = ()
    SOFT_THICKNESS: ClassVar[str | None] = None   # the soft parts' size parameter, if any
    DIMENSION: ClassVar[int] = 3                  # hand frames are (x, y, z); 2D hands have none

    @classmethod
    def from_params(cls, params: Mapping | None, prefix: str = "") -> "Hand3D":
        """Checked construction from a config mapping; errors name ``prefix + key``."""
        values = coerce_params(cls.PARAMS, params, prefix)
        hand = cls.build(**values)
        hand.check(prefix)
        return hand

    @classmethod
    def build(cls, **values) -> "Hand3D":
        """Unchecked construction: static fields as given, the others as float32 arrays (traceable:
        values may be tracers)."""
        kw = {k: (v if k in cls.STATIC else jnp.asarray(v, jnp.float32)) for k, v in values.items()}
        return cls(**kw)

    def check(self, prefix: str = "") -> None:
        """Raise ParamError for inconsistent parameter combinations (host side)."""

    def rigid_parts(self) -> Parts3D:
        raise NotImplementedError

    def soft_parts(self) -> Parts3D:
        raise NotImplementedError

    def value(self, name: str):
        """Parameter ``name`` as the user wrote it: a float (the shortest decimal that round-trips the
        stored float32), or a list of them for a list parameter."""
        v = np.asarray(getattr(self, name))
        return [_shortest(x) for x in v.ravel()] if v.ndim else _shortest(v)

    def sweepable_paths(self) -> list[str]:
        """The parameters a sweep may vary: every scalar (length or angle) one."""
        return [k for k, p in self.PARAMS.items() if p.kind in ("length", "nonneg_length", "angle", "number")]

    def params(self) -> dict:
        return {f.name: (getattr(self, f.name) if f.name in self.STATIC else self.value(f.name))
                for f in dataclasses.fields(self)}
