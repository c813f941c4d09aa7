"""Real devices (L3): WSG 50 protocol and client, a simulated WSG 50 server, tactile cameras, arms.

Entry points for the command line and the runtime:

* :func:`open_gripper` (``"wsg50://HOST:PORT?timeout=1&mode=script&rate=30&speed=50"``) returns a
  connected :class:`~letac.hardware.wsg50.gripper.WSG50Gripper` (a ``letac.interfaces.Gripper``);
* :func:`open_sensor` (``"uvc:0"``, ``"uvc:/dev/v4l/by-id/NAME"``, ``"uvc:gelsight"``,
  ``"video:FILE"``, ``"replay:FOLDER"``, each with optional ``?crop=0.15&size=320x240&fps=25
  &loop=1&realtime=0``) returns a ``letac.interfaces.TactileSensor``.

Both have a ``close()``; call it when done (it announces the disconnect to the gripper, which
otherwise goes into FAST STOP). Submodules are imported lazily, so importing this package
touches no device and pulls in neither OpenCV nor the arm drivers.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any
from urllib.parse import parse_qs, unquote, urlsplit

from letac.errors import InputError

if TYPE_CHECKING:
    from letac.hardware.tactile_camera import OpenCVTactileCamera, ReplayTactileSensor
    from letac.hardware.wsg50.gripper import WSG50Gripper

__all__ = [
    "WSG50",
    "OpenCVTactileCamera",
    "ReplayTactileSensor",
    "SimulatedArm",
    "WSG50Gripper",
    "WSG50SimServer",
    "open_gripper",
    "open_sensor",
    "parse_gripper_url",
    "parse_sensor_spec",
]

_LAZY = {
    "WSG50": "letac.hardware.wsg50.client",
    "WSG50Gripper": "letac.hardware.wsg50.gripper",
    "WSG50SimServer": "letac.hardware.wsg50.sim_server",
    "OpenCVTactileCamera": "letac.hardware.tactile_camera",
    "ReplayTactileSensor": "letac.hardware.tactile_camera",
    "SimulatedArm": "letac.hardware.arm",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'letac.hardware' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def _options(query: str, allowed: dict[str, str], where: str) -> dict[str, str]:
    parsed = parse_qs(query, keep_blank_values=True)
    out: dict[str, str] = {}
    for key, values in parsed.items():
        if key not in allowed:
            raise InputError(
                f"{where}: unknown option {key!r}; valid options are {', '.join(sorted(allowed))}"
            )
        out[key] = values[-1]
    return out


def _number(options: dict[str, str], key: str, default: float, where: str) -> float:
    if key not in options:
        return default
    try:
        return float(options[key])
    except ValueError:
        raise InputError(f"{where}: option {key}={options[key]!r} is not a number") from None


def _flag(options: dict[str, str], key: str, default: bool, where: str) -> bool:
    if key not in options:
        return default
    value = options[key].lower()
    if value in ("1", "true", "yes", "on", ""):
        return True
    if value in ("0", "false", "no", "off"):
        return False
    raise InputError(f"{where}: option {key}={options[key]!r} must be 0 or 1")


_GRIPPER_OPTIONS = {
    "timeout": "reply timeout in s (default 1.0)",
    "motion_timeout": "timeout for the end of a motion in s (default 20)",
    "mode": "script (default) or move",
    "rate": "script-mode goal rate in Hz (default 30)",
    "speed": "default finger speed in mm/s (default 50)",
    "ack": "acknowledge faults on connect, 1 (default) or 0",
}


def parse_gripper_url(url: str) -> dict[str, Any]:
    """Split ``wsg50://HOST[:PORT][?options]`` into WSG50 and adapter arguments (no connection)."""
    where = f"gripper {url!r}"
    parts = urlsplit(url)
    if parts.scheme != "wsg50":
        raise InputError(
            f"{where}: unknown scheme {parts.scheme!r}; use wsg50://HOST:PORT (e.g. wsg50://192.168.1.20:1000)"
        )
    if not parts.hostname:
        raise InputError(f"{where}: no host; use wsg50://HOST:PORT")
    try:
        port = parts.port if parts.port is not None else 1000
    except ValueError:
        raise InputError(f"{where}: the port must be a number in 0..65535") from None
    options = _options(parts.query, _GRIPPER_OPTIONS, where)
    mode = options.get("mode", "script")
    if mode not in ("script", "move"):
        raise InputError(f"{where}: mode must be script or move, got {mode!r}")
    rate_hz = _number(options, "rate", 30.0, where)
    timeout_s = _number(options, "timeout", 1.0, where)
    motion_timeout_s = _number(options, "motion_timeout", 20.0, where)
    speed = _number(options, "speed", 50.0, where)
    if not (0 < rate_hz <= 5000 and timeout_s > 0 and motion_timeout_s > 0 and 0 < speed <= 420):
        raise InputError(f"{where}: need 0 < rate <= 5000, timeout > 0, motion_timeout > 0, 0 < speed <= 420")
    return {
        "host": parts.hostname,
        "port": port,
        "timeout_s": timeout_s,
        "motion_timeout_s": motion_timeout_s,
        "mode": mode,
        "rate_hz": rate_hz,
        "default_speed_mm_s": speed,
        "acknowledge_on_connect": _flag(options, "ack", True, where),
    }


def open_gripper(url: str) -> WSG50Gripper:
    """Connect to the gripper named by ``url`` and return it as a ``letac.interfaces.Gripper``.

    ``wsg50://HOST:PORT`` with options ``timeout`` (s), ``motion_timeout`` (s), ``mode``
    (``script``: stream goals through the gripper's Lua script, the paper's setup; ``move``: MOVE
    commands, for grippers without the script), ``rate`` (Hz), ``speed`` (mm/s) and ``ack``.
    Connection problems raise ``letac.errors.DeviceError`` subclasses. Call ``close()`` when done.
    """
    from letac.hardware.wsg50.client import WSG50
    from letac.hardware.wsg50.gripper import WSG50Gripper

    args = parse_gripper_url(url)
    client = WSG50(
        args["host"],
        args["port"],
        args["timeout_s"],
        motion_timeout_s=args["motion_timeout_s"],
        acknowledge_on_connect=args["acknowledge_on_connect"],
        default_speed_mm_s=args["default_speed_mm_s"],
    )
    client.connect()
    return WSG50Gripper(
        client, mode=args["mode"], rate_hz=args["rate_hz"], default_speed_mm_s=args["default_speed_mm_s"]
    )


_SENSOR_OPTIONS = {
    "crop": "border fraction cut from each side (default 0.15 for cameras/videos, 0 for replays)",
    "size": "output WIDTHxHEIGHT (default 320x240)",
    "fps": "nominal frame rate (default 25)",
    "loop": "restart videos/replays at the end, 0 (default) or 1",
    "realtime": "play videos at their own rate instead of one frame per read, 0 (default) or 1",
    "timeout": "seconds to wait for a camera frame (default 2)",
}


def parse_sensor_spec(spec: str) -> dict[str, Any]:
    """Split ``KIND:TARGET[?options]`` (kind uvc, video or replay) into its parts (opens nothing)."""
    where = f"sensor {spec!r}"
    kind, sep, rest = spec.partition(":")
    if not sep or kind not in ("uvc", "video", "replay"):
        raise InputError(
            f"{where}: use uvc:DEVICE, video:FILE or replay:FOLDER (e.g. uvc:0, video:grasp.mp4)"
        )
    target, _, query = rest.partition("?")
    target = unquote(target)
    if not target:
        raise InputError(f"{where}: nothing after '{kind}:'; name the device, file or folder")
    options = _options(query, _SENSOR_OPTIONS, where)
    size = options.get("size", "320x240")
    try:
        width_text, height_text = size.lower().split("x")
        width_px, height_px = int(width_text), int(height_text)
    except ValueError:
        raise InputError(f"{where}: size must be WIDTHxHEIGHT such as 320x240, got {size!r}") from None
    crop = _number(options, "crop", 0.0 if kind == "replay" else 0.15, where)
    fps = _number(options, "fps", 25.0, where)
    if not (0.0 <= crop < 0.5 and fps > 0 and width_px > 0 and height_px > 0):
        raise InputError(f"{where}: need 0 <= crop < 0.5, fps > 0 and a positive size")
    return {
        "kind": kind,
        "target": target,
        "crop_fraction": crop,
        "width_px": width_px,
        "height_px": height_px,
        "fps": fps,
        "loop": _flag(options, "loop", False, where),
        "realtime": _flag(options, "realtime", False, where),
        "timeout_s": _number(options, "timeout", 2.0, where),
    }


def open_sensor(spec: str) -> OpenCVTactileCamera | ReplayTactileSensor:
    """Open the tactile source named by ``spec`` as a ``letac.interfaces.TactileSensor``.

    ``uvc:DEVICE`` (index ``0``, ``/dev/videoN``, a ``/dev/v4l/by-id`` path or bare name, or
    ``gelsight`` for the first GelSight camera found), ``video:FILE`` (a recorded video),
    ``replay:FOLDER`` (a folder of images). Options: ``crop``, ``size``, ``fps``, ``loop``,
    ``realtime``, ``timeout`` (see :func:`parse_sensor_spec`). Call ``close()`` when done.
    """
    from letac.hardware.tactile_camera import (
        CameraConfig,
        OpenCVTactileCamera,
        ReplayTactileSensor,
        resolve_camera_device,
    )

    args = parse_sensor_spec(spec)
    if args["kind"] == "replay":
        return ReplayTactileSensor(
            args["target"],
            fps=args["fps"],
            loop=args["loop"],
            frame_size_px=(args["height_px"], args["width_px"]),
            crop_fraction=args["crop_fraction"],
        )
    config = CameraConfig(
        crop_fraction=args["crop_fraction"],
        width_px=args["width_px"],
        height_px=args["height_px"],
        fps=args["fps"],
    )
    if args["kind"] == "video":
        return OpenCVTactileCamera(
            args["target"],
            config,
            is_file=True,
            loop=args["loop"],
            realtime=args["realtime"],
            timeout_s=args["timeout_s"],
        )
    device = resolve_camera_device(args["target"])
    return OpenCVTactileCamera(device, config, is_file=False, timeout_s=args["timeout_s"])
