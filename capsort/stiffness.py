"""The stiffness of a capsule's membrane: the spectral-radius bound RKC2 sizes its stages by.

The stiff part of the right-hand side is the single layer applied to the
membrane load, ``F(y) = P[SL(f(y))] / Ca`` (``P`` the projection on degree
``p``).  Its Jacobian's spectral radius is estimated by the nonlinear power
method (:func:`capsort.schemes.power_spectral_radius`) on the *free-space*
single layer: a few milliseconds per product instead of a full GGEM
evaluation; walls only lower the mobility of the fast, short-wavelength modes
that set the radius, and bending enters through the load.  Measured: 0.90 p/Ca
at the sphere for p = 10, 0.98 p/Ca for p = 16 (neo-Hookean, Cb = 0.01).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from .schemes import power_spectral_radius

__all__ = ["MembraneStiffness", "choose_time_scheme", "BS23_STABILITY", "ACCURATE_STEP",
           "RKC2_BELOW"]

log = logging.getLogger("capsort")

#: Where BS23's stability region meets the negative real axis: its stable step is
#: ``BS23_STABILITY / ρ``.
BS23_STABILITY = 2.51
#: The step an error-controlled scheme takes for accuracy at the default tolerances
#: (flow times): RKC2's median step along the stiff capsule's inlet duct (0.10;
#: `benchmarks/results/multirate.md`, `B2`) and the floppy capsule's BS23 step
#: (0.078, at its stability limit: `benchmarks/results/time_schemes.md`).
ACCURATE_STEP = 0.1
#: RKC2 pays where BS23's stable step is below this fraction of the accurate one.
#: Per flow time BS23 pinned at its limit takes ``3 ρ / 2.51`` right-hand sides
#: and RKC2 ``(2 + √(1.54 ρ h)) / h``; at ``h = 0.1`` they cross at ``ρ ≈ 40``,
#: a stable step of 0.063.  Measured on either side: Ca 0.05 (``ρ`` 180–220)
#: 2.0–2.6× fewer with RKC2, Ca 0.3 at degree 10 (``ρ`` ≈ 32) 1.4× more.
RKC2_BELOW = 0.6


class MembraneStiffness:
    """Spectral radius of the membrane's relaxation (units: 1 / time), re-estimated now and then.

    The estimate is redone every ``every`` calls (warm-started from the last
    eigenvector) and multiplied by ``margin``: the power method approaches the
    radius from below.  An underestimate shows as a large error estimate; the
    step controller then rejects and shrinks the step.

    Parameters
    ----------
    problem : capsort.capsule.CapsuleProblem
        Its membrane, grid and surfaces.
    single_layer : capsort.solvers.single_layer.SingleLayer
    Ca : float
    every : int
    margin : float
    """

    def __init__(self, problem, single_layer, Ca: float, every: int = 10, margin: float = 1.2):
        self.problem, self.sl, self.Ca = problem, single_layer, float(Ca)
        self.every, self.margin = int(every), float(margin)
        self.calls = 0
        self.rho = None
        self.history: list[float] = []
        self.seconds = 0.0
        self._v = None

    def free_rhs(self, t: float, coeffs: np.ndarray) -> np.ndarray:
        """Membrane-driven coefficient velocity in free space (no walls, no flow)."""
        prob = self.problem
        surf = prob.surface(coeffs)
        u = self.sl.on_surface(surf, prob.membrane.load(surf)) / self.Ca
        return prob.grid.analysis(np.asarray(u).reshape(surf.grid.shape), prob.nthreads)

    def __call__(self, t: float, coeffs: np.ndarray) -> float:
        if self.rho is None or self.calls % self.every == 0:
            t0 = time.perf_counter()
            rho, self._v = power_spectral_radius(self.free_rhs, t, coeffs, v=self._v)
            self.rho = self.margin * rho
            self.history.append(self.rho)
            self.seconds += time.perf_counter() - t0
        self.calls += 1
        return self.rho


def choose_time_scheme(stiffness: MembraneStiffness, coeffs: np.ndarray,
                       dt_max: float = np.inf) -> str:
    """``numerics.time_scheme: auto``: ``"rkc2"`` or ``"bs23"`` from the membrane's stiffness.

    ``ρ`` (the spectral-radius bound of ``stiffness`` at the initial state
    ``coeffs``, bending included through the load) sets BS23's stable step
    ``2.51/ρ``; where that is below :data:`RKC2_BELOW` × the accurate step
    (:data:`ACCURATE_STEP`, or the scene's largest step ``dt_max`` if smaller)
    BS23 would be pinned at its stability limit and RKC2 is cheaper, else BS23
    (third order) is.
    """
    rho = float(stiffness(0.0, coeffs))
    stable = BS23_STABILITY / rho
    scheme = "rkc2" if stable < RKC2_BELOW * min(ACCURATE_STEP, dt_max) else "bs23"
    log.info("time scheme %s: the membrane's stiffness %.3g per flow time limits BS23's step "
             "to %.3g", scheme, rho, stable)
    return scheme
