"""Typed errors of polarinterp.

Every error a user can cause (a bad file, a bad config key, a missing optional
module) is a :class:`PolarInterpError`. The command line prints ``str(err)`` on
one line and exits with status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class PolarInterpError(Exception):
    """Base class of every error polarinterp raises on purpose."""

    exit_code: int = 2


class InputError(PolarInterpError, ValueError):
    """A mesh, field or singularity file (or array) is malformed.

    The message names the file (when there is one) and the first offending
    element: a line number, a face, an edge or a vertex index.
    """


class ConfigError(PolarInterpError, ValueError):
    """A YAML config is invalid: the message names file, dotted key path and cause."""


class PluginError(PolarInterpError):
    """A plugin failed to load, is registered twice, or is unknown."""


class BackendUnavailableError(PluginError):
    """A backend needs a module that is not installed (the message names the extra)."""


class SolverError(PolarInterpError, RuntimeError):
    """A numerical solver returned a status other than optimal, or failed."""


class TopologyError(InputError):
    """Indices that violate the index theorem or do not match the mesh topology."""


class UnrealisableError(TopologyError):
    """Indices no legal field on this mesh can carry (principal matching would see others).

    Attributes
    ----------
    vertices : tuple of int
        The vertices where the mesh is too coarse for the indices (may be empty when the
        obstruction is global, e.g. generator indices).
    """

    def __init__(self, message: str, *, vertices: tuple[int, ...] = ()) -> None:
        super().__init__(message)
        self.vertices = tuple(int(v) for v in vertices)


class OutputError(InputError):
    """An output cannot be written where the user asked (bad location, permissions, a
    read-only file system, an existing output without ``--overwrite``); the message names
    the path and the cause. A subclass of :class:`InputError`: the path is user input."""


class ResourceError(PolarInterpError):
    """The machine cannot meet a request: memory (with the estimate and what is
    available), disk space, a file-size limit, file descriptors."""


class NumericalError(PolarInterpError, ArithmeticError):
    """A floating-point overflow / invalid operation in the numerics (turned from a numpy
    warning into an error at the command line); usually input magnitudes out of range."""


class Interrupted(BaseException):
    """SIGTERM / SIGHUP received: raised in the main thread like ``KeyboardInterrupt`` so
    every temporary output is removed on the way out.

    Attributes
    ----------
    signum : int
        The signal number; the command line exits with ``128 + signum``.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def in_context(err: PolarInterpError, prefix: str) -> PolarInterpError:
    """``err`` (same type and attributes) with its message prefixed by ``prefix: `` — the
    file or key it concerns — unless the message already starts with ``prefix``."""
    import copy

    msg = str(err)
    if not prefix or msg.startswith(prefix):
        return err
    out = copy.copy(err)
    out.args = (f"{prefix}: {msg}",)
    return out


class PolarInterpWarning(UserWarning):
    """A condition the user must hear about that does not stop the command (an inaccurate
    solver status, stale temporary files removed); the command line prints each as one
    line ``polarinterp: warning: …``."""
