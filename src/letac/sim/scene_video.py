"""A video of the MuJoCo scene of an episode, beside the tactile video (``--scene-video``).

:class:`SceneRecorder` renders the world's scene offscreen (MuJoCo's renderer on an OpenGL
context: EGL or OSMesa from the system's packages, chosen by ``MUJOCO_GL``) at a fixed rate of
simulated time (``frames``; ``letac.runtime.media.write_images_video`` writes them as an MP4).
When no context can be made it raises
:class:`SceneVideoUnavailableError` with the reason and what to install, so the episode can go on
without it and say why.

The scene is drawn in the fingers' frame (the world's simulation frame): the gripper stays in the
picture and the obstacle moves past it.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from letac.errors import LetacError

if TYPE_CHECKING:
    from letac.sim.world import GraspWorld

__all__ = ["GL_HELP", "SceneRecorder", "SceneVideoUnavailableError", "prefer_headless_gl"]

#: What to install or set when no OpenGL context can be made.
GL_HELP = "set MUJOCO_GL=egl with Debian's libegl1 and libgl1-mesa-dri, or MUJOCO_GL=osmesa with libosmesa6"


class SceneVideoUnavailableError(LetacError):
    """No offscreen OpenGL context for MuJoCo's renderer (the message says why and what to do)."""


def prefer_headless_gl() -> None:
    """Choose EGL for MuJoCo's renderer when the user chose nothing and there is no display.
    Takes effect only before ``mujoco`` is first imported in the process."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


class SceneRecorder:
    """Frames of ``world``'s MuJoCo scene every 1 / ``fps`` s of simulated time, from the scene's
    ``side`` camera, ``height_px`` x ``width_px``."""

    def __init__(
        self, world: GraspWorld, *, fps: float = 30.0, height_px: int = 480, width_px: int = 640
    ) -> None:
        import mujoco

        self._world = world
        self._period_s = 1.0 / fps
        self.fps = fps
        self._next_s = 0.0
        self.frames: list[NDArray[np.uint8]] = []
        try:
            self._renderer = mujoco.Renderer(world.model, height_px, width_px)
        except Exception as exc:  # MuJoCo raises FatalError, PyOpenGL its own errors
            reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            backend = os.environ.get("MUJOCO_GL", "default (GLFW)")
            raise SceneVideoUnavailableError(
                f"no OpenGL context for the scene video (MUJOCO_GL={backend}: {reason}); {GL_HELP}"
            ) from None
        self._camera = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, "side")

    def capture(self) -> None:
        """Render a frame if the world's time has reached the next one (call it every tick)."""
        t = self._world.time_s
        if t + 1e-9 < self._next_s:
            return
        self._next_s = t + self._period_s
        self._renderer.update_scene(self._world.data, camera=self._camera)
        self.frames.append(self._renderer.render().copy())

    def close(self) -> None:
        """Free the OpenGL context."""
        self._renderer.close()
