"""Connecting to Ray, the optional cluster back end of ``letac collect`` and ``letac evaluate``.

Ray is an optional extra (``pip install 'letac[ray]'``); it is imported only here, only when a
user passes ``--ray-address``. Failures to import or to reach a cluster become one-line errors
that say what to do instead of Ray's own tracebacks.
"""

from __future__ import annotations

from typing import Any

from letac.errors import ConfigError, DeviceError

__all__ = ["connect_ray"]


def connect_ray(address: str) -> Any:
    """Import Ray and connect to ``address`` ("auto", "ray://host:port", or "local" for a new
    single-machine instance); return the ``ray`` module."""
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "--ray-address needs Ray, which is not installed: pip install 'letac[ray]'"
        ) from None
    try:
        ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DeviceError(
            f"no Ray cluster reachable at {address!r} ({first}); start one with `ray start --head`, "
            "pass --ray-address local for a single-machine instance, or use --workers"
        ) from None
    return ray
