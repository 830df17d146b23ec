"""Headless images of the scene from the paper's camera, and episode videos.

Rendering uses MuJoCo's offscreen OpenGL renderer on the backend chosen by
:mod:`quarc.sim._mj` (EGL, else OSMesa). The scene is lit by a headlight and one directional
light without shadows and rendered without multisampling: on a CPU (Mesa llvmpipe) shadows and
antialiasing cost 3-5x per frame (``docs/PERFORMANCE.md``).

A GL context with its ``MjrContext`` (every mesh uploaded, offscreen buffers of the model's
``offwidth`` x ``offheight``) costs ~53 MB of resident memory at 1920x1080, a renderer's own
state (abstract scene, options, camera) ~1.6 MB. So a :class:`Renderer` holds a context only
while it draws: each frame (and each segmentation) takes an idle context of its model's
:func:`render_signature` from the process's set, or makes one, and gives it back once the pixels
are read, released from the thread (an EGL context is current in one thread at a time), so that
a waiting world holds none and any thread may draw next (40 us per frame). All of it runs under
``MJ_LOCK``: a process has one context in use at a time and at most :data:`POOL_SIZE` idle ones
(one per signature drawn; every scene of the built-in suites has the same), however many worlds
it holds. A context that cannot be released (OSMesa), or that draws a model without a signature
(textures, height fields, skins, flexes), stays its renderer's until :meth:`Renderer.close`.
Frames and segmentations are those of a context of the world's own (``tests/test_render_lease.py``).
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import math
import os
import sys
import threading

import numpy as np

from quarc.errors import QuarcError
from quarc.sim._mj import MJ_LOCK, backend_note
from quarc.sim._mj import mujoco as _mujoco

mujoco = _mujoco()


class RenderError(QuarcError):
    """No headless OpenGL backend could be used."""


def _gl_context_class():
    """The GL context of the headless backend: ``MUJOCO_GL`` when set to egl or osmesa, else EGL.

    Chosen here rather than by :mod:`mujoco` at import time, so that rendering works even when
    ``mujoco`` was imported before :mod:`quarc.sim` without ``MUJOCO_GL``."""
    want = os.environ.get("MUJOCO_GL", "").strip().lower()
    errors = []
    for name in ([want] if want in ("egl", "osmesa") else []) + ["egl", "osmesa"]:
        try:
            if name == "egl":
                from mujoco.egl import GLContext  # the headless GL backend that works here, tried in turn
            else:
                from mujoco.osmesa import GLContext  # the fallback backend
            return GLContext, name
        except Exception as e:  # backend library missing or PYOPENGL_PLATFORM set otherwise
            errors.append(f"{name}: {type(e).__name__}: {e}")
    note = backend_note() or ""
    raise RenderError("no headless OpenGL backend could be loaded (" + "; ".join(errors) + "). " + note)


#: Idle GL contexts kept for the next frame of a model that draws the same (at most this many,
#: the least recently used freed first): a renderer takes one for each frame it draws and gives it
#: back right after, so that the process holds about as many contexts as it draws frames at once
#: (one: every frame is drawn under ``MJ_LOCK``) plus these, however many worlds it holds. Making
#: one uploads every mesh and allocates the offscreen buffers, 50-150 ms on a CPU renderer, while
#: scenes of different tasks differ only in poses, which the context does not hold.
POOL_SIZE = 4
_POOL: list[tuple[bytes, object, object]] = []  # (signature, GL context, MjrContext); under MJ_LOCK


#: Mesh fields of the collision structures (bounding-volume trees, octrees): addresses into the
#: model's arrays of all bodies, so they differ between scenes of another number of geoms, and no
#: GL context holds or reads them.
_NOT_DRAWN = ("mesh_bvhadr", "mesh_bvhnum", "mesh_octadr", "mesh_octnum")


#: Mesh and material arrays seen lately, with their digest: the scenes of a suite share their meshes
#: (the arm's), and comparing the arrays (memcmp) is ~30x cheaper than hashing them again.
_MESHES: list[tuple[tuple, bytes]] = []
_MESHES_KEPT = 4
_MESHES_LOCK = threading.Lock()


def _mesh_digest(model) -> bytes:
    """The digest of ``model``'s mesh and material arrays (not their collision trees): from a
    kept exact copy of arrays equal to them, else hashed (and kept)."""
    names = [n for n in sorted(dir(model)) if n.startswith(("mesh_", "mat_")) and n not in _NOT_DRAWN]
    arrays = tuple(np.ascontiguousarray(getattr(model, n)) for n in names)
    with _MESHES_LOCK:
        for i, (kept, digest) in enumerate(_MESHES):
            if len(kept) == len(arrays) and all(a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
                                                for a, b in zip(kept, arrays)):
                _MESHES.insert(0, _MESHES.pop(i))
                return digest
    h = hashlib.blake2b(digest_size=20)
    for name, a in zip(names, arrays):
        h.update(name.encode())
        h.update(a.tobytes())
    digest = h.digest()
    with _MESHES_LOCK:
        _MESHES.insert(0, (tuple(a.copy() for a in arrays), digest))
        del _MESHES[_MESHES_KEPT:]
    return digest


def render_signature(model) -> bytes | None:
    """A digest of everything of ``model`` that a MuJoCo GL context holds or was sized by: its
    meshes (but not their collision trees) and materials, its planes (their grids are display
    lists of the context), the visual settings (the offscreen buffer's size among them) and the
    statistics (extent) that fog and clipping derive from. None for models with textures, height
    fields, skins or flexes, whose contexts are never shared."""
    if model.ntex or model.nhfield or model.nskin or model.nflex:
        return None
    h = hashlib.blake2b(digest_size=20)
    h.update(_mesh_digest(model))
    for group in (model.vis.global_, model.vis.quality, model.vis.headlight, model.vis.map, model.vis.scale,
                  model.vis.rgba):
        for name in sorted(n for n in dir(group) if not n.startswith("_")):
            value = getattr(group, name)
            if not callable(value):
                h.update(f"{name}={np.asarray(value).tolist()!r};".encode())
    planes = np.flatnonzero(np.asarray(model.geom_type) == mujoco.mjtGeom.mjGEOM_PLANE.value)
    h.update(b"planes" + np.ascontiguousarray(model.geom_size[planes]).tobytes()
             + np.ascontiguousarray(model.geom_matid[planes]).tobytes())
    h.update(f"extent={model.stat.extent!r}".encode())  # the context's fog and shadow clipping scale with it
    return h.digest()


def _released(ctx) -> bool:
    """Make no context current in this thread, so that another thread may take ``ctx`` (a GL
    context is current in one thread at a time). Only EGL contexts are released, and shared."""
    mod = sys.modules.get(type(ctx).__module__)
    egl, display = getattr(mod, "EGL", None), getattr(mod, "EGL_DISPLAY", None)
    if egl is None or display is None or not hasattr(egl, "eglMakeCurrent"):
        return False
    return bool(egl.eglMakeCurrent(display, egl.EGL_NO_SURFACE, egl.EGL_NO_SURFACE, egl.EGL_NO_CONTEXT))


def _free(ctx, con) -> None:
    try:
        ctx.make_current()
        con.free()
    except Exception:  # the context may already be gone at interpreter exit
        pass
    ctx.free()


def pooled() -> list[tuple[bytes, object]]:
    """(signature, MjrContext) of each idle context kept, the most recently given back first."""
    with MJ_LOCK:
        return [(sig, con) for sig, _, con in _POOL]


@atexit.register  # registered after mujoco's GL backends, so it runs before they shut down
def free_pool() -> None:
    """Free every idle context kept (at exit, and for a caller that wants the GL memory back)."""
    with MJ_LOCK:
        while _POOL:
            _free(*_POOL.pop()[1:])


class Renderer:
    """Renders one model's fixed camera at any size up to the model's offscreen buffer
    (MuJoCo's offscreen framebuffer is sized by ``<visual><global offwidth/offheight>``).

    The renderer keeps what is its model's (the abstract scene, options, camera: small) and takes
    a GL context only for each frame it draws: an idle one of the same :func:`render_signature`
    from the process's set, else a new one, given back (released from this thread) when the
    frame is read. A context that cannot be released (OSMesa), or that draws a model without a
    signature (textures...), stays the renderer's until :meth:`close`, as every context did before.

    ``drawn``: an optional second (model, data) whose geoms are added to every frame
    (``mjv_addGeoms`` after ``mjv_updateScene``): the balls of ``fast`` mode, which are drawn
    but not simulated. Its kinematics are computed from its mocap poses before each frame."""

    def __init__(self, model, camera: int, drawn=None):
        self.model, self.camera = model, camera
        self.drawn = drawn if drawn is not None and drawn[0] is not None else None
        self._ctx = None  # the GL context while this renderer has one (during a frame, or kept)
        self._con = None
        self._last = None  # the MjrContext of the last frame
        self._own = False  # keep the context between frames (it cannot be released or shared)
        self._scene = None
        self._signature: bytes | None = None

    @property
    def last_context(self):
        """The MjrContext this renderer drew its last frame with (None before its first)."""
        return self._last

    @property
    def holds_context(self) -> bool:
        """Whether the renderer has a GL context now, between frames (see the class's notes)."""
        with MJ_LOCK:
            return self._ctx is not None

    def _setup(self) -> None:
        self._signature = render_signature(self.model)
        ngeom = self.model.ngeom + (self.drawn[0].ngeom if self.drawn else 0)
        self._scene = mujoco.MjvScene(self.model, maxgeom=max(1000, 2 * ngeom))
        self._opt = mujoco.MjvOption()
        self._pert = mujoco.MjvPerturb()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.camera

    def _take(self) -> None:
        """Make a GL context for this model current in this thread (under MJ_LOCK)."""
        if self._scene is None:
            self._setup()
        if self._ctx is not None:
            self._ctx.make_current()
            return
        for i, (sig, ctx, con) in enumerate(_POOL):
            if self._signature is not None and sig == self._signature:
                del _POOL[i]
                self._ctx, self._con = ctx, con
                self._ctx.make_current()
                break
        else:
            self._new_context(self.model.vis.global_)
        self._last = self._con
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)

    @contextlib.contextmanager
    def _frame(self):
        """A GL context of this model current for the block, under MJ_LOCK (one GL context current
        at a time in the process: episodes may run in threads), given back after it."""
        with MJ_LOCK:
            self._take()
            try:
                yield
            finally:
                self._give()

    def _give(self) -> None:
        """After a frame: give the context back to the idle set, released from this thread."""
        if self._ctx is None or self._own:
            return
        if self._signature is None or not _released(self._ctx):
            self._own = True  # today's behaviour for it: the renderer's until closed
            return
        _POOL.insert(0, (self._signature, self._ctx, self._con))
        self._ctx = self._con = None
        while len(_POOL) > POOL_SIZE:
            _free(*_POOL.pop()[1:])

    def _new_context(self, g) -> None:
        cls, name = _gl_context_class()
        try:
            self._ctx = cls(g.offwidth, g.offheight)
            self._ctx.make_current()
            self._con = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        except Exception as e:  # the GL context could not be made
            self._ctx = self._con = None
            note = backend_note() or ""
            raise RenderError(f"cannot render headless with {name} ({type(e).__name__}: {e}). {note}".strip()) from e

    def render(self, data, width: int, height: int) -> np.ndarray:
        """An (height, width, 3) uint8 RGB image."""
        width, height = self._fits(width, height)
        with self._frame():
            return self._render(data, width, height)

    def segment(self, data, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """What each pixel of the ``width`` x ``height`` image shows: ``(seg, owner)``, ``seg`` an
        (height, width) int array of indices into ``owner`` (-1: background), ``owner`` an (n, 2)
        array of (model, geom id) per drawn geom, model 0 the scene's model and 1 the drawn model
        of ``fast`` mode's balls (MuJoCo's segmentation rendering: each geom in a flat colour that
        encodes its index in the frame's scene)."""
        width, height = self._fits(width, height)
        with self._frame():
            flags = self._scene.flags
            seg_flag, id_flag = mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_IDCOLOR
            flags[seg_flag] = flags[id_flag] = 1
            try:
                rgb = self._render(data, width, height)
            finally:
                flags[seg_flag] = flags[id_flag] = 0
            n = self._scene.ngeom
            owner = np.full((n, 2), -1, dtype=np.int64)
            for i in range(n):
                g = self._scene.geoms[i]
                if g.objtype == mujoco.mjtObj.mjOBJ_GEOM.value and 0 <= g.segid < n:
                    owner[g.segid] = (int(i >= self._n_main), g.objid)
        ids = rgb[..., 0].astype(np.int64) + (rgb[..., 1].astype(np.int64) << 8) + (rgb[..., 2].astype(np.int64) << 16)
        ids -= 1
        ids[(ids < 0) | (ids >= n)] = -1
        return ids, owner

    def _fits(self, width, height) -> tuple[int, int]:
        width, height = int(width), int(height)
        g = self.model.vis.global_
        if width > g.offwidth or height > g.offheight or width < 1 or height < 1:
            raise RenderError(f"{width}x{height} does not fit the scene's offscreen buffer ({g.offwidth}x{g.offheight}); "
                              "build the world with width/height at least that large")
        return width, height

    def _render(self, data, width: int, height: int) -> np.ndarray:
        """The frame, with this renderer's context current (under MJ_LOCK)."""
        cat = mujoco.mjtCatBit.mjCAT_ALL.value
        mujoco.mjv_updateScene(self.model, data, self._opt, self._pert, self._cam, cat, self._scene)
        self._n_main = self._scene.ngeom  # geoms after this index come from the drawn model
        if self.drawn:
            dm, dd = self.drawn
            mujoco.mj_kinematics(dm, dd)
            mujoco.mjv_addGeoms(dm, dd, self._opt, self._pert, cat, self._scene)
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, self._scene, self._con)
        out = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(out, None, rect, self._con)
        return np.flipud(out).copy()

    def close(self) -> None:
        with MJ_LOCK:
            self._close()

    def _close(self) -> None:
        if self._own and self._ctx is not None:
            _free(self._ctx, self._con)
            self._ctx = self._con = None
        self._own = False
        self._give()


class VideoWriter:
    """An mp4 of an episode (imageio with its bundled ffmpeg), one frame every 1/fps s of
    simulated time."""

    def __init__(self, path, fps: int = 25, size: tuple[int, int] = (960, 540)):
        import imageio.v2 as imageio  # imageio and ffmpeg: only when a video is recorded

        self.path, self.fps, self.size = str(path), fps, size
        self._w = imageio.get_writer(self.path, fps=fps, codec="libx264", quality=6, macro_block_size=2,
                                     ffmpeg_log_level="error")
        self.frames = 0

    def add(self, rgb: np.ndarray) -> None:
        self._w.append_data(rgb)
        self.frames += 1

    def close(self) -> None:
        if self._w is not None:
            self._w.close()
            self._w = None


def project(model, data, camera: int, point, width: int, height: int) -> tuple[float, float]:
    """Pixel (column, row from the top) where the world ``point`` appears in a ``width`` x
    ``height`` image of ``camera`` (MuJoCo cameras look along their -z axis, +y up)."""
    pos = data.cam_xpos[camera]
    R = data.cam_xmat[camera].reshape(3, 3)
    p = R.T @ (np.asarray(point, float) - pos)
    f = (height / 2) / math.tan(math.radians(model.cam_fovy[camera]) / 2)
    return width / 2 + f * p[0] / -p[2], height / 2 - f * p[1] / -p[2]
