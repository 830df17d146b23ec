"""Importing MuJoCo the one way the project does: choose the headless GL backend first.

``MUJOCO_GL`` is read once, when :mod:`mujoco` is imported, so it must be set before that. When
it is unset we use EGL (Mesa llvmpipe on a CPU) if an EGL device can be initialised, else OSMesa
if its library is installed, and say so on stderr; when neither works rendering raises
:class:`quarc.sim.render.RenderError` with what to install, while physics keeps working.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading

_BACKEND_NOTE: str | None = None

#: Held around the MuJoCo calls that are not safe from several threads at once: compiling a
#: spec and everything on an OpenGL context (episodes may run in threads, quarc eval --concurrency).
#: Stepping separate MjData needs no lock.
MJ_LOCK = threading.RLock()


def _egl_works() -> tuple[bool, str]:
    """Try to initialise an EGL device display with plain ctypes (no PyOpenGL, no mujoco)."""
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError as e:
        return False, f"libEGL.so.1 not found ({e})"
    try:
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        q = egl.eglGetProcAddress(b"eglQueryDevicesEXT")
        g = egl.eglGetProcAddress(b"eglGetPlatformDisplayEXT")
        if not q or not g:
            return False, "EGL has no device extension"
        query = ctypes.CFUNCTYPE(ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p),
                                 ctypes.POINTER(ctypes.c_int))(q)
        get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(g)
        devices = (ctypes.c_void_p * 8)()
        n = ctypes.c_int(0)
        if not query(8, devices, ctypes.byref(n)) or n.value == 0:
            return False, "no EGL device"
        egl.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
        egl.eglTerminate.argtypes = [ctypes.c_void_p]
        for i in range(n.value):
            dpy = get_display(0x313F, devices[i], None)  # EGL_PLATFORM_DEVICE_EXT
            major, minor = ctypes.c_int(), ctypes.c_int()
            if dpy and egl.eglInitialize(dpy, ctypes.byref(major), ctypes.byref(minor)):
                egl.eglTerminate(dpy)
                return True, f"EGL {major.value}.{minor.value}"
        return False, "no EGL device could be initialised"
    except Exception as e:  # pragma: no cover - depends on the machine's drivers
        return False, f"EGL probe failed: {e}"


def choose_backend() -> str:
    """Set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) if unset; return the backend in use."""
    global _BACKEND_NOTE
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen:
        return chosen
    ok, why = _egl_works()
    if ok:
        os.environ["MUJOCO_GL"] = "egl"
        return "egl"
    if ctypes.util.find_library("OSMesa"):
        os.environ["MUJOCO_GL"] = "osmesa"
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        _BACKEND_NOTE = f"quarc: EGL is not usable ({why}); rendering with OSMesa, which is slower"
        print(_BACKEND_NOTE, file=sys.stderr)
        return "osmesa"
    os.environ["MUJOCO_GL"] = "egl"  # physics still works; rendering will explain
    _BACKEND_NOTE = (f"neither EGL ({why}) nor OSMesa (libOSMesa not found) can render headless; "
                     "install Mesa's EGL (libegl1, libgl1-mesa-dri) or OSMesa (libosmesa6), "
                     "or set MUJOCO_GL")
    return "none"


def backend_note() -> str | None:
    return _BACKEND_NOTE


def mujoco():
    """The :mod:`mujoco` module, imported after choosing the GL backend."""
    if "mujoco" not in sys.modules:
        choose_backend()
    import mujoco as _m  # heavy: the one import of MuJoCo, after the GL backend is chosen

    return _m
