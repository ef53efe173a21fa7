"""``fbagen cosim --retune NEW.toml --retune-at N [--retune-bus uart|axi]``: arguments and set."""

from __future__ import annotations

from ..config import CoefficientMode, DesignConfig, load_config
from ..cosim.retune import RetuneBus, RetuneRequest
from ..errors import FbagenError
from ..fixed.retune import hardware_values, retune

__all__ = ["check_retune_args", "load_retune", "retune_request"]


def check_retune_args(args) -> None:
    """Refuse, before any work, a retune without ``--top`` or ``--retune-at``, or the reverse."""
    if args.retune is None:
        if args.retune_at is not None:
            raise FbagenError("cosim: --retune-at needs --retune NEW.toml")
        return
    if not args.top:
        raise FbagenError("cosim: --retune needs --top (the buses are the top level's)")
    if args.retune_at is None:
        raise FbagenError("cosim: --retune needs --retune-at N (the first sample of the new "
                          "set)")


def load_retune(args, cfg: DesignConfig) -> DesignConfig | None:
    """``--retune``'s design file, read before any work (None without ``--retune``).

    Raises
    ------
    FbagenError
        If the design ``cfg`` has fixed coefficients, or the file is not a valid
        design file.
    """
    if args.retune is None:
        return None
    if cfg.hdl.coefficients is not CoefficientMode.RUNTIME:
        raise FbagenError(f"cosim: --retune needs a runtime-coefficient design "
                          f"(hdl.coefficients = \"runtime\" in {args.config}), not "
                          f"{cfg.hdl.coefficients.value!r}")
    return load_config(args.retune)


def retune_request(args, cfg: DesignConfig, fd,
                   new_cfg: DesignConfig | None) -> RetuneRequest | None:
    """The set of ``--retune``'s file (``new_cfg``, :func:`load_retune`) in the hardware's
    formats (None without ``--retune``).

    Raises
    ------
    DesignError
        If the new set does not fit the hardware (:func:`fbagen.fixed.retune.retune`).
    """
    if new_cfg is None:
        return None
    rt = retune(new_cfg, fd, hardware=hardware_values(cfg))
    return RetuneRequest(rt.values, rt.set_id, args.retune_at, RetuneBus(args.retune_bus))
