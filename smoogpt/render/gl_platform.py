"""Choosing the offscreen OpenGL platform (EGL or OSMesa) before anything imports OpenGL.

PyOpenGL binds to one platform when it is first imported, from the environment variable
`PYOPENGL_PLATFORM`, and pyrender reads the same variable each time it makes a renderer.
`ensure_platform()` therefore runs before the renderer imports pyrender:

1. an existing `PYOPENGL_PLATFORM` is respected (a user who set it knows their machine);
2. otherwise EGL is used when libEGL can open a device display (Mesa's llvmpipe counts, so
   this works on a machine without GPU or display);
3. otherwise OSMesa, when libOSMesa is installed;
4. otherwise `RendererUnavailableError` names the Debian packages to install.

Threads: an EGL context works only in the thread that made it, and pyrender's EGL
platform calls `eglTerminate` on the shared device display when a renderer is deleted,
which would pull the display from under a renderer alive in another thread. The video
renderer therefore does all its OpenGL work on one dedicated thread that keeps its
renderers alive between calls (`skeleton_video._RenderThread`), holding `GL_LOCK` while it
works, so Gradio's worker threads can call it one after another or at the same time.
OSMesa would tolerate cross-thread use, but the same discipline keeps both platforms safe.

    from smoogpt.render.gl_platform import ensure_platform
    ensure_platform()   # "egl" or "osmesa"; then `import pyrender`
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import sys
import threading

logger = logging.getLogger(__name__)

ENV_VAR = "PYOPENGL_PLATFORM"
SUPPORTED_PLATFORMS = ("egl", "osmesa")
APT_PACKAGES = ("libosmesa6", "libegl1", "libegl-mesa0", "libgl1-mesa-dri")

# Held while any pyrender renderer exists in this process (see the module docstring).
GL_LOCK = threading.RLock()

_EGL_PLATFORM_DEVICE_EXT = 0x313F
_decision_lock = threading.Lock()
_chosen: str | None = None


class RendererUnavailableError(RuntimeError):
    """No offscreen OpenGL platform can be used on this machine (a setup problem)."""


def _egl_device_display_works() -> bool:
    """Whether libEGL lists a device and can initialise a display on it (what pyrender does)."""
    try:
        lib = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return False
    get_proc = lib.eglGetProcAddress
    get_proc.restype = ctypes.c_void_p
    get_proc.argtypes = [ctypes.c_char_p]
    query_addr = get_proc(b"eglQueryDevicesEXT")
    display_addr = get_proc(b"eglGetPlatformDisplayEXT")
    if not query_addr or not display_addr:
        return False
    query_devices = ctypes.CFUNCTYPE(
        ctypes.c_uint, ctypes.c_int, ctypes.POINTER(ctypes.c_void_p), ctypes.POINTER(ctypes.c_int)
    )(query_addr)
    get_display = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_uint, ctypes.c_void_p, ctypes.c_void_p)(
        display_addr
    )
    devices = (ctypes.c_void_p * 16)()
    count = ctypes.c_int(0)
    if not query_devices(16, devices, ctypes.byref(count)) or count.value < 1:
        return False
    display = get_display(_EGL_PLATFORM_DEVICE_EXT, devices[0], None)
    if not display:
        return False
    lib.eglInitialize.restype = ctypes.c_uint
    lib.eglInitialize.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)]
    lib.eglTerminate.restype = ctypes.c_uint
    lib.eglTerminate.argtypes = [ctypes.c_void_p]
    major, minor = ctypes.c_int(0), ctypes.c_int(0)
    if not lib.eglInitialize(display, ctypes.byref(major), ctypes.byref(minor)):
        return False
    lib.eglTerminate(display)
    return True


def _osmesa_available() -> bool:
    if ctypes.util.find_library("OSMesa"):
        return True
    try:
        ctypes.CDLL("libOSMesa.so.8")
    except OSError:
        return False
    return True


def ensure_platform() -> str:
    """Set `PYOPENGL_PLATFORM` (if unset) and return the platform the renderer will use.

    Returns:
        "egl" or "osmesa".
    Raises:
        RendererUnavailableError: the variable names an unsupported platform, or neither
            EGL nor OSMesa can be used here.
    """
    global _chosen
    with _decision_lock:
        if _chosen is not None:
            return _chosen
        requested = os.environ.get(ENV_VAR, "").strip().lower()
        if requested:
            if requested not in SUPPORTED_PLATFORMS:
                raise RendererUnavailableError(
                    f"{ENV_VAR}={requested!r} is not an offscreen platform this renderer supports; "
                    f"use one of {SUPPORTED_PLATFORMS} or unset it"
                )
            _chosen = requested
            logger.debug("offscreen OpenGL platform %s (from %s)", requested, ENV_VAR)
            return _chosen
        if "OpenGL" in sys.modules:
            # Too late to choose for PyOpenGL; pyrender still needs the variable, and a
            # mismatch will surface as a clear OpenGL error at the first render.
            logger.warning("OpenGL was imported before %s was set; offscreen rendering may fail", ENV_VAR)
        if _egl_device_display_works():
            chosen = "egl"
        elif _osmesa_available():
            chosen = "osmesa"
        else:
            raise RendererUnavailableError(
                "no offscreen OpenGL platform: EGL cannot open a device and OSMesa is missing; "
                f"install the Debian packages {' '.join(APT_PACKAGES)}"
            )
        os.environ[ENV_VAR] = chosen
        _chosen = chosen
        logger.debug("offscreen OpenGL platform %s (probed)", chosen)
        return _chosen
