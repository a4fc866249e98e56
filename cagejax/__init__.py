"""cagejax: certified caging-based grasping (Egawa & Maeda) for any shape, in JAX."""

from .caging import CageResult, GridSpec, Scene, check, check_many

__version__ = "0.1.0"
__all__ = ["check", "check_many", "Scene", "GridSpec", "CageResult", "__version__"]
