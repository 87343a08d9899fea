"""A capsule carried through a meshed domain (device, duct, user mesh): the coupled run.

Velocity of the membrane nodes ``x_i`` (units: lengths ``a``, velocity ``U``,
time ``a/U``; ``Ca = μU/Gs``, tractions ``f`` in ``Gs/a``)::

    u(x_i) = u∞(x_i) + (1/Ca) [ SL[f](x_i) − Σ_j G_g(x_i − y_j)·F_j + u_g(x_i) ]

- ``SL[f]`` is the free-space single layer with the singular (rotated-pole)
  quadrature: the Oseen part of the capsule's own flow;
- ``Σ_j G_g·F_j`` (``F_j = f_j w_j``, the surface quadrature nodes as point
  forces) is the smooth free-space global part of the GGEM split, so that the
  bracket's first two terms are the *local* velocity ``u_l`` (DESIGN.md §5);
- ``u_g`` is the FE solution with body force ``Σ_j F_j g(x − y_j)`` and
  ``u_g = −u_l`` on walls and the inlet (:class:`capsort.solvers.hybrid.GGEMSolver`).

In free space ``u_g`` equals the subtracted quadrature sum up to the FE error,
so the total tends to the exact single layer whatever the quadrature: the split
only adds the (smooth) wall correction.  ``u∞`` is the undisturbed device flow,
solved once per mesh and cached.

The state integrated in time is the degree-``p`` coefficient set of the node
positions, as in :mod:`capsort.shear` (nodal advection + projection on degree ``p``).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from .geometry.surface import CapsuleSurface
from .solvers.ggem import default_alpha, global_free_velocity
from .stepping import NumericalTrouble

log = logging.getLogger("capsort")


class BoundedVelocity:
    """Membrane-node velocity in a meshed domain (see the module docstring).

    Parameters
    ----------
    flow : object
        Undisturbed flow with ``evaluate(points (n, 3)) -> (values, inside)``.
    ggem : capsort.solvers.hybrid.GGEMSolver
        Hybrid solver on the same mesh (its operator is reused for every call).
    single_layer : capsort.solvers.single_layer.SingleLayer
        Singular quadrature of the capsule's degree.
    Ca : float
        Capillary number ``μU/Gs``.
    """

    def __init__(self, flow, ggem, single_layer, Ca: float):
        self.flow = flow
        self.ggem = ggem
        self.sl = single_layer
        self.Ca = float(Ca)
        self.timings = {"single_layer": 0.0, "global_free": 0.0, "ggem": 0.0,
                        "undisturbed": 0.0}
        self.calls = 0
        self.last_parts = None

    def __call__(self, surf: CapsuleSurface, traction: np.ndarray) -> np.ndarray:
        """Node velocities ``(3, ntheta, nphi)``; raises NumericalTrouble off the mesh."""
        self.calls += 1
        shape = surf.grid.shape
        X = surf.points()
        t0 = time.perf_counter()
        u_sl = self.sl.on_surface(surf, traction).reshape(3, -1).T
        t1 = time.perf_counter()
        F = (traction * surf.weights()).reshape(3, -1).T
        u_gf = global_free_velocity(X, F, X, self.ggem.alpha)
        t2 = time.perf_counter()
        parts = self.ggem.parts(X, F, X, include_self=False)
        t3 = time.perf_counter()
        u_inf, inside = self.flow.evaluate(X)
        t4 = time.perf_counter()
        self.timings["single_layer"] += t1 - t0
        self.timings["global_free"] += t2 - t1
        self.timings["ggem"] += t3 - t2
        self.timings["undisturbed"] += t4 - t3
        for k, v in parts.timings.items():
            self.timings[f"ggem.{k}"] = self.timings.get(f"ggem.{k}", 0.0) + v
        self.last_parts = parts
        out = ~(inside & parts.inside)
        if np.any(out):
            k = int(np.argmax(out))
            raise NumericalTrouble(
                f"{int(out.sum())} membrane node(s) left the fluid domain (crossed a wall), "
                f"first at {np.round(X[k], 3).tolist()}", 0.0, None)
        u = u_inf + (u_sl - u_gf + parts.global_) / self.Ca
        return u.T.reshape(shape)


def ggem_parameters(mesh_params: dict, alpha: float | None, cutoff: float | None):
    """GGEM ``α`` from the refined mesh size (rule ``h = 1/(√2 α)``) and the cut-off ``4/α``."""
    h = mesh_params.get("h_min") or mesh_params.get("h") or mesh_params.get("h_max")
    a = float(alpha) if alpha is not None else default_alpha(float(h))
    return a, (float(cutoff) if cutoff is not None else 4.0 / a)
