"""``capsort run`` with the wall data's coarse quadrature on degree SMOOTH (default: p).

Run from the repository root::

    python benchmarks/run_smooth_degree.py SMOOTH run CASE [capsort run options]

``SurfaceGGEM.smooth_degree`` is not a case key (it is the far wall data's grid, the
capsule's own degree p by default); this sets it for a trial without changing the
package: docs/reproduction.md, "The cause: the wall data's coarse quadrature".
"""

import sys

import capsort.scenes.bounded as bounded
from capsort.cli import main

SMOOTH = int(sys.argv.pop(1))


class _FinerWallData(bounded.SurfaceGGEM):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("smooth_degree", SMOOTH)
        super().__init__(*args, **kwargs)


bounded.SurfaceGGEM = _FinerWallData
sys.exit(main())
