"""Scenes: the set-up of a simulation from a validated case (setup only, no loop).

``setup(case, out, progress)`` returns a :class:`capsort.simulation.Simulation`
ready to :meth:`~capsort.simulation.Simulation.run`, built with only what the
scene needs: :mod:`.unbounded` (shear and fluid at rest, no mesh), :mod:`.bounded` (device, duct
and user meshes); :mod:`.meshes` builds and caches meshes and operators.
"""

from __future__ import annotations

from ..io.placement import UNBOUNDED
from ..presets import expected_error

__all__ = ["setup"]


def setup(case, out=None, progress: str = "auto"):
    """The :class:`~capsort.simulation.Simulation` of a case (see the scene modules)."""
    # Each scene imports only its own numerics: a shear run never loads the FE code.
    if case.scene.kind in UNBOUNDED:
        from .unbounded import setup as scene_setup
    else:
        from .bounded import setup as scene_setup
    sim = scene_setup(case, out, progress)
    # the count the scene's set-up resolved ("auto" made a number) and ran with
    sim.extra_summary.update(expected_error(case), threads=sim.problem.nthreads)
    return sim
