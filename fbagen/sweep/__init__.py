"""``fbagen sweep``: design and Monte Carlo sweeps of a design file on Dask distributed.

:mod:`.cases` expands a sweep file (:mod:`fbagen.config.sweep`) into cases,
:mod:`.evaluate` computes one case (design, fixed point, figures at the true
plant, a bit-true closed-loop step), :mod:`.run` distributes them with a
per-case cache, :mod:`.output` writes the CSV, JSON and plots.
"""

from .cases import Case, case_key, design_key, expand
from .evaluate import (CaseResult, CaseStatus, DesignProduct, bit_true_run, build_design,
                       evaluate_case, true_plant)
from .output import FILES, results_document, summary_line, write_outputs
from .progress import ProgressBar
from .run import SweepRun, run_sweep

__all__ = ["Case", "expand", "case_key", "design_key", "CaseResult", "CaseStatus",
           "DesignProduct", "build_design", "evaluate_case", "bit_true_run", "true_plant",
           "SweepRun", "run_sweep", "write_outputs", "results_document", "summary_line",
           "FILES", "ProgressBar"]
