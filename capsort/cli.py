"""Command line: ``capsort run|check|mesh|flow|plot|resume|sweep``.

Exit status: 0 done; 1 the run failed (numerical trouble; the last good state
is kept); 2 bad input (one line naming the key or file, no traceback).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from .io.case import Case, CaseError, load_case
from .io.progress import setup_logging
from .stepping import NumericalTrouble
from .study.analysis import FINISHED

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
log = logging.getLogger("capsort")


def _out_dir(args, case_path: str | None, default_stem: str) -> Path:
    out = Path(args.out) if args.out else Path("runs") / (Path(case_path).stem if case_path
                                                            else default_stem)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        reason = exc.strerror or exc
        raise CaseError(f"{out}: output directory is not writable ({reason})") from None
    return out


def _case(args) -> Case:
    return load_case(args.case, args.set)


def cmd_check(args) -> int:
    case = _case(args)
    s = case.scene
    if s.kind == "mesh":
        from .scenes.meshes import build_mesh  # gmsh: loaded by the commands that mesh

        mesh = build_mesh(case)
        print(f"{args.case}: ok (mesh file {s.file}: {mesh.n_points} nodes, {mesh.n_tets} tets)")
    else:
        members = case.members()
        cas = ", ".join(f"{c.Ca:g}" for c in members)
        what = f"Ca={cas}" if len(members) == 1 else f"{len(members)} capsules, Ca={cas}"
        print(f"{args.case}: ok (scene {s.kind}, {what}, degree {case.numerics.degree})")
    return EXIT_OK


def cmd_mesh(args) -> int:
    # Each command imports what it needs, so that `capsort check` or `--help` do not
    # load gmsh, scikit-fem or dask.
    import meshio
    import numpy as np

    from .io.output import atomic_path, write_json
    from .scenes.meshes import build_mesh

    case = _case(args)
    out = _out_dir(args, args.case, "mesh")
    mesh = build_mesh(case)
    names = sorted(mesh.boundaries)
    tri = np.concatenate([mesh.boundaries[n] for n in names])
    group = np.concatenate([np.full(len(mesh.boundaries[n]), k) for k, n in enumerate(names)])
    with atomic_path(out / "mesh.vtu") as tmp:
        meshio.write(tmp, meshio.Mesh(mesh.points, [("tetra", mesh.tets)]), file_format="vtu")
    with atomic_path(out / "boundary.vtu") as tmp:
        meshio.write(tmp, meshio.Mesh(mesh.points, [("triangle", tri)],
                                      cell_data={"group": [group]}), file_format="vtu")
    info = {"n_points": mesh.n_points, "n_tets": mesh.n_tets, "volume": mesh.volume(),
            "groups": {n: k for k, n in enumerate(names)},
            "areas": {n: mesh.boundary_area(n) for n in names}, "params": mesh.params}
    write_json(out / "mesh.json", info)
    print(f"mesh: {mesh.n_points} nodes, {mesh.n_tets} tets, volume {info['volume']:.6g} -> "
          f"{out}/mesh.vtu, {out}/boundary.vtu")
    return EXIT_OK


def cmd_flow(args) -> int:
    from .io.figures import flow_figure  # heavy imports per command (see cmd_mesh)
    from .io.output import write_json
    from .scenes.meshes import build_mesh, stokes_operator
    from .solvers.flow import undisturbed_flow, write_flow_vtu

    case = _case(args)
    out = _out_dir(args, args.case, "flow")
    mesh = build_mesh(case)
    op = stokes_operator(mesh, case.numerics.solver)
    flow = undisturbed_flow(op, mean_velocity=1.0)
    write_flow_vtu(out / "flow.vtu", op, flow.solution)
    flow_figure(out / "flow_z0.png", flow, mesh.params)
    sol = flow.solution
    write_json(out / "flow.json", {"n_u": op.n_u, "n_p": op.n_p, "iterations": sol.iterations,
                                   "residual": sol.residual, "params": mesh.params})
    print(f"flow: {op.n_u + op.n_p} unknowns, residual {sol.residual:.2e} -> {out}/flow.vtu, "
          f"{out}/flow_z0.png")
    return EXIT_OK


def cmd_run(args) -> int:
    from .api import run  # heavy imports per command (see cmd_mesh)
    from .demo import run_demo

    if args.case is None:

        out = _out_dir(args, None, "demo")
        results = run_demo(out, args.set)
        ok = all(r.summary["status"] in FINISHED for r in results)
        for r in results:
            _report(r, r.directory)
        print(f"demo: {len(results)} runs -> {out}/demo.png")
        return EXIT_OK if ok else EXIT_FAILED
    case = _case(args)
    out = _out_dir(args, args.case, "demo")
    result = run(case, out=out)
    return _report(result, out)


def _report(result, out) -> int:
    s = result.summary
    if s["status"] in FINISHED:
        dy = s.get("outlet_dy")
        if isinstance(dy, list):  # several capsules: one each
            dy = ", ".join("–" if v is None else f"{v:.4g}" for v in dy)
        elif dy is not None:
            dy = f"{dy:.4g}"
        extra = f", outlet_dy = {dy}" if dy is not None else ""
        print(f"{s['status']} ({s.get('stop_reason', s['status'])}{extra}): {out}/summary.json")
        if s.get("suspect"):
            print(f"capsort: suspect result: {s['suspect']}", file=sys.stderr)
        return EXIT_OK
    if s["status"] == "interrupted":
        print(f"capsort: {s.get('message')}; the last checkpoint is kept: capsort resume {out}",
              file=sys.stderr)
        return EXIT_FAILED
    print(f"capsort: run failed: {s.get('message')}; last good state in {out}", file=sys.stderr)
    return EXIT_FAILED


def cmd_resume(args) -> int:
    from .api import resume  # heavy imports per command (see cmd_mesh)

    return _report(resume(args.dir), args.dir)


def cmd_plot(args) -> int:
    from .io.plots import plot_run  # heavy imports per command (see cmd_mesh)

    for p in plot_run(args.dir):
        print(p)
    return EXIT_OK


def cmd_report(args) -> int:
    from .study.report import report  # heavy imports per command (see cmd_mesh)

    try:
        text = report(args.dirs, args.stations)
    except (FileNotFoundError, KeyError, ValueError) as exc:
        raise CaseError(str(exc).splitlines()[0]) from None
    print(text)
    if args.md:
        from .io.output import write_text

        write_text(args.md, text)
    return EXIT_OK


def cmd_sweep(args) -> int:
    from .study.sweep import run_sweep  # heavy imports per command (see cmd_mesh)

    res = run_sweep(args.sweep, out=args.out, scheduler=args.scheduler)
    print(res.describe())
    return EXIT_FAILED if res.failed else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="capsort", description=__doc__.splitlines()[0])
    p.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = p.add_subparsers(dest="command", required=True)

    def with_case(name, func, help_, optional=False):
        s = sub.add_parser(name, help=help_)
        s.add_argument("case", nargs="?" if optional else None, help="YAML case file")
        s.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                       help="override a case value (repeatable)")
        s.set_defaults(func=func)
        return s

    r = with_case("run", cmd_run, "run a case (no case: the built-in demo)", optional=True)
    r.add_argument("-o", "--out", help="run directory (default runs/<case name>)")
    with_case("check", cmd_check, "validate a case file")
    m = with_case("mesh", cmd_mesh, "build and write the mesh of a case")
    m.add_argument("-o", "--out", help="output directory")
    f = with_case("flow", cmd_flow, "solve and write the undisturbed flow of a case")
    f.add_argument("-o", "--out", help="output directory")
    pl = sub.add_parser("plot", help="write the figures of a run directory")
    pl.add_argument("dir")
    pl.set_defaults(func=cmd_plot)
    rp = sub.add_parser("report", help="markdown tables of finished runs and sweeps")
    rp.add_argument("dirs", nargs="+", metavar="RUN_OR_SWEEP_DIR")
    rp.add_argument("--stations", type=float, nargs="*", default=[],
                    help="x stations at which to read the centroid's y")
    rp.add_argument("--md", help="also write the report to this file")
    rp.set_defaults(func=cmd_report)
    rs = sub.add_parser("resume", help="continue a killed run from its checkpoint")
    rs.add_argument("dir")
    rs.set_defaults(func=cmd_resume)
    sw = sub.add_parser("sweep", help="run a parameter sweep")
    sw.add_argument("sweep")
    sw.add_argument("--scheduler", metavar="ADDRESS",
                    help="dask scheduler to use (default: an embedded LocalCluster)")
    sw.add_argument("-o", "--out", help="sweep directory (default runs/<sweep name>)")
    sw.set_defaults(func=cmd_sweep)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``capsort`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    setup_logging(args.verbose)
    # a batch system's kill (SIGTERM) ends a run as Ctrl-C does: summary written,
    # checkpoint kept (Simulation.run)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    try:
        return args.func(args)
    except CaseError as exc:
        print(f"capsort: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except NumericalTrouble as exc:
        print(f"capsort: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("capsort: interrupted; the last checkpoint is kept", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:  # output piped into a reader that stopped (`| head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    finally:
        if main_thread and previous is not None:  # None: a handler not set from Python
            signal.signal(signal.SIGTERM, previous)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


if __name__ == "__main__":
    sys.exit(main())
