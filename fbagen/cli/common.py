"""What the commands share: the ``--plot`` path's check; the design and the fixed design.

The design and the quantisation go through the stage cache
(:mod:`fbagen.cli.cached`) as stage lines. The commands call them as
``common.design_of`` and ``common.quantise_of`` (looked up at the call), so a
test replaces them for every command at once.
"""

from __future__ import annotations

from pathlib import Path

from ..config import load_config
from ..errors import ConfigError
from ..export.atomic import check_output_file
from ..flow.cache import StageCache
from ..progress import ProgressPrinter
from .cached import designed, quantised

__all__ = ["plot_path", "design_of", "quantise_of", "load_designed", "fixed_of"]


def plot_path(path: str | None, command: str) -> Path | None:
    """A ``--plot`` path (None without one), checked before any work: plots are PNG files,
    written into an existing directory."""
    if path is None:
        return None
    if not path.lower().endswith(".png"):
        raise ConfigError(f"--plot must be a path ending in .png, not {path!r}")
    check_output_file(path, f"{command}: --plot")
    return Path(path)


def design_of(cfg, progress: ProgressPrinter | None, cache: StageCache):
    """The controller of ``cfg``; its design (seconds: the MPC gain) is a stage line."""
    return designed(cfg, progress, cache)


def quantise_of(cfg, design, progress: ProgressPrinter | None, cache: StageCache):
    """``fixed_design(cfg, design)``; the quantisation (seconds) is a stage line."""
    return quantised(cfg, design, progress, cache)


def load_designed(path: str, progress: ProgressPrinter | None, cache: StageCache):
    """The design file at ``path`` and its controller."""
    cfg = load_config(path)
    return cfg, design_of(cfg, progress, cache)


def fixed_of(cfg, progress: ProgressPrinter | None, cache: StageCache):
    """The fixed-point design of ``cfg`` (designed first)."""
    fd, _ = quantise_of(cfg, design_of(cfg, progress, cache), progress, cache)
    return fd
