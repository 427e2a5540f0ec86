"""Offscreen rendering of the two observation cameras (headless: EGL or OSMesa)."""

from __future__ import annotations

import weakref

import mujoco
import numpy as np

CAMERAS = ("wrist", "overhead")


class Cameras:
    def __init__(self, model: mujoco.MjModel, height: int, width: int):
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        self._option = mujoco.MjvOption()
        # Hide the helper sites (group 4) and the tool-centre marker from observations.
        self._option.sitegroup[:] = 0
        # Free the GL context before interpreter shutdown tears down what close() needs.
        weakref.finalize(self, self._renderer.close)

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        images = {}
        for name in CAMERAS:
            self._renderer.update_scene(data, camera=name, scene_option=self._option)
            images[name] = self._renderer.render()
        return images

    def close(self) -> None:
        self._renderer.close()
