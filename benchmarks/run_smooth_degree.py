"""``capsort run`` with the far wall data on degree SMOOTH, as before 2026-12-25.

Run from the repository root::

    python benchmarks/run_smooth_degree.py SMOOTH run CASE [capsort run options]

Until 2026-12-25 the wall DOFs beyond 4 coarse spacings of the membrane took their
data from the grid ``SurfaceGGEM.smooth_degree`` (the capsule's own degree p by
default); now every wall DOF takes it from the 2p grid.  This restores the old
split (``near_wall_spacings = 4``) with the far grid on degree SMOOTH, for the trials
of docs/reproduction.md, "The cause: the wall data's coarse quadrature"; SMOOTH = p
is the old default.
"""

import sys

import capsort.scenes.bounded as bounded
from capsort.cli import main

SMOOTH = int(sys.argv.pop(1))


class _FinerWallData(bounded.SurfaceGGEM):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("smooth_degree", SMOOTH)
        kwargs.setdefault("near_wall_spacings", 4.0)
        super().__init__(*args, **kwargs)


bounded.SurfaceGGEM = _FinerWallData
sys.exit(main())
