"""On-disk cache of built meshes, keyed by a hash of the builder and its parameters."""

from __future__ import annotations

import hashlib
import inspect
import json
import os
from pathlib import Path

import numpy as np

from .mesh import DomainMesh

#: Bump whenever a builder would produce a different mesh for the same
#: parameters (geometry code, size fields, gmsh options): old entries then miss.
GEOMETRY_VERSION = 3  # 2: device meshes mirrored about y = 0; 3: h_edge's field local

# Entries of DomainMesh.params that record, but are not, builder arguments.
_RECORDED_ONLY = {"builder", "size_growth"}
# Arguments that do not change the mesh.
_NOT_IN_KEY = {"verbose", "write_msh"}


def _builders() -> dict:
    from .box import build_box, build_duct
    from .device import build_device
    from .user_mesh import load_mesh_file

    return {"device": build_device, "duct": build_duct, "box": build_box, "file": load_mesh_file}


def default_cache_dir() -> Path:
    """``$CAPSORT_CACHE`` if set, else ``~/.cache/capsort/meshes``."""
    env = os.environ.get("CAPSORT_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "capsort" / "meshes"


def _plain(value):
    """JSON-ready copy: tuples and arrays become lists, numpy scalars Python numbers."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def _numbers_as_floats(value):
    """2 and 2.0 build the same mesh, so they must give the same key."""
    if isinstance(value, dict):
        return {k: _numbers_as_floats(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers_as_floats(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _bound_params(builder_name: str, params: dict) -> tuple:
    builders = _builders()
    if builder_name not in builders:
        raise ValueError(
            f"unknown mesh builder {builder_name!r} (expected one of {', '.join(builders)})"
        )
    fn = builders[builder_name]
    params = dict(params)
    recorded = params.pop("builder", builder_name)
    if recorded != builder_name:
        raise ValueError(f"params were recorded by builder {recorded!r}, not {builder_name!r}")
    for key in _RECORDED_ONLY:
        params.pop(key, None)
    sig = inspect.signature(fn)
    unknown = sorted(set(params) - set(sig.parameters))
    if unknown:
        raise ValueError(f"unknown parameter {unknown[0]!r} for mesh builder {builder_name!r}")
    try:
        bound = sig.bind(**params)
    except TypeError as exc:
        raise ValueError(f"mesh builder {builder_name!r}: {exc}") from None
    bound.apply_defaults()  # {} and explicit defaults give the same key
    return fn, dict(bound.arguments)


def cache_key(builder_name: str, params: dict) -> str:
    """SHA-256 hex digest of the builder name, its full parameters and the code version.

    Defaults are filled in first, so omitted and explicit default values give
    the same key. For ``"file"`` the key also covers the file's contents.
    """
    _, full = _bound_params(builder_name, params)
    keyed = {k: _numbers_as_floats(_plain(v)) for k, v in full.items() if k not in _NOT_IN_KEY}
    if builder_name == "file":
        path = os.path.abspath(os.fspath(full["path"]))
        keyed["path"] = path
        try:
            keyed["sha256"] = hashlib.sha256(Path(path).read_bytes()).hexdigest()
        except OSError:
            keyed["sha256"] = None  # load_mesh_file reports the missing file
    blob = json.dumps(
        {"builder": builder_name, "params": keyed, "version": GEOMETRY_VERSION},
        sort_keys=True, separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode()).hexdigest()


def cached_mesh(builder_name: str, params: dict, cache_dir=None) -> DomainMesh:
    """Build a mesh, or load it if the same build was cached before.

    Parameters
    ----------
    builder_name : {"device", "duct", "box", "file"}
        :func:`build_device`, :func:`build_duct`, :func:`build_box` or
        :func:`load_mesh_file`.
    params : dict
        Keyword arguments of that builder (``build_box`` takes ``lower`` and
        ``upper`` here too; ``file`` takes ``path``). A mesh's own ``params``
        may be passed back as they are.
    cache_dir : str or os.PathLike, optional
        Directory of the ``<key>.npz`` files; default :func:`default_cache_dir`.

    Returns
    -------
    DomainMesh
        Identical (array for array) to the first build with these parameters.
        A corrupt cache entry is rebuilt; entries are written atomically.
    """
    fn, full = _bound_params(builder_name, params)
    key = cache_key(builder_name, params)
    directory = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = directory / f"{builder_name}-{key}.npz"
    if path.exists():
        try:
            return DomainMesh.load(path)
        except Exception:  # truncated or foreign file: rebuild below
            pass
    mesh = fn(**full)
    # Round-trip params through JSON so a fresh build equals a cached load.
    mesh.params = json.loads(json.dumps(_plain(mesh.params)))
    directory.mkdir(parents=True, exist_ok=True)
    mesh.save(path)
    return mesh
