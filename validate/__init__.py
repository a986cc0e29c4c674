"""Validation of rendered pushbroom stereo pairs, Figure 4, report and figure regression.

``python -m validate SCENARIO.toml ... --out DIR`` mirrors :func:`main`: it renders what is
missing (``render.main``), finds every feature's marker in each panorama by its hue
(:mod:`validate.detect`), checks projection, epipolar curves both ways and structure
against the sidecars' ground truth (:mod:`validate.checks`) and, for a pair of one of Table
1's set-ups, that row's closed forms against the general solver (:mod:`validate.table1`; the rules
and results: :mod:`validate.rules`), draws Figure 4
(:mod:`validate.figure`), writes ``DIR/report.json`` and ``DIR/report.md``
(:mod:`validate.report`) and exits 1 when a check fails. Thresholds:
:mod:`validate.thresholds`. Golden copies: ``python -m validate.golden [--update]``.
Documentation: ``docs/validate.md``.
"""

from .checks import Feature, Observation, Pair, PairResult, check, check_pair, perturbed_camera
from .compare import ImageComparison, compare_images, compare_numbers
from .detect import Detection, detect_markers
from .figure import draw_figure4
from .pipeline import ValidationInputError, load_pair, main, validate_pair
from .report import build_report, load_report, write_report
from .rules import DENSE_RULES, MARKER_RULES, TABLE1_RULES, CheckResult, Rule
from .table1 import Table1Row, table1_row
from .thresholds import REGRESSION, THRESHOLDS, RegressionTolerances, Thresholds

__all__ = [
    "DENSE_RULES",
    "MARKER_RULES",
    "REGRESSION",
    "TABLE1_RULES",
    "THRESHOLDS",
    "CheckResult",
    "Detection",
    "Feature",
    "ImageComparison",
    "Observation",
    "Pair",
    "PairResult",
    "Rule",
    "RegressionTolerances",
    "Table1Row",
    "Thresholds",
    "ValidationInputError",
    "build_report",
    "check",
    "check_pair",
    "compare_images",
    "compare_numbers",
    "detect_markers",
    "draw_figure4",
    "load_pair",
    "load_report",
    "main",
    "perturbed_camera",
    "table1_row",
    "validate_pair",
    "write_report",
]
