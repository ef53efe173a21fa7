"""``fbagen sweep``: design and Monte Carlo sweeps of a design file on Dask distributed.

:mod:`.cases` expands a sweep file (:mod:`fbagen.config.sweep`) into cases,
:mod:`.evaluate` computes cases (design, fixed point, figures at the true
plant, bit-true closed-loop steps in one batch), :mod:`.run` distributes them with a
per-case cache, :mod:`.output` writes the CSV, JSON and plots.
"""

from .cases import Case, case_key, design_key, expand
from .evaluate import (BitTrueEngine, CaseResult, CaseStatus, DesignProduct, bit_true_figures,
                       bit_true_run, build_design, evaluate_case, evaluate_cases, true_plant)
from .output import FILES, results_document, summary_line, write_outputs
from .progress import ProgressBar
from .run import SweepRun, run_sweep

__all__ = ["Case", "expand", "case_key", "design_key", "CaseResult", "CaseStatus",
           "DesignProduct", "build_design", "evaluate_case", "evaluate_cases", "bit_true_run",
           "bit_true_figures", "BitTrueEngine", "true_plant",
           "SweepRun", "run_sweep", "write_outputs", "results_document", "summary_line",
           "FILES", "ProgressBar"]
