"""The Stokes operator of one mesh: assembled once, condensed, solved many times.

:class:`StokesOperator` composes the verbs of this package: :mod:`.assemble`
(blocks ``A``, ``B``, ``M_p``), :mod:`.constraints` (periodic map ``P``,
Dirichlet condensation, pressure-mean border), :mod:`.linear` (PARDISO/SuperLU,
AMG-preconditioned MINRES) and :mod:`.evaluate` (point values).  The problem,
its boundary conditions and units are described in :mod:`capsort.solvers.stokes`.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import Basis, ElementTetP1, ElementTetP2, ElementVector

from ..locate import PointLocator
from .assemble import VISCOUS_FORMS, assemble_stokes, dof_components
from .constraints import build_periodic_map, condense
from .evaluate import edge_local_vertices, evaluation_matrix, interpolate
from .linear import (
    DIRECT_MAX_UNKNOWNS,
    block_preconditioner,
    default_direct_backend,
    factorise,
    minres_true_residual,
    rigid_body_modes,
    solve_direct,
)

__all__ = ["StokesOperator", "StokesSolution"]

log = logging.getLogger(__name__)


@dataclass
class StokesSolution:
    """Result of :meth:`StokesOperator.solve`.

    Attributes
    ----------
    u : (n_u,) array
        Velocity DOFs in full numbering (periodic copies hold equal values).
    p : (n_p,) array
        Pressure DOFs (P1 nodal values).
    iterations : int
        MINRES iterations summed over restarts (direct solver: refinement steps, usually 0).
    residual : float
        True relative residual ``||b - K x|| / ||b||`` of the condensed system.
    time_s : float
        Wall time of the solve (s), setup excluded.
    method : str
        ``"minres"`` or ``"direct"``.
    multiplier : float
        Lagrange multiplier of the pressure-mean constraint (0 with an outlet).
    """

    u: np.ndarray
    p: np.ndarray
    iterations: int
    residual: float
    time_s: float
    method: str = ""
    multiplier: float = 0.0


class StokesOperator:
    """Assembled, condensed and preconditioned Stokes problem on one mesh.

    Parameters
    ----------
    mesh : capsort.geometry.mesh.DomainMesh
        Tetrahedral mesh with boundary groups ``inlet``, ``outlet``, ``wall``
        (``inlet``/``outlet`` may be empty or missing) and optional z-periodic
        node pairs.
    viscosity : float
        Dynamic viscosity ``mu``.
    method : {"auto", "minres", "direct"}
        Linear solver; ``"auto"`` picks ``"direct"`` up to
        :data:`DIRECT_MAX_UNKNOWNS` condensed unknowns (by backend), else
        ``"minres"``.
    rtol : float
        Relative tolerance on the true residual of the condensed system.
    viscous_form : {"symmetric", "gradient"}
        ``"symmetric"``: ``2 mu eps(u):eps(v)``, natural outlet condition zero
        traction ``(-p I + mu (grad u + grad u^T)) n = 0`` (DESIGN.md section 6).
        ``"gradient"``: ``mu grad u : grad v``, identical in the interior for
        divergence-free flow, natural outlet condition ``(-p I + mu grad u) n = 0``
        ("do nothing"), which fully developed duct flow satisfies exactly; zero
        traction does not (the Poiseuille shear stress ``mu du/dy`` acts on the
        outlet plane), so with ``"symmetric"`` the flow adjusts within about one
        duct height of the outlet.
    grad_div : float
        Grad-div term ``γ mu (div u, div v)`` in ``A`` (default 0; see
        :func:`~capsort.solvers.stokes.assemble.viscous_matrix` for why it is off).

    Attributes
    ----------
    domain : DomainMesh
        The mesh as given.
    mesh : skfem.MeshTet
        ``domain.to_skfem()``.
    basis_u, basis_p : skfem.CellBasis
        P2 vector velocity and P1 pressure bases (same quadrature).
    n_u, n_p : int
        Full numbers of velocity and pressure DOFs.
    n_free : int
        Number of condensed unknowns (free velocity and pressure DOFs, plus the
        multiplier when :attr:`pressure_nullspace`).
    dirichlet_dofs : int array
        Velocity DOFs on ``inlet`` and ``wall`` (full numbering).
    dof_points : (3, n_u) array
        Location of each velocity DOF.
    dof_component : (n_u,) int array
        Velocity component (0, 1, 2 = x, y, z) of each DOF.
    A, B, M_p : sparse matrices
        Viscous block, divergence block, P1 pressure mass (:mod:`.assemble`).
    P : (n_u + n_p, n_reduced) sparse matrix
        Periodic map (:attr:`periodic_map` ``.P``).
    periodic_map : capsort.solvers.stokes.constraints.PeriodicMap
        Folding of the periodic copies (full <-> reduced DOFs).
    K : sparse matrix
        Condensed matrix (:attr:`condensed` ``.K``).
    condensed : capsort.solvers.stokes.constraints.CondensedSystem
    periodic : bool
        The mesh has z-periodic node pairs.
    has_outlet : bool
        The mesh has a non-empty ``outlet`` group.
    pressure_nullspace : bool
        No outlet: the system is bordered by ``integral(p) = 0``.
    method : str
        ``"minres"`` or ``"direct"`` (after resolving ``"auto"``).
    direct_backend : str or None
        ``"pardiso"`` or ``"superlu"`` once factorised, else None.
    timings : dict
        Setup times (s) by stage.
    """

    def __init__(self, mesh, viscosity: float = 1.0, method: str = "auto", rtol: float = 1e-8,
                 viscous_form: str = "symmetric", grad_div: float = 0.0):
        if viscous_form not in VISCOUS_FORMS:
            raise ValueError(f"unknown viscous_form {viscous_form!r}; "
                             "use 'symmetric' or 'gradient'")
        self.viscous_form = viscous_form
        if method not in ("auto", "minres", "direct"):
            raise ValueError(f"unknown method {method!r}; use 'auto', 'minres' or 'direct'")
        self.domain = mesh
        self.viscosity = float(viscosity)
        self.grad_div = float(grad_div)
        self.rtol = float(rtol)
        self.timings: dict[str, float] = {}
        t0 = time.perf_counter()
        self.mesh = mesh.to_skfem()
        self.basis_u = Basis(self.mesh, ElementVector(ElementTetP2()))
        self.basis_p = self.basis_u.with_element(ElementTetP1())
        self.n_u = int(self.basis_u.N)
        self.n_p = int(self.basis_p.N)
        self.dof_points = self.basis_u.doflocs
        self.dof_component = dof_components(self.basis_u)
        self.timings["bases"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self.A, self.B, self.M_p = assemble_stokes(self.mesh, self.basis_u, self.viscosity,
                                                   viscous_form, self.grad_div)
        self.timings["assembly"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self._groups = {name: tri for name, tri in mesh.boundaries.items() if len(tri) > 0}
        self.dirichlet_dofs = np.unique(np.concatenate(
            [self.boundary_dofs(g) for g in ("inlet", "wall") if g in self._groups] or
            [np.zeros(0, dtype=np.int64)]))
        self.has_outlet = "outlet" in self._groups
        self.periodic_map = build_periodic_map(mesh, self.mesh, self.basis_u, self.n_p)
        self.periodic = self.periodic_map.periodic
        self.P = self.periodic_map.P
        self.pressure_nullspace = not self.has_outlet
        self.condensed = condense(self.A, self.B, self.M_p, self.periodic_map,
                                  self.dirichlet_dofs, self.pressure_nullspace)
        self.K = self.condensed.K
        self.n_free = self.condensed.n_free
        self.timings["condensation"] = time.perf_counter() - t0

        if method == "auto":
            limit = DIRECT_MAX_UNKNOWNS[default_direct_backend()]
            method = "direct" if self.n_free <= limit else "minres"
        self.method = method
        self._amg = None
        self._M = None
        self._lu = None
        self.direct_backend = None
        self._locator = None
        self._edge_local = None
        t0 = time.perf_counter()
        if method == "direct":
            self.factorise()
            self.timings["factorisation"] = time.perf_counter() - t0
        else:
            self._build_preconditioner()
            self.timings["preconditioner"] = time.perf_counter() - t0
        log.info("StokesOperator: n_u=%d n_p=%d free=%d method=%s setup %s",
                 self.n_u, self.n_p, self.n_free, method,
                 {k: round(v, 3) for k, v in self.timings.items()})

    # ------------------------------------------------------------------ setup
    def boundary_dofs(self, name: str) -> np.ndarray:
        """Velocity DOFs (all components, full numbering) on one boundary group."""
        if name not in self._groups:
            return np.zeros(0, dtype=np.int64)
        return np.unique(self.basis_u.get_dofs(name).all()).astype(np.int64)

    def _build_preconditioner(self):
        """AMG on the free velocity block, ``mu / lumped mass`` on the pressures."""
        cond = self.condensed
        full = cond.free_velocity_dofs
        modes = rigid_body_modes(self.dof_points[:, full], self.dof_component[full])
        # Pressure Schur complement ~ M_p / mu: precondition with mu / lumped mass.
        p_scale = self.viscosity / cond.lumped_pressure_mass(self.M_p)
        if self.pressure_nullspace:
            p_scale = np.append(p_scale, 1.0 / (self.viscosity * cond.volume))
        self._M, self._amg = block_preconditioner(self.K, cond.n_free_u, modes, p_scale)

    def factorise(self):
        """Factorise the condensed matrix (PARDISO when available, else SuperLU).

        Called at setup by ``method="direct"`` and on the first direct solve
        otherwise; calling it again refactorises.

        Returns
        -------
        PardisoLDLT or SuperLUFactor
            The factorisation (``.solve(b)``, ``.nnz``, ``.backend``).
        """
        self._lu = factorise(self.K)
        self.direct_backend = self._lu.backend
        return self._lu

    # ------------------------------------------------------------------ solve
    def _x0_vector(self, x0) -> np.ndarray | None:
        if x0 is None:
            return None
        if isinstance(x0, StokesSolution):
            return self.condensed.restrict(np.concatenate([x0.u, x0.p]), x0.multiplier)
        v = np.asarray(x0, dtype=float).ravel()
        full = v if v.size == self.n_u + self.n_p else np.concatenate([v, np.zeros(self.n_p)])
        return self.condensed.restrict(full, 0.0)

    def solve(self, load=None, dirichlet=None, x0=None,
              method: str | None = None) -> StokesSolution:
        """Solve the Stokes problem for one right-hand side.

        Parameters
        ----------
        load : (n_u,) array, optional
            Assembled velocity right-hand side ``integral f.v`` (full numbering; a
            body force density ``f`` in ``mu U / a²``).  Periodic copies are folded
            here.  ``None``: no body force.
        dirichlet : (n_u,) array, optional
            Velocity values; only the entries at :attr:`dirichlet_dofs` are used
            (for periodic pairs, the master's).  ``None``: homogeneous.
        x0 : StokesSolution or array, optional
            Initial guess for MINRES (ignored by the direct solver): a previous
            solution, or a vector of length ``n_u`` or ``n_u + n_p``.
        method : str, optional
            Override the operator's solver for this call (``"direct"`` factorises
            on first use).

        Returns
        -------
        StokesSolution
        """
        t0 = time.perf_counter()
        rhs, x_d = self.condensed.rhs(load, dirichlet)
        method = method or self.method
        if method == "direct":
            if self._lu is None:
                self.factorise()
            x, iterations, residual = solve_direct(self._lu, self.K, rhs, self.rtol)
        else:
            if self._amg is None:
                self._build_preconditioner()
            x, iterations = minres_true_residual(self.K, rhs, self._M, self._x0_vector(x0),
                                                 self.rtol)
            bnorm = np.linalg.norm(rhs)
            residual = float(np.linalg.norm(rhs - self.K @ x) / bnorm) if bnorm > 0 else 0.0
        full, mult = self.condensed.expand(x, x_d)
        return StokesSolution(u=full[: self.n_u], p=full[self.n_u:], iterations=iterations,
                              residual=residual, time_s=time.perf_counter() - t0, method=method,
                              multiplier=mult)

    # ------------------------------------------------------------- evaluation
    def interpolate(self, func) -> np.ndarray:
        """Full velocity DOF vector of a vector field.

        Parameters
        ----------
        func : callable
            ``func(x)`` with ``x`` of shape ``(3, n)`` returns ``(3, n)`` values.

        Returns
        -------
        (n_u,) array
            Nodal (P2 Lagrange) interpolant: each DOF takes its component of
            ``func`` at :attr:`dof_points`.
        """
        return interpolate(func, self.dof_points, self.dof_component)

    @property
    def locator(self) -> PointLocator:
        """The :class:`~capsort.solvers.locate.PointLocator` of this mesh (built on first use)."""
        if self._locator is None:
            self._locator = PointLocator(self.mesh.p.T, self.mesh.t.T)
        return self._locator

    def evaluation_matrix(self, points) -> tuple[sp.csr_matrix, np.ndarray]:
        """Sparse matrix ``E`` with ``(E @ u).reshape(n, 3)`` the velocity at ``points``.

        Parameters
        ----------
        points : (n, 3) array
            Evaluation points; for z-periodic meshes z is wrapped into the period
            (:meth:`~capsort.geometry.mesh.DomainMesh.wrap_periodic`).

        Returns
        -------
        E : (3 n, n_u) sparse matrix
            Rows of outside points are empty.
        inside : (n,) bool array
        """
        pts = self.domain.wrap_periodic(np.atleast_2d(np.asarray(points, dtype=float)))
        if self._edge_local is None:
            self._edge_local = edge_local_vertices(self.mesh)
        return evaluation_matrix(self.mesh, self.basis_u, self.locator, self._edge_local, pts)

    def evaluate(self, u, points) -> tuple[np.ndarray, np.ndarray]:
        """Velocity of a P2 field at arbitrary points.

        Parameters
        ----------
        u : (n_u,) array or StokesSolution
            Velocity DOFs (full numbering).
        points : (n, 3) array
            Evaluation points (units of ``a``).

        Returns
        -------
        values : (n, 3) array
            Velocity; NaN rows for points outside the mesh.
        inside : (n,) bool array
        """
        if isinstance(u, StokesSolution):
            u = u.u
        E, inside = self.evaluation_matrix(points)
        vals = (E @ np.asarray(u, dtype=float)).reshape(-1, 3)
        vals[~inside] = np.nan
        return vals, inside
