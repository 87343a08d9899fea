"""Taylor–Hood (P2–P1) finite-element Stokes operator on a tetrahedral mesh.

The problem is ``-div(2 mu eps(u)) + grad p = f``, ``div u = 0`` with ``eps(u) =
(grad u + grad u^T)/2``, velocity prescribed on the ``inlet`` and ``wall``
groups, and the natural condition of the symmetric-gradient form, zero traction
``(-p I + mu (grad u + grad u^T)) n = 0``, on ``outlet``.  The saddle-point system

    [ A  B^T ] [u]   [f]        A = 2 mu (eps(u), eps(v)),  B = -(div u, q)
    [ B   0  ] [p] = [0]

is assembled once per mesh with scikit-fem, condensed (Dirichlet DOFs eliminated,
periodic copies folded by an explicit sparse map ``P``: the reduced matrix is
``P^T K P``) and then solved either by

* ``"minres"``: MINRES with the block-diagonal preconditioner
  ``diag(AMG(A), mu^-1 M_p)^-1`` (pyamg smoothed aggregation with the rigid-body
  modes as near-nullspace, built once; lumped pressure mass), judged by the true
  residual and restarted when MINRES' preconditioned estimate stopped early; or
* ``"direct"``: a sparse factorisation computed once, then one forward/back
  substitution per solve: MKL PARDISO (``pypardiso``, symmetric indefinite
  LDL^T) when installed, else SuperLU.

Outlet condition: fully developed duct flow does *not* satisfy zero traction
(its shear stress ``mu du/dy`` acts on the outlet plane), so with the default
symmetric form the flow adjusts within about one duct height of the outlet
(max deviation 0.15 of the mean velocity at the outlet of the 8 x 4 duct).
``viscous_form="gradient"`` (``mu grad u : grad v``, the same equations inside)
has the "do nothing" condition ``(-p I + mu grad u) n = 0``, which duct flow
satisfies, and leaves the outlet profile unchanged.

Pressure nullspace: without an ``outlet`` (e.g. an all-Dirichlet box) the pressure
is fixed up to a constant.  The system is then bordered with one Lagrange
multiplier enforcing ``integral(p) = 0``; the multiplier also absorbs any
discrete incompatibility ``integral(u.n) != 0`` of the boundary data, so the
velocity solves the nearest compatible problem instead of failing.

Conventions: lengths in units of ``a``, velocities in units of ``U``, viscosity
``mu`` (1 in the project's units), so pressure and tractions are in ``mu U / a``
and the load (``integral f.v``) in ``mu U a``.  DOF vectors use scikit-fem's full
numbering of ``basis_u`` (length ``n_u``) and ``basis_p`` (length ``n_p``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, ElementVector, asm

from .locate import PointLocator, p2_shape_functions

__all__ = ["StokesOperator", "StokesSolution", "DIRECT_MAX_UNKNOWNS"]

log = logging.getLogger(__name__)

#: ``method="auto"`` uses the direct solver up to this many condensed unknowns and
#: MINRES above, by backend (benchmarks/bench_stokes.py and its README section).
#: A time step re-solves with a new right-hand side, so what counts is the repeated
#: solve: PARDISO factorises 96k unknowns in 10 s and back-substitutes in 0.45 s
#: (warm MINRES: ~60 iterations, several s) using 2.4 GB, so it is preferred up to
#: memory limits; SuperLU's fill grows fast in 3D (16 s to factorise 22k unknowns
#: of the device, minutes for compact boxes of 25k), so beyond 30k MINRES wins.
DIRECT_MAX_UNKNOWNS = {"pardiso": 400_000, "superlu": 30_000}


def _have_pardiso() -> bool:
    try:
        import pypardiso  # noqa: F401
    except ImportError:  # pragma: no cover - optional dependency
        return False
    return True


class _PardisoLU:
    """MKL PARDISO LDL^T (real symmetric indefinite, mtype -2) of a symmetric matrix.

    Measured on the device (benchmarks/bench_stokes.py, 2 cores): 22k unknowns
    factorise in 1 s (SuperLU: 16 s) and back-substitute in 0.09 s; 96k in 10 s
    and 0.45 s.  PARDISO reads the upper triangle and needs every diagonal entry
    stored, so the zero pressure diagonal is stored explicitly.
    """

    def __init__(self, K: sp.spmatrix):
        import pypardiso

        n = K.shape[0]
        U = sp.triu(K).tocoo()
        self.U = sp.csr_matrix((np.concatenate([U.data, np.zeros(n)]),
                                (np.concatenate([U.row, np.arange(n)]),
                                 np.concatenate([U.col, np.arange(n)]))), shape=K.shape)
        self.U.sum_duplicates()
        self.U.sort_indices()
        self._solver = ps = pypardiso.PyPardisoSolver(mtype=-2)
        # Saddle-point settings recommended by the PARDISO manual: non-default
        # iparm, METIS ordering, symmetric weighted matching and scaling (without
        # them the bordered all-Dirichlet system factorised to garbage), 1e-8
        # pivot perturbation, and report the factor size.
        ps.iparm[0] = 1
        for i, v in ((2, 2), (10, 8), (11, 1), (13, 1), (18, -1)):
            ps.iparm[i - 1] = v
        ps.factorize(self.U)
        self.nnz = int(ps.iparm[17])

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self._solver.solve(self.U, b)

    def __del__(self):  # release PARDISO's internal memory with the operator
        try:
            self._solver.free_memory(everything=True)
        except Exception:  # pragma: no cover
            pass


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

    Attributes
    ----------
    basis_u, basis_p : skfem.CellBasis
        P2 vector velocity and P1 pressure bases (same quadrature).
    n_u, n_p : int
        Full numbers of velocity and pressure DOFs.
    dirichlet_dofs : int array
        Velocity DOFs on ``inlet`` and ``wall`` (full numbering).
    dof_points : (3, n_u) array
        Location of each velocity DOF.
    dof_component : (n_u,) int array
        Velocity component (0, 1, 2 = x, y, z) of each DOF.
    timings : dict
        Setup times (s) by stage.
    """

    def __init__(self, mesh, viscosity: float = 1.0, method: str = "auto", rtol: float = 1e-8,
                 viscous_form: str = "symmetric"):
        if viscous_form not in ("symmetric", "gradient"):
            raise ValueError(f"unknown viscous_form {viscous_form!r}; "
                             "use 'symmetric' or 'gradient'")
        self.viscous_form = viscous_form
        if method not in ("auto", "minres", "direct"):
            raise ValueError(f"unknown method {method!r}; use 'auto', 'minres' or 'direct'")
        self.domain = mesh
        self.viscosity = float(viscosity)
        self.rtol = float(rtol)
        self.timings: dict[str, float] = {}
        t0 = time.perf_counter()
        self.mesh = mesh.to_skfem()
        self.basis_u = Basis(self.mesh, ElementVector(ElementTetP2()))
        self.basis_p = self.basis_u.with_element(ElementTetP1())
        self.n_u = int(self.basis_u.N)
        self.n_p = int(self.basis_p.N)
        self.dof_points = self.basis_u.doflocs
        self.dof_component = self._components()
        self.timings["bases"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self.A, self.B, self.M_p = self._assemble()
        self.timings["assembly"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        self._groups = {name: tri for name, tri in mesh.boundaries.items() if len(tri) > 0}
        self.dirichlet_dofs = np.unique(np.concatenate(
            [self.boundary_dofs(g) for g in ("inlet", "wall") if g in self._groups] or
            [np.zeros(0, dtype=np.int64)]))
        self.has_outlet = "outlet" in self._groups
        self._build_periodic_map()
        self._condense()
        self.timings["condensation"] = time.perf_counter() - t0

        if method == "auto":
            limit = DIRECT_MAX_UNKNOWNS["pardiso" if _have_pardiso() else "superlu"]
            method = "direct" if self.n_free <= limit else "minres"
        self.method = method
        self._amg = None
        self._lu = None
        self.direct_backend = None
        self._locator = None
        self._edge_local = None
        t0 = time.perf_counter()
        if method == "direct":
            self._factorise()
            self.timings["factorisation"] = time.perf_counter() - t0
        else:
            self._build_preconditioner()
            self.timings["preconditioner"] = time.perf_counter() - t0
        log.info("StokesOperator: n_u=%d n_p=%d free=%d method=%s setup %s",
                 self.n_u, self.n_p, self.n_free, method,
                 {k: round(v, 3) for k, v in self.timings.items()})

    # ------------------------------------------------------------------ setup
    def _components(self) -> np.ndarray:
        comp = np.empty(self.n_u, dtype=np.int64)
        for c in range(3):
            comp[self.basis_u.nodal_dofs[c]] = c
            comp[self.basis_u.edge_dofs[c]] = c
        return comp

    def _assemble(self):
        """Assemble A (viscous), B (-div) and the P1 pressure mass matrix.

        The vector blocks are built from scalar P2 gradients with one vectorised
        ``einsum`` (scikit-fem's generic vector assembly evaluates the form for each
        of the 30 x 30 local basis pairs, ~10x slower).  Vector DOF ``3 i + c`` is
        component ``c`` of scalar P2 DOF ``i`` (scikit-fem's interleaved numbering,
        checked below).  Quadrature of order 2 is exact for these affine-element
        products of degree 2.
        """
        mu = self.viscosity
        bs = Basis(self.mesh, ElementTetP2(), intorder=2)
        bp = bs.with_element(ElementTetP1())
        if not (np.array_equal(self.basis_u.nodal_dofs, 3 * bs.nodal_dofs + np.arange(3)[:, None])
                and np.array_equal(self.basis_u.edge_dofs,
                                   3 * bs.edge_dofs + np.arange(3)[:, None])):
            raise RuntimeError("unexpected scikit-fem vector DOF numbering")
        grad = np.array([bs.basis[i][0].grad for i in range(bs.Nbfun)])  # (10, 3, ne, nq)
        phi_p = np.array([bp.basis[i][0].value for i in range(bp.Nbfun)])  # (4, ne, nq)
        dx = bs.dx
        # C[e, i, j, a, b] = int d_a psi_i d_b phi_j   (i test, j trial)
        C = np.einsum("iaeq,jbeq,eq->eijab", grad, grad, dx, optimize=True)
        lap = np.einsum("eijaa->eij", C)
        eye = np.eye(3)
        # 2 mu eps(u):eps(v) for u = phi_j e_k, v = psi_i e_l:
        #   mu (delta_lk grad phi_j . grad psi_i + d_l phi_j d_k psi_i)
        Aloc = mu * lap[:, :, None, :, None] * eye[None, None, :, None, :]
        if self.viscous_form == "symmetric":
            Aloc = Aloc + mu * np.transpose(C, (0, 1, 4, 2, 3))  # [e, i, l, j, k] = C[e,i,j,k,l]
        dofs = bs.element_dofs.T  # (ne, 10)
        vd = 3 * dofs[:, :, None] + np.arange(3)  # (ne, 10, 3) vector DOFs
        rows = np.broadcast_to(vd[:, :, :, None, None], Aloc.shape)
        cols = np.broadcast_to(vd[:, None, None, :, :], Aloc.shape)
        n_u = self.n_u
        A = sp.csr_matrix((Aloc.ravel(), (rows.ravel(), cols.ravel())), shape=(n_u, n_u))
        # B[q_m, phi_j e_k] = -int d_k phi_j q_m
        Bloc = -np.einsum("meq,jkeq,eq->emjk", phi_p, grad, dx, optimize=True)
        pd = bp.element_dofs.T  # (ne, 4)
        rows = np.broadcast_to(pd[:, :, None, None], Bloc.shape)
        cols = np.broadcast_to(vd[:, None, :, :], Bloc.shape)
        B = sp.csr_matrix((Bloc.ravel(), (rows.ravel(), cols.ravel())), shape=(self.n_p, n_u))
        M = asm(BilinearForm(lambda p, q, w: p * q), bp).tocsr()
        return A, B, M

    def boundary_dofs(self, name: str) -> np.ndarray:
        """Velocity DOFs (all components, full numbering) on one boundary group."""
        if name not in self._groups:
            return np.zeros(0, dtype=np.int64)
        return np.unique(self.basis_u.get_dofs(name).all()).astype(np.int64)

    def _build_periodic_map(self):
        """Sparse ``P`` (full x reduced) mapping reduced DOFs to full DOFs.

        Every full DOF (velocity, then pressure) points at its representative: itself,
        or for a slave (a DOF on the z = top face) the matching master DOF on the
        bottom face, found topologically (vertex pairs from the mesh, edges through
        their end points) and checked geometrically.
        """
        n_full = self.n_u + self.n_p
        rep = np.arange(n_full)
        pairs = self.domain.periodic
        self.periodic = pairs is not None and len(pairs) > 0
        if self.periodic:
            slave, master = np.asarray(pairs, dtype=np.int64).T
            bu = self.basis_u
            for c in range(3):
                rep[bu.nodal_dofs[c, slave]] = bu.nodal_dofs[c, master]
            rep[self.n_u + slave] = self.n_u + master
            # Edges with both end points slaves map to the edge between their masters.
            nv = self.mesh.nvertices
            vmap = np.arange(nv)
            vmap[slave] = master
            is_slave = np.zeros(nv, dtype=bool)
            is_slave[slave] = True
            e = np.sort(self.mesh.edges, axis=0)
            keys = e[0] * nv + e[1]
            order = np.argsort(keys)
            se = np.flatnonzero(is_slave[e[0]] & is_slave[e[1]])
            me = np.sort(vmap[e[:, se]], axis=0)
            mkeys = me[0] * nv + me[1]
            pos = np.searchsorted(keys[order], mkeys)
            pos = np.minimum(pos, len(keys) - 1)
            found = keys[order][pos] == mkeys
            if not np.all(found):
                raise ValueError(f"periodic faces are not conforming: {np.sum(~found)} slave edges "
                                 "have no master edge")
            medge = order[pos]
            for c in range(3):
                rep[bu.edge_dofs[c, se]] = bu.edge_dofs[c, medge]
            shift = np.array([0.0, 0.0, float(self.domain.period)])
            s_u = np.flatnonzero(rep[: self.n_u] != np.arange(self.n_u))
            gap = self.dof_points[:, s_u] - self.dof_points[:, rep[s_u]] - shift[:, None]
            if s_u.size and np.abs(gap).max() > 1e-8 * max(1.0, float(self.domain.period)):
                raise ValueError("periodic DOF pairs are not translates by (0, 0, period)")
        reduced = np.flatnonzero(rep == np.arange(n_full))
        index = np.full(n_full, -1)
        index[reduced] = np.arange(reduced.size)
        self._rep = reduced  # reduced DOF -> its full (master) index
        self._red = index[rep]  # full DOF -> reduced DOF
        self.P = sp.csr_matrix((np.ones(n_full), (np.arange(n_full), self._red)),
                               shape=(n_full, reduced.size))

    def _condense(self):
        K = sp.bmat([[self.A, self.B.T], [self.B, None]], format="csr")
        Kr = (self.P.T @ K @ self.P).tocsr()
        n_red = Kr.shape[0]
        dir_red = np.unique(self._red[self.dirichlet_dofs])
        is_dir = np.zeros(n_red, dtype=bool)
        is_dir[dir_red] = True
        free = np.flatnonzero(~is_dir)
        self._dir_red = dir_red
        self._free = free
        Kf = Kr[free]
        self._K_fd = Kf[:, dir_red].tocsr()
        K_ff = Kf[:, free].tocsr()
        # Reduced indices keep the full order, so free velocity DOFs come first.
        self._n_fu = int(np.sum(self._rep[free] < self.n_u))
        self.pressure_nullspace = not self.has_outlet
        if self.pressure_nullspace:
            mp = self.P[self.n_u:, :].T @ (self.M_p @ np.ones(self.n_p))
            m = mp[free]
            K_ff = sp.bmat([[K_ff, sp.csr_matrix(m[:, None])],
                            [sp.csr_matrix(m[None, :]), None]], format="csr")
            self._volume = float(m.sum())
        self.K = K_ff
        self.n_free = K_ff.shape[0]

    def _near_nullspace(self) -> np.ndarray:
        """Rigid-body modes (3 translations, 3 rotations) on the free velocity DOFs."""
        full = self._rep[self._free[: self._n_fu]]
        x = self.dof_points[:, full]
        c = self.dof_component[full]
        modes = np.zeros((full.size, 6))
        for k in range(3):
            modes[c == k, k] = 1.0
        # rotations about x, y, z: (0, -z, y), (z, 0, -x), (-y, x, 0)
        X, Y, Z = x
        modes[:, 3] = np.where(c == 1, -Z, np.where(c == 2, Y, 0.0))
        modes[:, 4] = np.where(c == 0, Z, np.where(c == 2, -X, 0.0))
        modes[:, 5] = np.where(c == 0, -Y, np.where(c == 1, X, 0.0))
        return modes

    def _build_preconditioner(self):
        import pyamg

        nfu = self._n_fu
        A_ff = self.K[:nfu, :nfu].tocsr()
        # Rigid-body modes as near-nullspace: the symmetric-gradient block is a
        # linear-elasticity-like operator (with translations alone SA needed ~15 %
        # more MINRES iterations).  Coarse level factorised with splu at setup.
        self._amg = pyamg.smoothed_aggregation_solver(
            A_ff, B=self._near_nullspace(), symmetry="hermitian", max_coarse=1000,
            coarse_solver="splu")
        amg = self._vcycle()
        # Pressure Schur complement ~ M_p / mu: precondition with mu / lumped mass.
        Mr = (self.P[self.n_u:, :].T @ self.M_p @ self.P[self.n_u:, :]).tocsr()
        lumped = np.asarray(Mr.sum(axis=1)).ravel()[self._free[nfu:][: self.n_free - nfu
                                                                      - self.pressure_nullspace]]
        p_scale = self.viscosity / lumped
        if self.pressure_nullspace:
            p_scale = np.append(p_scale, 1.0 / (self.viscosity * self._volume))
        n = self.n_free

        def apply(r):
            r = np.asarray(r).ravel()
            out = np.empty(n)
            out[:nfu] = amg @ r[:nfu]
            out[nfu:] = p_scale * r[nfu:]
            return out

        self._M = spla.LinearOperator((n, n), matvec=apply, dtype=float)

    def _vcycle(self):
        """One V-cycle from a zero guess, as a function of the residual.

        pyamg's ``aspreconditioner`` goes through ``solve``, which also forms two
        fine-level residuals per call for its stopping test (~15 % of a MINRES
        iteration); the private cycle is used when this pyamg version has it.
        """
        ml = self._amg
        cycle = getattr(ml, "_MultilevelSolver__solve", None)
        if cycle is None:  # pragma: no cover - other pyamg versions
            return ml.aspreconditioner(cycle="V")

        def apply(r):
            r = np.asarray(r, dtype=float).ravel()
            x = np.zeros_like(r)
            cycle(0, x, r, "V")
            return x

        x = np.random.default_rng(0).standard_normal(ml.levels[0].A.shape[0])
        ref = ml.aspreconditioner(cycle="V") @ x
        if not np.allclose(apply(x), ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max()):
            return ml.aspreconditioner(cycle="V")  # pragma: no cover
        return spla.LinearOperator(ml.levels[0].A.shape, matvec=apply, dtype=float)

    def _factorise(self):
        """Factorise the condensed matrix once (PARDISO when available, else SuperLU)."""
        if _have_pardiso():
            self._lu = _PardisoLU(self.K)
            self.direct_backend = "pardiso"
        else:
            # SuperLU with COLAMD and the symmetric mode (diagonal pivots preferred,
            # threshold 0.01 so the zero pressure diagonal still gets off-diagonal
            # pivots) gave the least fill among SuperLU's orderings on duct meshes
            # (9.5e6 vs 1.9e7 for MMD(A+A^T) at 9k unknowns).
            self._lu = spla.splu(self.K.tocsc(), permc_spec="COLAMD", diag_pivot_thresh=0.01,
                                 options={"SymmetricMode": True})
            self.direct_backend = "superlu"

    # ------------------------------------------------------------------ solve
    def _x0_vector(self, x0) -> np.ndarray | None:
        if x0 is None:
            return None
        if isinstance(x0, StokesSolution):
            full = np.concatenate([x0.u, x0.p])
            extra = [x0.multiplier]
        else:
            v = np.asarray(x0, dtype=float).ravel()
            full = v if v.size == self.n_u + self.n_p else np.concatenate([v, np.zeros(self.n_p)])
            extra = [0.0]
        x = full[self._rep[self._free[: self.n_free - self.pressure_nullspace]]]
        return np.concatenate([x, extra]) if self.pressure_nullspace else x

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
        b = np.zeros(self.n_u + self.n_p)
        if load is not None:
            b[: self.n_u] = np.asarray(load, dtype=float).ravel()
        b_red = self.P.T @ b
        x_d = np.zeros(self._dir_red.size)
        if dirichlet is not None:
            x_d = np.asarray(dirichlet, dtype=float).ravel()[self._rep[self._dir_red]]
        rhs = b_red[self._free] - self._K_fd @ x_d
        if self.pressure_nullspace:
            rhs = np.append(rhs, 0.0)
        method = method or self.method
        if method == "direct":
            if self._lu is None:
                self._factorise()
            x = self._lu.solve(rhs)
            iterations = 0
            # Pivot perturbation can leave a small error: refine (rarely needed).
            for _ in range(3):
                r = rhs - self.K @ x
                if np.linalg.norm(r) <= 1e-2 * self.rtol * np.linalg.norm(rhs):
                    break
                x = x + self._lu.solve(r)
                iterations += 1
        else:
            if self._amg is None:
                self._build_preconditioner()
            x, iterations = self._minres(rhs, self._x0_vector(x0))
        bnorm = np.linalg.norm(rhs)
        residual = float(np.linalg.norm(rhs - self.K @ x) / bnorm) if bnorm > 0 else 0.0
        x_red = np.zeros(self.P.shape[1])
        x_red[self._dir_red] = x_d
        n_fx = self.n_free - self.pressure_nullspace
        x_red[self._free] = x[:n_fx]
        full = self.P @ x_red
        mult = float(x[-1]) if self.pressure_nullspace else 0.0
        return StokesSolution(u=full[: self.n_u], p=full[self.n_u:], iterations=iterations,
                              residual=residual, time_s=time.perf_counter() - t0, method=method,
                              multiplier=mult)

    def _minres(self, rhs, x0, max_restarts: int = 20):
        """MINRES judged by the true residual, restarted while it is above ``rtol``."""
        bnorm = np.linalg.norm(rhs)
        x = np.zeros_like(rhs) if x0 is None else x0.copy()
        if bnorm == 0:
            return np.zeros_like(rhs), 0
        count = [0]

        def cb(_):
            count[0] += 1

        # MINRES stops on its estimate of the preconditioned residual, which on
        # these systems runs ~100-300x below the Euclidean one: ask it for two more
        # digits than needed, check the true residual, and restart from the current
        # iterate (with a tighter target) only if that was not enough.
        factor = 1e-2
        for _ in range(max_restarts):
            r = rhs - self.K @ x
            rnorm = np.linalg.norm(r)
            if rnorm <= self.rtol * bnorm:
                break
            target = min(0.5, factor * self.rtol * bnorm / rnorm)
            dx, _info = spla.minres(self.K, r, M=self._M, rtol=target, maxiter=5000, callback=cb)
            x = x + dx
            factor *= 0.1
        return x, count[0]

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
        vals = np.asarray(func(self.dof_points), dtype=float).reshape(3, -1)
        return vals[self.dof_component, np.arange(self.n_u)]

    def _edge_local_vertices(self) -> np.ndarray:
        """(n_tets, 6, 2) local vertex indices of each tet's edges (skfem t2e order)."""
        if self._edge_local is None:
            t = self.mesh.t  # (4, nt)
            ends = self.mesh.edges[:, self.mesh.t2e]  # (2, 6, nt)
            loc = np.argmax(ends[:, :, None, :] == t[None, None, :, :], axis=2)  # (2, 6, nt)
            self._edge_local = np.transpose(loc, (2, 1, 0))
        return self._edge_local

    @property
    def locator(self) -> PointLocator:
        """The :class:`~capsort.solvers.locate.PointLocator` of this mesh (built on first use)."""
        if self._locator is None:
            self._locator = PointLocator(self.mesh.p.T, self.mesh.t.T)
        return self._locator

    def _wrap(self, points: np.ndarray) -> np.ndarray:
        """Map z into the period of a z-periodic mesh (other meshes unchanged)."""
        if not self.periodic:
            return points
        z0 = float(self.mesh.p[2].min())
        out = points.copy()
        out[:, 2] = z0 + np.mod(points[:, 2] - z0, float(self.domain.period))
        return out

    def evaluation_matrix(self, points) -> tuple[sp.csr_matrix, np.ndarray]:
        """Sparse matrix ``E`` with ``(E @ u).reshape(n, 3)`` the velocity at ``points``.

        Parameters
        ----------
        points : (n, 3) array
            Evaluation points; for z-periodic meshes z is wrapped into the period.

        Returns
        -------
        E : (3 n, n_u) sparse matrix
            Rows of outside points are empty.
        inside : (n,) bool array
        """
        pts = self._wrap(np.atleast_2d(np.asarray(points, dtype=float)))
        cells, bary, inside = self.locator.locate(pts)
        n = len(pts)
        idx = np.flatnonzero(inside)
        c = cells[idx]
        phi = p2_shape_functions(bary[idx], self._edge_local_vertices()[c])  # (m, 10)
        bu = self.basis_u
        rows, cols, vals = [], [], []
        for k in range(3):
            dofs = np.concatenate([bu.nodal_dofs[k][self.mesh.t[:, c]].T,
                                   bu.edge_dofs[k][self.mesh.t2e[:, c]].T], axis=1)  # (m, 10)
            rows.append(np.repeat(3 * idx + k, 10))
            cols.append(dofs.ravel())
            vals.append(phi.ravel())
        E = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(3 * n, self.n_u))
        return E, inside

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
