"""No-slip residual under a sphere pressed on a plane, the obstacle's front, or by its rear edge.

Run from the repository root::

    OMP_NUM_THREADS=1 python benchmarks/bench_curved_wall_leak.py [--degree 10] [--set K=V ...]
    OMP_NUM_THREADS=1 python benchmarks/bench_curved_wall_leak.py --edge [--h-edge 0.25 0.15 0.08]

A sphere of radius ``a`` at rest (no membrane load), driven by a unit body force
(``6πμaU``) toward (a) the duct's floor ``z = −2`` at ``x = −6`` (a plane) and
(b) the obstacle's front near ``(−2, 0.2, 0.13)`` (a cylinder of radius 2), in the
device at mesh 1.6/0.5 with the near-wall images, at gaps ``h`` from 0.2 to
0.005.  Printed per gap: the sphere's disturbance velocity (the imposed flow
``u∞`` taken off; in ``U``, 1 in free space) toward the wall at the node
nearest the wall and on average over the nodes and the total velocity *on the
wall* under the sphere, nearest its centre (the no-slip residual, ``leak``; the FE's
interpolation of its wall data between DOFs is what makes it non-zero).
What it is for: where the tangent-plane images stop keeping the wall tight.
A source at height ``h`` and a wall DOF a distance ``s`` along the wall see the
curved wall ``δ = s²/2R`` off the source's tangent plane; once ``δ`` reaches
``h`` at the DOF spacing, the remainder left to the FE varies on the scale
``√(2Rh)``, below its wall spacing.
"""

from __future__ import annotations

import argparse

import numpy as np

import capsort
from capsort.geometry.distance import BoundaryDistance
from capsort.scenes.bounded import setup

#: Direction of the force on the front: toward the cylinder's axis at 6° off the
#: mid-plane y = 0 (and the sphere 0.13 off z = 0), so that the foot is no mesh vertex.
FRONT = np.array([np.cos(np.radians(6.0)), -np.sin(np.radians(6.0)), 0.0])
GAPS = (0.2, 0.1, 0.05, 0.02, 0.01, 0.005)
BASE = ["scene.mesh.h_max=1.6", "scene.mesh.h_min=0.5", "numerics.wall_images=true",
        "numerics.wall_repulsion=0", "capsule.Ca=0.005", "numerics.volume_correction=false",
        "scene.mesh.h_obstacle=null"]  # the plain mesh; --edge sets h_edge row by row


def leak_row(sim, walls, center, direction, gap):
    """Velocities toward the wall (nearest node, mean) and the leak on the wall under the sphere."""
    prob = sim.problem
    surf0 = prob.surface(prob.initial_state())
    surf = surf0.translated(np.asarray(center) - surf0.centroid())
    X = surf.points()
    d, n = walls.query(X)
    k = int(np.argmin(d))
    traction = prob.traction(surf)
    u = prob.flow.velocity(surf, traction)
    flow = prob.flow
    U = u.u.reshape(3, -1).T - flow.solver.op.evaluate(flow.background, X)[0]  # disturbance
    # the wall point nearest the sphere (under its centre), 1e-6 inside the fluid
    dc, nc = walls.query(np.asarray(center, dtype=float)[None])
    foot = np.asarray(center) - (dc[0] - 1e-6) * nc[0]
    leak = prob.flow.velocity_at(surf, traction, foot[None])[0]
    toward = -n[k]
    return dict(gap=gap, node_gap=float(d[k]), u_node=float(U[k] @ toward),
                u_mean=float(U.mean(axis=0) @ direction),
                leak_n=float(leak @ nc[0]),
                leak_t=float(np.linalg.norm(leak - (leak @ nc[0]) * nc[0])))


def edge_row(sim, arc, gap):
    """Largest leak on the wall by the rear corner under a sphere an ``arc`` from the edge.

    The obstacle is the semicircle of radius 2 about the origin, rear face
    ``x = 0``, corner edge ``(0, 2, z)``; the sphere sits at ``z = 0.13``.
    Returns the sphere's mean velocity along the load and the
    largest ``|u|`` on the arc (foot to edge) and on the rear face (``y`` from
    2 to 1.2), all in ``U``.
    """
    beta = np.pi / 2 + arc / 2  # wall point at polar angle beta on the cylinder r = 2
    e = np.array([np.cos(beta), np.sin(beta), 0.0])
    center = (3.0 + gap) * e + [0.0, 0.0, 0.13]
    prob = sim.problem
    prob.body_force = 6.0 * np.pi * -e  # unit load toward the cylinder's axis
    surf0 = prob.surface(prob.initial_state())
    surf = surf0.translated(center - surf0.centroid())
    traction = prob.traction(surf)
    b = np.pi / 2 + np.linspace(arc, 0.0, 13)[:-1] / 2
    on_arc = np.c_[(2.0 + 1e-6) * np.cos(b), (2.0 + 1e-6) * np.sin(b), np.full_like(b, 0.13)]
    y = np.linspace(2.0 - 1e-3, 1.2, 17)
    on_rear = np.c_[np.full_like(y, 1e-6), y, np.full_like(y, 0.13)]
    u = np.linalg.norm(prob.flow.velocity_at(surf, traction, np.r_[on_arc, on_rear]), axis=1)
    mean = prob.flow.velocity(surf, traction).u.reshape(3, -1).mean(axis=1) @ -e
    return dict(arc=arc, gap=gap, u_mean=float(mean), leak_arc=float(u[:len(b)].max()),
                leak_rear=float(u[len(b):].max()))


def edge_main(a):
    """The ``--edge`` table: the leak by the rear corner against ``h_edge``."""
    print("| h_edge | FE velocity DOFs | arc s | u mean, along load | max leak, arc | "
          "max leak, rear face |\n|---|---|---|---|---|---|")
    rows = []
    for h_edge in [None, *a.h_edge]:
        over = [*BASE, f"numerics.degree={a.degree}", "capsule.body_force=[1,0,0]",
                *a.overrides, f"scene.mesh.h_edge={h_edge or 'null'}"]
        sim = setup(_case(over), progress="none")
        for arc in (0.6, 0.45):
            r = edge_row(sim, arc, 0.02)
            rows.append((h_edge, r))
            print(f"| {h_edge or '—'} | {sim.problem.flow.solver.op.n_u} | {arc:g} | "
                  f"{r['u_mean']:.3f} | {r['leak_arc']:.4f} | {r['leak_rear']:.4f} |", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degree", type=int, default=10)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--edge", action="store_true", help="the rear-corner table")
    ap.add_argument("--h-edge", dest="h_edge", type=float, nargs="+", default=[0.25, 0.15, 0.08])
    a = ap.parse_args(argv)
    if a.edge:
        return edge_main(a)
    print("| wall | h | node gap | u_d node, toward wall | u_d mean, along force | leak normal | "
          "leak tangential |\n|---|---|---|---|---|---|---|")
    rows = []
    for wall, direction, center_of in (
            ("plane (floor)", np.array([0.0, 0.0, -1.0]), lambda h: (-6.17, 0.29, -1.0 + h)),
            ("cylinder R = 2 (front)", FRONT, lambda h: tuple(-(3.0 + h) * FRONT + [0, 0, 0.13]))):
        over = [*BASE, f"numerics.degree={a.degree}",
                "capsule.body_force=[" + ",".join(f"{c:g}" for c in direction) + "]",
                "capsule.center=[" + ",".join(f"{c:g}" for c in center_of(0.5)) + "]",
                *a.overrides]
        sim = setup(_case(over), progress="none")
        walls = BoundaryDistance(sim.problem.flow.solver.op.domain, "wall")
        for h in GAPS:
            r = leak_row(sim, walls, center_of(h), direction, h)
            rows.append((wall, r))
            print(f"| {wall} | {h:g} | {r['node_gap']:.4f} | {r['u_node']:.4f} | "
                  f"{r['u_mean']:.4f} | {r['leak_n']:+.4f} | {r['leak_t']:.4f} |", flush=True)
    return rows


def _case(overrides):
    """The stiff device case with the overrides (the capsule's release point is set per gap)."""
    return capsort.load_case("cases/zhu2014/stiff_Ca0.05_h0.015.yaml", overrides)


if __name__ == "__main__":
    main()
