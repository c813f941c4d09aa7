"""CLI commands for real devices: ``letac sim wsg50-server`` (its benchmark: ``letac bench wsg50``).

Heavy imports happen inside the command functions (the CLI imports this module at start).
"""

from __future__ import annotations

import typer

from letac.cli.main import CliGroups
from letac.errors import InputError


def register(groups: CliGroups) -> None:
    """Add this module's commands to the CLI groups."""
    groups.sim.command("wsg50-server")(wsg50_server)


def wsg50_server(
    port: int = typer.Option(
        10000, "--port", help="TCP port (0: any free port; the real gripper uses 1000)."
    ),
    host: str = typer.Option(
        "127.0.0.1", "--host", help="Address to bind; loopback unless you mean to expose it."
    ),
    object_width_mm: float | None = typer.Option(
        None, "--object-width-mm", help="Put a spring object of this free width (mm) between the fingers."
    ),
    object_stiffness_n_mm: float = typer.Option(
        5.0, "--object-stiffness-n-mm", help="Its stiffness in N/mm."
    ),
    script: bool = typer.Option(
        True, "--script/--no-script", help="Answer the script-mode commands 0xB0-0xB2."
    ),
    referenced: bool = typer.Option(
        True, "--referenced/--unreferenced", help="Start homed, or require homing."
    ),
    initial_width_mm: float = typer.Option(110.0, "--initial-width-mm", help="Finger width at start (mm)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the force-reading noise."),
    duration_s: float | None = typer.Option(None, "--duration-s", help="Stop after this many seconds."),
) -> None:
    """Run a protocol-exact simulated WSG 50 gripper on a TCP socket until Ctrl-C."""
    import threading

    from letac.hardware.wsg50.sim_server import (
        SpringObject,
        WSG50ServerConfig,
        WSG50SimDevice,
        WSG50SimServer,
    )

    config = WSG50ServerConfig(
        host=host,
        port=port,
        script_mode=script,
        referenced=referenced,
        initial_width_mm=initial_width_mm,
        seed=seed,
    )
    obj = SpringObject(object_width_mm, object_stiffness_n_mm) if object_width_mm is not None else None
    server = WSG50SimServer(WSG50SimDevice(config, obj))
    bound_host, bound_port = server.bind()
    if host not in ("127.0.0.1", "localhost", "::1"):
        typer.echo(f"warning: the simulated gripper is reachable from the network on {host}", err=True)
    typer.echo(f"simulated WSG 50 listening on {bound_host}:{bound_port}", nl=True)
    import sys

    sys.stdout.flush()
    timer: threading.Timer | None = None
    if duration_s is not None:
        if duration_s <= 0:
            raise InputError("--duration-s must be > 0")
        timer = threading.Timer(duration_s, server.close)
        timer.daemon = True
        timer.start()
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        if timer is not None:
            timer.cancel()
        server.close()
