"""capsort: capsules carried by Stokes flow through microfluidic sorting devices.

Python API::

    import capsort
    case = capsort.load_case("cases/shear.yaml")   # path, dict or Case
    result = capsort.run(case, out="runs/shear")    # RunResult: .series, .summary
"""

__version__ = "0.1.0"

from .case import Case, CaseError, load_case  # noqa: E402
from .runner import RunResult, run  # noqa: E402

__all__ = ["Case", "CaseError", "RunResult", "load_case", "run", "__version__"]
