"""Off-screen rendering of the CLEVR-Robot scene from the original's fixed camera.

The camera is a MuJoCo free camera with the pose the original inherited from its bootstrap model
(azimuth 90, elevation -45, fovy 45, lookat and distance measured on MuJoCo 4.0.1): it looks
along +y from the -y side, so +x is image-right and +y (the language's "front") is image-up.

Two qualities:

* ``"fast"`` (default): render directly at the observation resolution, no shadow maps. About
  2 ms per 64x64 frame on a software (Mesa) renderer.
* ``"original"``: render 300x300 with shadow maps and resize with cubic interpolation, as the
  original did (``cv2.resize``, ``INTER_CUBIC``). 20-40 ms per frame on a software renderer.

The GL context is created lazily, in the process that renders, on the first frame.
"""

from __future__ import annotations

import os
import sys

import mujoco
import numpy as np
from numpy.typing import NDArray

CAMERA_AZIMUTH = 90.0
CAMERA_ELEVATION = -45.0
CAMERA_LOOKAT = (-0.12055, 0.21908, -0.23548)
CAMERA_DISTANCE = 2.37377
TOP_DOWN_ELEVATION = -90.0
ORIGINAL_RENDER_SIZE = 300
RENDER_QUALITIES: tuple[str, ...] = ("fast", "original")


class RenderError(RuntimeError):
    """No OpenGL context could be created for off-screen rendering."""


def make_camera(top_down: bool = False) -> mujoco.MjvCamera:
    """The observation camera (a free camera with the original's hard-coded pose)."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.azimuth = CAMERA_AZIMUTH
    camera.elevation = TOP_DOWN_ELEVATION if top_down else CAMERA_ELEVATION
    camera.lookat[:] = CAMERA_LOOKAT
    camera.distance = CAMERA_DISTANCE
    return camera


def plane_homography(
    model: mujoco.MjModel, height: float, top_down: bool = False
) -> NDArray[np.float64]:
    """The observation camera's map from the horizontal plane ``z = height`` to the image.

    ``H @ (x, y, 1)`` is ``w * (u, v, 1)`` with ``(u, v)`` the point's image position in
    normalised coordinates: -1 and 1 are the left and right (top and bottom) edges of the
    frame, as ``torch.nn.functional.grid_sample`` reads them with ``align_corners=False``;
    the same at every square resolution. The pose is MuJoCo's own (``mjv_updateScene`` with
    :func:`make_camera`; mono rendering looks from between the two stereo eyes), so no GL
    context is needed.

    Args:
        model: The compiled scene.
        height: The plane's height (object centres: table height plus radius).
        top_down: The top-down camera instead of the observation camera.
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = mujoco.MjvScene(model, maxgeom=100)
    everything = int(mujoco.mjtCatBit.mjCAT_ALL)
    mujoco.mjv_updateScene(
        model,
        data,
        mujoco.MjvOption(),
        mujoco.MjvPerturb(),
        make_camera(top_down),
        everything,
        scene,
    )
    eyes = [scene.camera[0], scene.camera[1]]
    centre = np.mean([np.asarray(e.pos, dtype=np.float64) for e in eyes], axis=0)
    forward = np.asarray(eyes[0].forward, dtype=np.float64)
    up = np.asarray(eyes[0].up, dtype=np.float64)
    right = np.cross(forward, up)
    cam = eyes[0]
    half_h = (cam.frustum_top - cam.frustum_bottom) / 2
    mid_v = (cam.frustum_top + cam.frustum_bottom) / 2
    half_w = cam.frustum_width or half_h  # 0: from the (square) aspect ratio

    def row(axis: NDArray[np.float64]) -> NDArray[np.float64]:  # axis . (p - centre), p on z=h
        return np.array([axis[0], axis[1], axis[2] * height - axis @ centre])

    depth = row(forward)
    u = (cam.frustum_near * row(right) - cam.frustum_center * depth) / half_w
    v = -(cam.frustum_near * row(up) - mid_v * depth) / half_h
    return np.stack([u, v, depth])


def object_plane_homography() -> NDArray[np.float64]:
    """:func:`plane_homography` of the observation camera on the plane of the objects' centres
    (table height plus radius), for the default scene: where an object at table (x, y) is
    drawn."""
    from curiosity.env.physics import ClevrPhysics
    from curiosity.world import OBJECT_RADIUS, TABLE_HEIGHT

    return plane_homography(ClevrPhysics().model, TABLE_HEIGHT + OBJECT_RADIUS)


def _gl_help(error: BaseException) -> str:
    backend = os.environ.get("MUJOCO_GL", "<unset>")
    return (
        f"cannot create an OpenGL context for off-screen rendering (MUJOCO_GL={backend}): "
        f"{error}. On a headless Linux machine install Mesa's EGL (Debian/Ubuntu: "
        "`apt-get install libegl1 libgl1-mesa-dri`) and set MUJOCO_GL=egl, or install "
        "libosmesa6 and set MUJOCO_GL=osmesa; MUJOCO_GL must be set before mujoco is imported. "
        "State observations (obs_type='state') need no rendering."
    )


def load_triton_first() -> None:
    """Make sure ``triton`` is never loaded after a GL context: import it now if it can still go
    first, else keep it out of the process.

    Mesa's software renderer (llvmpipe, behind EGL on a CPU-only machine) and ``triton``
    (imported by torch the first time an optimiser is created) each carry their own LLVM; when
    triton is loaded second, the process crashes with a segmentation fault. So before this
    package's first GL context, triton (when installed) is imported; and when the process
    already holds Mesa's LLVM (a GL context made elsewhere first, e.g. the user's own
    ``mujoco.Renderer``), triton is blocked instead: torch then runs without it, as it does on
    any machine where triton is not installed (this project never compiles kernels).
    """
    import importlib.util

    if "triton" in sys.modules:
        return
    if _mesa_llvm_loaded():
        sys.modules["triton"] = None  # type: ignore[assignment]  # import triton -> ImportError
        return
    if importlib.util.find_spec("triton") is not None:
        try:
            import triton  # noqa: F401
        except Exception:  # noqa: BLE001 - a broken triton is torch's problem, not ours
            pass


def _mesa_llvm_loaded() -> bool:
    """Whether Mesa's LLVM (llvmpipe) is already mapped into this process."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as maps:
            return any("libLLVM" in line or "libgallium" in line for line in maps)
    except OSError:
        return False


class SceneRenderer:
    """Renders RGB frames of a :class:`~curiosity.env.physics.ClevrPhysics` state.

    Args:
        model: The compiled model.
        resolution: Output frame size (square).
        quality: ``"fast"`` or ``"original"`` (see the module docstring).
        top_down: Look straight down instead of at 45 degrees.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        resolution: int,
        quality: str = "fast",
        top_down: bool = False,
    ) -> None:
        if quality not in RENDER_QUALITIES:
            raise ValueError(f"unknown render quality {quality!r}; expected {RENDER_QUALITIES}")
        self.model = model
        self.resolution = int(resolution)
        self.quality = quality
        self.camera = make_camera(top_down)
        self._size = ORIGINAL_RENDER_SIZE if quality == "original" else self.resolution
        self._renderer: mujoco.Renderer | None = None

    def _ensure(self) -> mujoco.Renderer:
        if self._renderer is None:
            load_triton_first()
            try:
                self._renderer = mujoco.Renderer(self.model, self._size, self._size)
            except Exception as error:  # noqa: BLE001 - any GL failure becomes one clear error
                raise RenderError(_gl_help(error)) from error
        return self._renderer

    def render(
        self, data: mujoco.MjData, out: NDArray[np.uint8] | None = None
    ) -> NDArray[np.uint8]:
        """Render the current state as an (H, W, 3) uint8 array.

        Args:
            data: The state (of this renderer's model, or of any model compiled from the same
                scene).
            out: Where to write the frame (C-contiguous, uint8); None: a fresh array.
        """
        renderer = self._ensure()
        renderer.update_scene(data, camera=self.camera)
        if self._size == self.resolution:
            return renderer.render(out=out)
        import cv2

        frame = cv2.resize(
            renderer.render(), (self.resolution, self.resolution), interpolation=cv2.INTER_CUBIC
        )
        if out is None:
            return frame
        out[...] = frame
        return out

    def close(self) -> None:
        """Release the GL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
