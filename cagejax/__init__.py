"""cagejax: certified caging-based grasping (Egawa & Maeda) for any shape, in JAX.

``check`` / ``check_many`` decide one configuration / a batch; ``sweep`` maps a hand-parameter region;
``verify`` simulates configurations in MuJoCo; ``refine`` polishes a grasp's continuous parameters
with optax; ``minimum_soft_thickness`` finds the thinnest pads that still grasp; ``load`` reads a
results directory of ``cagejax sweep`` / ``run`` as an xarray Dataset. ``verify`` imports MuJoCo when
first called. The modules behind ``sweep`` and ``refine`` are :mod:`cagejax.sweeps` and
:mod:`cagejax.refinement`.
"""

from .caging import CageResult, GridSpec, Scene, check, check_many
from .refinement import refine
from .robustness import minimum_soft_thickness
from .sweeps import sweep

__version__ = "0.1.0"


def verify(scenes, spec=None, on_chunk=None):
    """Physics verification of ``scenes`` (see :func:`cagejax.sim.verify`); ``spec``: a
    :class:`cagejax.sim.VerifySpec` (default: the protocol's defaults)."""
    from . import sim
    return sim.verify(list(scenes), spec if spec is not None else sim.VerifySpec(), on_chunk)


def load(path):
    """The sweep in results directory ``path`` (the ``--out`` of ``cagejax sweep`` / ``run``) as an
    :class:`xarray.Dataset`: dims = the swept parameters in config order, their values (m or rad) as
    coordinates, one variable per stored field; verdict codes index ``ds.attrs["verdicts"]``. The
    same store opens with plain xarray: ``xarray.open_zarr(path + "/results.zarr")``. See
    :func:`cagejax.store.open_dataset`."""
    from .store import open_dataset
    return open_dataset(path)


__all__ = ["check", "check_many", "sweep", "verify", "load", "refine", "minimum_soft_thickness", "Scene", "GridSpec",
           "CageResult", "__version__"]
