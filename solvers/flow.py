"""The undisturbed flow through a device or duct, cached, and its ParaView output.

The inlet gets the analytic fully developed profile of its own cross-section
(found from the bounding box of the ``inlet`` triangles, which must be a plane
``x = const``): the rectangular-duct series of :mod:`.duct_profile` for confined
meshes, plane Poiseuille (parabolic across y, uniform in z) for z-periodic ones.
The profile is scaled to the requested mean velocity and points into the domain
(+x when the inlet is the face of smallest x).  Walls are no-slip, which wins on
inlet/wall edges; the outlet is traction free.

The solution is cached as ``.npz`` in ``$CAPSORT_CACHE`` (default
``~/.cache/capsort``), sub-folder ``flows``, keyed by a hash of the mesh
parameters and size, the inlet parameters and the operator's formulation.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .duct_profile import plane_poiseuille_profile, rectangular_duct_profile
from .stokes import StokesOperator, StokesSolution

__all__ = ["FlowField", "undisturbed_flow", "inlet_dirichlet", "write_flow_vtu", "cache_dir"]

log = logging.getLogger(__name__)

#: Bumped when the meaning of a cached flow changes.
CACHE_VERSION = 1


@dataclass
class FlowField:
    """A solved flow on one operator's mesh.

    Attributes
    ----------
    solution : StokesSolution
    op : StokesOperator
    inlet : dict
        Inlet cross-section and profile parameters (``kind``, ``x``, ``y0``,
        ``z0``, ``width``, ``height``, ``mean_velocity``).
    """

    solution: StokesSolution
    op: StokesOperator
    inlet: dict

    def evaluate(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Velocity ``(n, 3)`` at points ``(n, 3)`` and the inside flags (NaN outside)."""
        return self.op.evaluate(self.solution.u, points)

    @property
    def u(self) -> np.ndarray:
        return self.solution.u

    @property
    def p(self) -> np.ndarray:
        return self.solution.p


def cache_dir() -> Path:
    """Folder of cached flows: ``$CAPSORT_CACHE/flows`` or ``~/.cache/capsort/flows``."""
    root = os.environ.get("CAPSORT_CACHE") or os.path.join(os.path.expanduser("~"), ".cache",
                                                           "capsort")
    return Path(root) / "flows"


def inlet_geometry(op: StokesOperator, mean_velocity: float = 1.0) -> dict:
    """Cross-section of the inlet: plane position, centre, width (y), height (z)."""
    tri = op.domain.boundaries.get("inlet")
    if tri is None or len(tri) == 0:
        raise ValueError("the mesh has no inlet group")
    pts = op.domain.points[np.unique(tri)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    if span[0] > 1e-9 * max(span[1], span[2]):
        raise ValueError("the inlet must be a plane x = const (normal along x)")
    x_all = op.domain.points[:, 0]
    direction = 1.0 if lo[0] <= x_all.min() + 1e-9 * np.ptp(x_all) else -1.0
    return {
        "kind": "plane_poiseuille" if op.periodic else "rectangular",
        "x": float(lo[0]), "y0": float(0.5 * (lo[1] + hi[1])), "z0": float(0.5 * (lo[2] + hi[2])),
        "width": float(span[1]), "height": float(span[2]), "direction": direction,
        "mean_velocity": float(mean_velocity),
    }


def inlet_dirichlet(op: StokesOperator, inlet: dict) -> np.ndarray:
    """Full-length Dirichlet vector: the inlet profile on inlet DOFs, zero elsewhere."""
    g = np.zeros(op.n_u)
    dofs = op.boundary_dofs("inlet")
    dofs = dofs[op.dof_component[dofs] == 0]
    y = op.dof_points[1, dofs] - inlet["y0"]
    z = op.dof_points[2, dofs] - inlet["z0"]
    if inlet["kind"] == "plane_poiseuille":
        prof = plane_poiseuille_profile(y, inlet["width"], inlet["mean_velocity"])
    else:
        prof = rectangular_duct_profile(y, z, inlet["width"], inlet["height"],
                                        inlet["mean_velocity"])
    g[dofs] = inlet["direction"] * prof
    g[op.boundary_dofs("wall")] = 0.0  # no-slip wins on the inlet rim
    return g


def _cache_key(op: StokesOperator, inlet: dict) -> str:
    d = op.domain
    blob = json.dumps({
        "v": CACHE_VERSION, "params": d.params, "n_points": d.n_points, "n_tets": d.n_tets,
        "inlet": inlet, "mu": op.viscosity, "form": op.viscous_form, "element": "P2P1",
    }, sort_keys=True, default=str)
    h = hashlib.sha1(blob.encode())
    if not d.params:  # no parameters to trust: hash the geometry itself
        h.update(np.ascontiguousarray(d.points).tobytes())
        h.update(np.ascontiguousarray(d.tets).tobytes())
    return h.hexdigest()[:20]


def undisturbed_flow(op: StokesOperator, mesh=None, mean_velocity: float = 1.0,
                     use_cache: bool = True) -> FlowField:
    """Solve (or load) the flow with the analytic inlet profile.

    Parameters
    ----------
    op : StokesOperator
        Operator of the mesh.
    mesh : DomainMesh, optional
        The mesh ``op`` was built on (default ``op.domain``); kept for the
        documented call ``undisturbed_flow(op, mesh)``.
    mean_velocity : float
        Mean inlet velocity ``U`` (1 in the project's units).
    use_cache : bool
        Read and write the on-disk cache.

    Returns
    -------
    FlowField
    """
    if mesh is not None and mesh is not op.domain:
        raise ValueError("mesh is not the mesh of op")
    inlet = inlet_geometry(op, mean_velocity)
    path = cache_dir() / f"{_cache_key(op, inlet)}.npz"
    if use_cache and path.exists():
        with np.load(path) as z:
            if z["u"].shape == (op.n_u,) and z["p"].shape == (op.n_p,):
                sol = StokesSolution(u=z["u"], p=z["p"], iterations=0,
                                     residual=float(z["residual"]), time_s=0.0, method="cache")
                log.info("undisturbed flow loaded from %s", path)
                return FlowField(sol, op, inlet)
    sol = op.solve(dirichlet=inlet_dirichlet(op, inlet))
    if use_cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez(tmp, u=sol.u, p=sol.p, residual=sol.residual)
        os.replace(tmp, path)
    return FlowField(sol, op, inlet)


def write_flow_vtu(path, op: StokesOperator, solution) -> None:
    """Write velocity and pressure at the mesh vertices as a ``.vtu`` for ParaView.

    Parameters
    ----------
    path : str or Path
        Output file (``.vtu``).
    op : StokesOperator
    solution : StokesSolution or FlowField
        Velocity: the P2 nodal values at the vertices (edge values are dropped);
        pressure: the P1 nodal values.
    """
    import meshio

    if isinstance(solution, FlowField):
        solution = solution.solution
    vel = np.stack([solution.u[op.basis_u.nodal_dofs[c]] for c in range(3)], axis=1)
    m = meshio.Mesh(op.mesh.p.T, [("tetra", op.mesh.t.T)],
                    point_data={"velocity": vel, "pressure": np.asarray(solution.p)})
    path = str(path)
    tmp = path + ".tmp.vtu"
    m.write(tmp)
    os.replace(tmp, path)
