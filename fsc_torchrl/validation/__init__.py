"""Physics validation cases for the MPM simulator (plain Python + NumPy on top of
:mod:`fsc_torchrl.sim`, which knows nothing of them).

Each case builds a small scene, runs it and measures a physical invariant or a classic
benchmark; it returns a JSON-serialisable dict of results (time series as lists), the
parameters used (units in the key names, and a ``"units"`` entry), and a ``"checks"`` entry:
``{name: {"value", "limit", "passed", "description"}}``. Keys that start with ``"_"`` hold bulky
data for plots only (particle snapshots) and are dropped by :func:`to_json`.

Cases (:data:`CASES`): one module each (``dam_break``, ``hydrostatic``, ``flotation``,
``rigidity``, ``buoyant_rise``) with its runner ``run``, its summary lines and its plot, which
registers its :class:`Case`; a new case is one more such module imported here. Every runner
takes resolution / duration arguments so that tests can run it small. Shared parts:
:mod:`.references` (constants and reference data), :mod:`.common` (tanks, solver, the record
loop, checks), :mod:`.measure` (measurements on particle copies) and :mod:`.report` (registry,
JSON, summary, plot).
"""

# the registry (CASES) keeps the order of these imports
from . import dam_break, hydrostatic, flotation, rigidity, buoyant_rise  # noqa: I001  (each registers its case)
from .report import CASES, Case, get_case, plot_case, summary_lines, to_json

__all__ = ["CASES", "Case", "buoyant_rise", "dam_break", "flotation", "get_case", "hydrostatic", "plot_case",
           "rigidity", "summary_lines", "to_json"]
