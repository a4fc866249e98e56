"""The 3D hand contract: the 2D one (:mod:`cagejax.hands.base`) with :class:`~cagejax.geometry.parts3d.Parts3D`.

A 3D hand family is a frozen dataclass registered as a pytree. Float parameters (and fixed-length lists
of floats, such as a finger's three link lengths) are array leaves, so a sweep can ``vmap`` over them;
structural ones (counts) are static metadata. It provides ``rigid_parts()`` and ``soft_parts()`` as
:class:`Parts3D` in the hand frame, both traceable, and ``check(prefix)`` for constraints between
parameters (host side, raising :class:`~cagejax.spec.ParamError` naming the key).
"""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..geometry.parts3d import Parts3D
from ..hands.base import Hand, pytree_hand
from ..shapes3d.base import LengthsParam

__all__ = ["Hand3D", "LengthsParam", "pytree_hand"]


class Hand3D(Hand):
    """The 2D :class:`~cagejax.hands.base.Hand` contract (construction, checks, sweepable paths,
    units, ``params()``) with :class:`Parts3D` parts and list parameters (a finger's link lengths)."""
    DIMENSION: ClassVar[int] = 3                  # hand frames are (x, y, z); 2D hands have none

    @classmethod
    def build(cls, **values) -> "Hand3D":
        """Unchecked construction: static fields as given, the others as float32 arrays (traceable:
        values may be tracers; a list parameter becomes a vector)."""
        kw = {k: (v if k in cls.STATIC else jnp.asarray(v, jnp.float32)) for k, v in values.items()}
        return cls(**kw)

    def rigid_parts(self) -> Parts3D:
        raise NotImplementedError

    def soft_parts(self) -> Parts3D:
        raise NotImplementedError

    def value(self, name: str):
        """Parameter ``name`` as the user wrote it: a float (the shortest decimal that round-trips the
        stored float32), or a list of them for a list parameter."""
        v = np.asarray(getattr(self, name))
        return [float(str(np.float32(x))) for x in v.ravel()] if v.ndim else Hand.value(self, name)
