"""Configuration-space machinery: grids, certified clearance bounds, bottleneck fills."""

from .grid import Grid
from .topology import bottleneck_fill

__all__ = ["Grid", "bottleneck_fill"]
