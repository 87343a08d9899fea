"""Public mesh builders: every function that produces a :class:`DomainMesh`.

All lengths are in units of the capsule radius ``a``. Each builder returns
linear, positively oriented tetrahedra with the boundary groups ``inlet``,
``outlet`` and ``wall``; the meshes are deterministic for given parameters
(gmsh runs single-threaded with a fixed seed).
"""

from __future__ import annotations

from .box import FACE_NAMES, SIZE_GROWTH, build_box, build_duct
from .cache import GEOMETRY_VERSION, cache_key, cached_mesh, default_cache_dir
from .device import build_device, device_volume
from .mesh import DomainMesh
from .outline import device_outline
from .user_mesh import load_mesh_file

__all__ = [
    "DomainMesh",
    "FACE_NAMES",
    "GEOMETRY_VERSION",
    "SIZE_GROWTH",
    "build_box",
    "build_device",
    "build_duct",
    "cache_key",
    "cached_mesh",
    "default_cache_dir",
    "device_outline",
    "device_volume",
    "load_mesh_file",
]
