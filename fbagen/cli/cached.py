"""The commands' design and quantisation, through the stage cache (:mod:`fbagen.flow.cache`).

A second ``quantize``, ``compare``, ``simulate``, ``generate`` (every command
that designs) of the same design file finds the controller and its fixed-point
realisation in the cache and says so on stderr; ``--no-cache`` or
``FBAGEN_NO_CACHE=1`` runs them again.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from typing import Any, TypeVar

from ..flow.cache import StageCache
from ..config import DesignConfig
from ..design.controller import ControllerDesign
from ..design.synthesis import design_controller
from ..fixed.compare import OneStepError
from ..fixed.design import FixedDesign
from ..fixed.pipeline import fixed_design
from ..progress import Progress, stage

__all__ = ["NO_CACHE_ENV", "stage_cache", "designed", "quantised"]

T = TypeVar("T")

#: Set (to anything but "" or "0") to turn the cache off, as ``--no-cache`` does.
NO_CACHE_ENV = "FBAGEN_NO_CACHE"


def stage_cache(args: argparse.Namespace) -> StageCache:
    """The user's cache, unless ``--no-cache`` or :data:`NO_CACHE_ENV` turns it off."""
    off = getattr(args, "no_cache", False) or os.environ.get(NO_CACHE_ENV, "") not in ("", "0")
    return StageCache.default(enabled=not off)


def _product(cache: StageCache, progress: Progress | None, what: str, fn: Callable[..., T],
             *args: Any, key: tuple) -> T:
    k = cache.key(what, *key)
    hit, value = cache.get(what, k)
    if hit:
        log = getattr(progress, "log", None)
        if log is not None:
            log(f"{what}: from the cache (--no-cache to redo it)")
        return value
    with stage(progress, what):
        value = fn(*args)
    cache.put(what, k, value)
    return value


def designed(cfg: DesignConfig, progress: Progress | None,
             cache: StageCache) -> ControllerDesign:
    """``design_controller(cfg)`` (seconds: the MPC gain), or the cache's; a stage line."""
    return _product(cache, progress, "design", design_controller, cfg, key=(cfg,))


def quantised(cfg: DesignConfig, design: ControllerDesign, progress: Progress | None,
              cache: StageCache) -> tuple[FixedDesign, OneStepError]:
    """``fixed_design(cfg, design)`` (``design`` is ``cfg``'s), or the cache's; a stage line.

    A refusal (:class:`~fbagen.errors.DesignError`) is not stored: it comes again.
    """
    return _product(cache, progress, "quantise", fixed_design, cfg, design, key=(cfg,))
