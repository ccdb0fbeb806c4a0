"""Polyscope, initialised once per process: offscreen (EGL) or on a display.

``render`` draws headless with polyscope's ``openGL3_egl`` backend (Mesa's EGL is
enough: ``libegl1`` + ``libegl-mesa0`` + ``libgl1-mesa-dri`` on Debian/Ubuntu; a GPU
driver's EGL works too); ``view`` opens a window with ``openGL3_glfw``. Polyscope is
process-global and cannot change backend once initialised, so :func:`polyscope_offscreen`
and :func:`polyscope_window` initialise it on first use and then return the module.

Failures are one-line :class:`~polarinterp.errors.BackendUnavailableError` messages
naming what to install: polyscope itself (the ``render`` extra), or EGL. Polyscope
prints its own diagnostics on stdout/stderr while initialising; they are captured (at
the file-descriptor level) and the last one is quoted in the error. After a failed
initialisation polyscope's exit handler raises "not initialized"; that handler's output
is silenced at exit so the one-line error stays the only output.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator
from typing import Any

from polarinterp.errors import BackendUnavailableError

__all__ = [
    "EGL_HINT",
    "RENDER_EXTRA_HINT",
    "import_polyscope",
    "polyscope_offscreen",
    "polyscope_window",
]

RENDER_EXTRA_HINT = "install the render extra: pip install 'polarinterp[render]'"
EGL_HINT = (
    "offscreen rendering needs EGL: install Mesa's EGL driver "
    "(Debian/Ubuntu: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or a GPU driver "
    "with EGL"
)

_state: dict[str, Any] = {"backend": None, "failed": False}


def import_polyscope() -> Any:
    """The ``polyscope`` module, or a one-line error naming the extra."""
    try:
        import polyscope
    except ImportError as err:
        msg = f"rendering needs polyscope ({err}); {RENDER_EXTRA_HINT}"
        raise BackendUnavailableError(msg) from None
    import importlib

    for module, dist in (("PIL", "Pillow"), ("matplotlib", "matplotlib")):  # captions, GIFs
        try:
            importlib.import_module(module)
        except ImportError as err:
            raise BackendUnavailableError(f"rendering needs {dist} ({err}); "
                                          f"{RENDER_EXTRA_HINT}") from None  # fmt: skip
    return polyscope


@contextlib.contextmanager
def _captured_fds() -> Iterator[list[str]]:
    """Redirect fds 1 and 2 to a temporary file; yields a list filled with its lines."""
    lines: list[str] = []
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield lines
        finally:
            with contextlib.suppress(Exception):
                sys.stdout.flush()
                sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def _silence_at_exit() -> None:
    """Send fds 1 and 2 to /dev/null once our own output is done (after a failed init).

    Registered after polyscope's import, so it runs before polyscope's own exit handler
    (``atexit`` is last-in, first-out).
    """
    sys.stdout.flush()
    sys.stderr.flush()
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    sys.unraisablehook = lambda _: None


def _polyscope_reason(lines: list[str], err: BaseException) -> str:
    text = [ln.replace("[polyscope]", "").strip() for ln in lines if ln.strip()]
    msgs = [t for t in text if "error" in t.lower()] or text
    reason = str(err).replace("[polyscope]", "").replace("[EXCEPTION]", "").strip()
    if msgs and msgs[0] not in reason:
        reason = f"{reason}; {msgs[0]}" if reason else msgs[0]
    return " ".join(reason.split())


def _init(backend: str) -> Any:
    ps = import_polyscope()
    if _state["backend"] is not None:
        if _state["backend"] != backend:
            raise BackendUnavailableError(
                f"polyscope is already initialised with {_state['backend']} in this process"
            )
        return ps
    if _state["failed"]:
        raise BackendUnavailableError(_state["failed"])
    ps.set_allow_headless_backends(backend == "openGL3_egl")
    ps.set_use_prefs_file(False)
    ps.set_errors_throw_exceptions(True)
    ps.set_program_name("polarinterp")
    try:
        with _captured_fds() as lines:
            ps.init(backend)
    except Exception as err:  # polyscope raises RuntimeError for every init failure
        reason = _polyscope_reason(lines, err)
        atexit.register(_silence_at_exit)
        if backend == "openGL3_egl":
            msg = f"polyscope could not start EGL ({reason}); {EGL_HINT}"
        else:
            msg = f"polyscope could not open a window ({reason})"
        _state["failed"] = msg
        raise BackendUnavailableError(msg) from None
    _state["backend"] = backend
    ps.set_verbosity(0)
    if backend == "openGL3_egl":
        # nothing to remember offscreen: no ImGui window layout in ./imgui.ini (an empty
        # name is never opened; "" is an immortal str, so the pointer ImGui keeps is valid)
        import polyscope.imgui as psim

        psim.GetIO().IniFilename = ""
    return ps


def polyscope_offscreen() -> Any:
    """Polyscope initialised with its headless EGL backend (once per process).

    Raises
    ------
    BackendUnavailableError
        Polyscope is not installed, or EGL cannot be initialised (the message names
        what to install).
    """
    return _init("openGL3_egl")


def polyscope_window() -> Any:
    """Polyscope initialised with a window (GLFW), for ``polarinterp view``."""
    return _init("openGL3_glfw")
