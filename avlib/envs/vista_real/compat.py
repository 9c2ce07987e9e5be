"""Make VISTA 2.0.6 importable on Python 3.11 + numpy 2, headless, with no system ffmpeg.

VISTA (and ffio, pyrender) use three numpy names that numpy 2 removed: ``np.int``, ``np.infty`` and the
binary mode of ``np.fromstring``. We restore exactly those three, and only when VISTA is loaded through
:func:`import_vista`, so the rest of avlib keeps running on unmodified numpy. ffio pipes frames through an
``ffmpeg`` executable found on ``PATH``; the ``imageio-ffmpeg`` package ships one, which we link into a
private folder prepended to ``PATH``. pyrender picks its OpenGL platform when it is first imported, so
``PYOPENGL_PLATFORM=egl`` (Mesa EGL works on a CPU) is set before that unless the user chose another.
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import shutil
import tempfile
from pathlib import Path
from types import ModuleType

VISTA_VERSION = "2.0.6"
"""The VISTA release this adapter is written and tested against."""

INSTALL_HINT = "install the optional extra with `make vista` (or `bash scripts/install_vista.sh`)"


class VistaUnavailableError(ImportError):
    """The real VISTA simulator (or a package or system library it needs) is not installed."""


def _numpy_shim() -> None:
    import numpy as np

    # np.int: removed in numpy 1.24, VISTA's CameraParams casts the ROI with it.
    # np.infty: removed in numpy 2.0, pyrender's Mesh.bounds uses it.
    for name, value in (("int", int), ("infty", np.inf)):
        if name not in np.__dict__:
            setattr(np, name, value)
    if getattr(np.fromstring, "_avlib_shim", False):
        return
    original = np.fromstring

    def fromstring(string, dtype=float, count=-1, *, sep="", like=None):  # noqa: ANN001, ANN202
        # numpy 2 rejects the binary mode (sep=""); ffio decodes raw ffmpeg frames with it.
        if sep == "":
            return np.frombuffer(string, dtype=dtype, count=count).copy()
        return original(string, dtype=dtype, count=count, sep=sep)

    fromstring._avlib_shim = True  # type: ignore[attr-defined]
    np.fromstring = fromstring


def ffmpeg_on_path() -> str:
    """Return an ``ffmpeg`` executable on ``PATH``, linking imageio-ffmpeg's binary there if none is.

    Raises:
        VistaUnavailableError: neither a system ffmpeg nor the imageio-ffmpeg package is present.
    """
    found = shutil.which("ffmpeg")
    if found:
        return found
    try:
        import imageio_ffmpeg
    except ImportError:
        raise VistaUnavailableError(f"VISTA reads videos with an `ffmpeg` binary, none is on PATH; {INSTALL_HINT}") from None
    exe = Path(imageio_ffmpeg.get_ffmpeg_exe())
    bin_dir = Path(tempfile.gettempdir()) / f"avlib-ffmpeg-{os.getuid()}"
    bin_dir.mkdir(exist_ok=True)
    link = bin_dir / "ffmpeg"
    if not link.exists():
        tmp = bin_dir / f".ffmpeg.{os.getpid()}"
        tmp.unlink(missing_ok=True)
        tmp.symlink_to(exe)
        os.replace(tmp, link)  # atomic, so concurrent workers never see a half-made link
    os.environ["PATH"] = f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}"
    return str(link)


def prepare() -> None:
    """Apply the numpy shim, the ffmpeg link and the EGL default (idempotent, cheap after the first call)."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    _numpy_shim()
    ffmpeg_on_path()


def import_vista() -> ModuleType:
    """``import vista`` with :func:`prepare` applied first.

    Raises:
        VistaUnavailableError: with the install command, when VISTA or a dependency is missing or the wrong
            version, or when no headless OpenGL (EGL) can be created.
    """
    if importlib.util.find_spec("vista") is None:
        raise VistaUnavailableError(f"the real VISTA simulator (vista=={VISTA_VERSION}) is not installed; {INSTALL_HINT}")
    version = _dist_version()
    if version != VISTA_VERSION:
        raise VistaUnavailableError(f"vista {version} is installed but avlib's adapter needs {VISTA_VERSION}; {INSTALL_HINT}")
    try:
        prepare()
        # VISTA prints a warning at import (no event-camera SDK) and on every reset (no optical flow);
        # neither applies to avlib's traces, so its logger shows errors only.
        logging.getLogger("Vista").addFilter(lambda record: record.levelno >= logging.ERROR)
        vista = importlib.import_module("vista")
        import pyrender  # noqa: F401  (fails here, not mid-episode, when EGL is missing)

        _keep_egl_display()
    except VistaUnavailableError:
        raise
    except (ImportError, AttributeError) as exc:
        raise VistaUnavailableError(f"the real VISTA simulator cannot be imported ({type(exc).__name__}: {exc}); "
                                    f"{INSTALL_HINT}") from None
    _cheap_logging()
    return vista


def _cheap_logging() -> None:
    """Skip VISTA's log calls that its logger would drop anyway.

    Every ``vista.utils.logging.info/debug(...)`` call runs ``inspect.stack()`` twice before the level is
    checked: about 1 ms per call, 9 calls per step of the two-car task (some 2 % of a 400x640 step on a
    2-core CPU). Messages that the logger does emit are unchanged.
    """
    vlog = importlib.import_module("vista.utils.logging")
    if getattr(vlog, "_avlib_cheap", False):
        return
    for name, level in (("debug", logging.DEBUG), ("info", logging.INFO), ("warning", logging.WARNING)):
        emit = getattr(vlog, name)

        def guarded(msg: str, _emit=emit, _level=level) -> None:  # noqa: ANN001
            if vlog.logger.isEnabledFor(_level):
                _emit(msg)

        setattr(vlog, name, guarded)
    vlog._avlib_cheap = True


def _dist_version() -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("vista")
    except PackageNotFoundError:
        return None


def available() -> tuple[bool, str]:
    """``(True, "")`` when the real VISTA can be used here, else ``(False, reason)`` (for test skips)."""
    try:
        import_vista()
    except VistaUnavailableError as exc:
        return False, str(exc)
    return True, ""


def render_check() -> str:
    """Render one tiny pyrender frame offscreen; return the OpenGL renderer's name (e.g. ``llvmpipe``).

    Raises:
        VistaUnavailableError: no headless OpenGL context could be made (EGL/Mesa system packages missing).
    """
    import_vista()
    import numpy as np
    import pyrender

    try:
        renderer = pyrender.OffscreenRenderer(8, 8)
        from OpenGL.GL import GL_RENDERER, glGetString

        name = glGetString(GL_RENDERER).decode()
        scene = pyrender.Scene(ambient_light=[1.0, 1.0, 1.0], bg_color=[0, 0, 0])
        scene.add(pyrender.PerspectiveCamera(yfov=1.0), pose=np.eye(4))
        renderer.render(scene, flags=pyrender.constants.RenderFlags.FLAT)
        renderer.delete()
    except Exception as exc:  # pyrender/PyOpenGL raise many types when EGL is absent
        raise VistaUnavailableError(f"headless OpenGL (PYOPENGL_PLATFORM={os.environ.get('PYOPENGL_PLATFORM')}) "
                                    f"failed: {type(exc).__name__}: {exc}; {INSTALL_HINT}") from None
    return name



def _keep_egl_display() -> None:
    """Make pyrender's EGL teardown destroy only its own context, never the shared display.

    pyrender's ``EGLPlatform.delete_context`` (run by ``OffscreenRenderer.delete`` and by the platform's
    ``__del__``) calls ``eglTerminate`` on the display, which all renderers in a process share: closing or
    garbage-collecting one env would break every other env's rendering. Mesa frees the display at exit.
    """
    if os.environ.get("PYOPENGL_PLATFORM") != "egl":
        return
    from pyrender.platforms import egl

    if getattr(egl.EGLPlatform.delete_context, "_avlib_keep_display", False):
        return

    def delete_context(self) -> None:  # noqa: ANN001
        from OpenGL.EGL import eglDestroyContext

        if self._egl_display is not None and self._egl_context is not None:
            eglDestroyContext(self._egl_display, self._egl_context)
        self._egl_context = None
        self._egl_display = None

    delete_context._avlib_keep_display = True  # type: ignore[attr-defined]
    egl.EGLPlatform.delete_context = delete_context


def release_renderer(offscreen: object) -> None:
    """Free a pyrender ``OffscreenRenderer`` (GL objects and context); safe with other renderers alive."""
    if getattr(offscreen, "_platform", None) is not None:
        offscreen.delete()
