"""Simulated devices and worlds (L2).

Physics + tactile rendering behind the device interfaces (:mod:`.world`), scripted scenarios
(:mod:`.scenarios`) and the Gymnasium environment (:mod:`.env`); the simulator's benchmark is
:mod:`letac.bench.sim`.

The environment id ``letac/TactileGrasp-v0`` is registered with Gymnasium by
:func:`register_envs`, which this package calls on import only when Gymnasium is already imported
(so ``import letac.sim`` stays light). ``gymnasium.make("letac.sim.env:letac/TactileGrasp-v0")``
imports the defining module, which registers the id, so it always works; otherwise call
:func:`register_envs`.
"""

from __future__ import annotations

import sys

__all__ = ["ENV_ID", "register_envs"]

#: Gymnasium id of :class:`letac.sim.env.TactileGraspEnv`.
ENV_ID = "letac/TactileGrasp-v0"


def register_envs() -> None:
    """Register ``letac/TactileGrasp-v0`` with Gymnasium (idempotent; imports gymnasium)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="letac.sim.env:TactileGraspEnv")


if "gymnasium" in sys.modules:
    register_envs()
