"""Controllers by name: ``letac``, ``mpc``, ``pd``, ``open-loop``, ``hold``.

``make_controller(name, ...)`` is what the CLI, the runtime, the experiments and the benchmarks
call; the conformance suite (tests/control/test_conformance.py) is parametrised over
:data:`CONTROLLER_NAMES`.
"""

from __future__ import annotations

from typing import Any

from letac.errors import ConfigError
from letac.interfaces import Controller

__all__ = ["CONTROLLER_NAMES", "PAPER_CONTROLLERS", "make_controller"]

CONTROLLER_NAMES: tuple[str, ...] = ("letac", "mpc", "pd", "open-loop", "hold")
PAPER_CONTROLLERS: tuple[str, ...] = ("letac", "mpc", "pd", "open-loop")


def make_controller(
    name: str,
    *,
    model: Any | None = None,
    config: Any | None = None,
    preset: str = "paper",
) -> Controller:
    """A fresh controller.

    ``model``: for ``letac``, a RuntimeModel (``letac.learning.runtime.load_runtime_model``) or a
    stand-in (``letac.control.standin.standin_model``); required. ``config``: the controller's own
    config dataclass (LeTacMPCConfig, ModelMPCConfig, PDConfig, OpenLoopConfig, HoldConfig);
    ``preset`` picks a named parameter set for ``mpc`` and ``pd`` (``paper`` or ``authors-code``)
    when ``config`` is None.
    """
    if name == "letac":
        if model is None:
            raise ConfigError("controller 'letac' needs a trained model: pass --checkpoint PATH")
        from letac.control.letac_mpc import LeTacMPCConfig, LeTacMPCController

        if config is not None and not isinstance(config, LeTacMPCConfig):
            raise ConfigError(f"controller 'letac' takes a LeTacMPCConfig, got {type(config).__name__}")
        return LeTacMPCController(model, config)
    if name == "mpc":
        from letac.control.model_mpc import ModelMPCConfig, ModelMPCController, model_mpc_preset

        if config is not None and not isinstance(config, ModelMPCConfig):
            raise ConfigError(f"controller 'mpc' takes a ModelMPCConfig, got {type(config).__name__}")
        return ModelMPCController(config or model_mpc_preset(preset))
    if name == "pd":
        from letac.control.pd import PDConfig, PDController, pd_preset

        if config is not None and not isinstance(config, PDConfig):
            raise ConfigError(f"controller 'pd' takes a PDConfig, got {type(config).__name__}")
        return PDController(config or pd_preset(preset))
    if name == "open-loop":
        from letac.control.open_loop import OpenLoopConfig, OpenLoopController

        if config is not None and not isinstance(config, OpenLoopConfig):
            raise ConfigError(f"controller 'open-loop' takes an OpenLoopConfig, got {type(config).__name__}")
        return OpenLoopController(config)
    if name == "hold":
        from letac.control.hold import HoldConfig, HoldController

        if config is not None and not isinstance(config, HoldConfig):
            raise ConfigError(f"controller 'hold' takes a HoldConfig, got {type(config).__name__}")
        return HoldController(config)
    raise ConfigError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLER_NAMES)}")
