"""The GGEM split of Stokes flow (Hernández-Ortiz, de Pablo & Graham 2007; DESIGN §5).

* :mod:`.kernels` — the modified Gaussian, the local/global/Oseen kernels, their
  direct sums, Blake's wall solution (one copy of each formula);
* :mod:`.hybrid` — :class:`GGEMSolver`: point forces in a meshed domain (the FE
  global part with the wall data) or in free space;
* :mod:`.surface` — :class:`SurfaceGGEM`: a load on a capsule surface, with the
  singular single layer as its local part;
* :mod:`.parameters` — α and the cut-off from the measured mesh size.
"""

from .hybrid import GGEMParts, GGEMSolver
from .kernels import (
    H_ALPHA_RULE,
    apply_global,
    apply_local,
    apply_oseen,
    blake_velocity,
    default_alpha,
    default_cutoff,
    gaussian,
    global_free_velocity,
    global_kernel,
    local_kernel,
    local_velocity,
    neighbour_pairs,
    oseen_kernel,
    oseen_velocity,
)
from .parameters import MESH_CUTOFF, LocalAlpha, ggem_parameters, median_edge_length
from .surface import NEAR_WALL_SPACINGS, SurfaceGGEM

__all__ = [
    "GGEMParts", "GGEMSolver", "H_ALPHA_RULE", "LocalAlpha", "MESH_CUTOFF", "NEAR_WALL_SPACINGS",
    "SurfaceGGEM", "apply_global", "apply_local", "apply_oseen", "blake_velocity",
    "default_alpha", "default_cutoff", "gaussian", "ggem_parameters", "global_free_velocity",
    "global_kernel", "local_kernel", "local_velocity", "median_edge_length", "neighbour_pairs",
    "oseen_kernel", "oseen_velocity",
]
