"""fbagen's data folders and its one template environment.

The data folders (``hdl_templates/``, ``boards/``, ``sim/``, ``examples/``) sit
at the top of the repository; a wheel carries them under ``fbagen/_data/``
(``pyproject.toml`` force-includes them). :func:`data_dir` finds either, and
:func:`render` renders a template of ``hdl_templates/`` with the one
environment: an undefined name is an error (``StrictUndefined``), HTML
templates (``*.html.j2``) are autoescaped, nothing else is.
"""

from __future__ import annotations

import functools
from pathlib import Path

import jinja2

from .errors import InstallError

__all__ = ["data_dir", "template_env", "render"]

_PKG = Path(__file__).resolve().parent           # fbagen/

#: Templates written for Jinja's default whitespace (no block trimming): the testbenches
#: and the C++ harnesses. Every other template trims the newline after a block tag.
_VERBATIM = frozenset({"vector_tb.v.j2", "top_tb.v.j2", "converter_models.v.j2",
                       "bfm_parity_tb.v.j2", "fbagen_bfm.h.j2", "verilator_core.cpp.j2",
                       "verilator_top.cpp.j2"})


def data_dir(name: str) -> Path:
    """The data folder ``name`` (``"hdl_templates"``, ``"boards"``, ``"sim"``, ...).

    Raises
    ------
    InstallError
        If neither the wheel's ``fbagen/_data/<name>`` nor the repository's
        ``<name>/`` exists (a broken installation).
    """
    wheel = _PKG / "_data" / name
    if wheel.is_dir():
        return wheel
    repo = _PKG.parent
    if (repo / "pyproject.toml").is_file() and (repo / name).is_dir():
        return repo / name
    raise InstallError(f"fbagen's {name}/ folder is missing (looked in {wheel} and "
                       f"{repo / name}); reinstall fbagen")


def _autoescape(name: str | None) -> bool:
    return bool(name) and name.endswith(".html.j2")


@functools.lru_cache(maxsize=None)
def template_env() -> jinja2.Environment:
    """The environment of every template in ``hdl_templates/``."""
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(data_dir("hdl_templates"))),
                              undefined=jinja2.StrictUndefined, autoescape=_autoescape,
                              keep_trailing_newline=True, trim_blocks=True,
                              lstrip_blocks=True)


@functools.lru_cache(maxsize=None)
def _verbatim_env() -> jinja2.Environment:
    return template_env().overlay(trim_blocks=False, lstrip_blocks=False)


def render(name: str, **context) -> str:
    """``hdl_templates/<name>`` rendered with ``context``.

    Raises
    ------
    jinja2.UndefinedError
        If the template uses a name ``context`` does not give.
    """
    env = _verbatim_env() if name in _VERBATIM else template_env()
    return env.get_template(name).render(**context)
