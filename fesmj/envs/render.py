"""Offscreen frames of a simulation through MuJoCo's renderer (``mujoco.Renderer``).

MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when it first makes a context: ``egl`` (a GPU
or Mesa's EGL, headless), ``osmesa`` (software) or ``glfw`` (a window system, the default). On a
machine without a display set ``MUJOCO_GL=egl`` (or ``osmesa``) before the first frame; without a
backend that works, :class:`Renderer` raises a :class:`~fesmj.errors.ParameterError` naming
``MUJOCO_GL`` and the values to try, instead of MuJoCo's OpenGL traceback.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from fesmj.errors import ParameterError

BACKENDS = ("egl", "osmesa", "glfw")


class Renderer:
    """``height`` x ``width`` RGB frames of ``model`` (the default free camera)."""

    def __init__(self, model: mujoco.MjModel, height: int = 240, width: int = 320):
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:
            raise ParameterError(
                "MUJOCO_GL",
                os.environ.get("MUJOCO_GL"),
                f"an OpenGL backend that works here, one of {BACKENDS} (headless: egl or osmesa), "
                f"set before the first frame; MuJoCo said: {type(exc).__name__}: {exc}",
            ) from exc

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """One frame (uint8, height x width x 3) of ``data``'s current state."""
        self._renderer.update_scene(data)
        return self._renderer.render()

    def close(self) -> None:
        self._renderer.close()
