"""The hand contract.

A hand family is a frozen dataclass registered as a pytree. Float parameters are array leaves (so a
sweep can ``vmap`` over them); structural ones (counts) are static metadata. It provides
``rigid_parts()`` and ``soft_parts()`` as :class:`~cagejax.geometry.Parts` in the hand frame, both
traceable, and ``check(prefix)`` for constraints between parameters.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ..geometry import Parts
from ..spec import Param, coerce_params

SCALAR_KINDS = ("length", "nonneg_length", "angle", "number")   # Param kinds that hold one float


def pytree_hand(static: tuple[str, ...] = ()):
    """Decorator: frozen dataclass, fields in ``static`` are metadata, the others array leaves."""
    def wrap(cls):
        cls = dataclasses.dataclass(frozen=True)(cls)
        names = [f.name for f in dataclasses.fields(cls)]
        return jax.tree_util.register_dataclass(
            cls, data_fields=[n for n in names if n not in static], meta_fields=list(static))
    return wrap


class Hand:
    name: ClassVar[str]
    PARAMS: ClassVar[Mapping[str, Param]]
    STATIC: ClassVar[tuple[str, ...]] = ()
    SOFT_THICKNESS: ClassVar[str | None] = None   # the soft parts' thickness parameter, if any

    @classmethod
    def from_params(cls, params: Mapping | None, prefix: str = "") -> "Hand":
        """Checked construction from a config mapping; errors name ``prefix + key``."""
        values = coerce_params(cls.PARAMS, params, prefix)
        hand = cls.build(**values)
        hand.check(prefix)
        return hand

    @classmethod
    def build(cls, **values) -> "Hand":
        kw = {k: (v if k in cls.STATIC else jnp.float32(v)) for k, v in values.items()}
        return cls(**kw)

    def check(self, prefix: str = "") -> None:
        """Raise ParamError for inconsistent parameter combinations (host-side)."""

    def rigid_parts(self) -> Parts:
        raise NotImplementedError

    def soft_parts(self) -> Parts:
        raise NotImplementedError

    def value(self, name: str) -> float:
        """Parameter ``name`` as a plain float, as the user wrote it (the shortest decimal that
        round-trips the stored float32, so 0.03 reads 0.03, not 0.029999999329447746)."""
        return float(str(np.float32(getattr(self, name))))

    def sweepable_paths(self) -> list[str]:
        """The names a ``sweep:`` key may take for this hand: its scalar parameters (every parameter
        but counts). Families whose parameters are not all scalars (``primitives``) list the dotted
        path of each number instead."""
        return [k for k, p in self.PARAMS.items() if p.kind in SCALAR_KINDS]

    def sweep_unit(self, path: str) -> str:
        """Unit of the sweepable parameter ``path``: ``"m"``, ``"rad"``, or ``""`` where it has none."""
        kind = self.PARAMS[path].kind if path in self.PARAMS else None
        return {"length": "m", "nonneg_length": "m", "angle": "rad"}.get(kind, "")

    def params(self) -> dict:
        return {f.name: (getattr(self, f.name) if f.name in self.STATIC else self.value(f.name))
                for f in dataclasses.fields(self)}
