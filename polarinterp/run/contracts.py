"""What the runner checks of every stage call: its result's shapes, and what it raised.

A stage may come from a plugin. The conformance kit (:mod:`polarinterp.testing`) checks
one thoroughly, once; the runner checks every call cheaply — the arrays the glue reads
have the shapes and dtype kinds the stage's interface promises, and a third-party
stage's float and complex arrays are finite (one pass over them; a built-in stage's are
not re-read) — so a wrong result is a :class:`~polarinterp.errors.PluginError` naming the
stage, its implementation and its provider, instead of a traceback deep in the glue or,
in the Python API, rows of uninitialised memory in the output.

A third-party stage that raises anything but polarinterp's own errors
(:class:`~polarinterp.errors.PolarInterpError`) is a bug of that plugin: the runner
raises a :class:`~polarinterp.errors.PluginError` naming the stage and the provider, with
the original exception chained (``__cause__``: the traceback a plugin's author needs;
the command line prints it with ``POLARINTERP_TRACEBACK=1``). A built-in stage's
exception is re-raised as it is (a bug of ours).

==========================  =================================================================
call                        arrays checked (``n1`` frames, ``|V|``, ``|F|``, ``|E|``, ``g``)
==========================  =================================================================
preprocessor.decompose      ``theta (|E|,)``, ``psi_v``, ``curvature (|V|,)``, ``psi_f``,
                            ``magnitudes (|F|,)``, ``alpha (2g,)``, integer
                            ``vertex_indices (|V|,)``, ``boundary_indices (loops,)``,
                            ``generator_indices (2g,)``
matcher.match               integer ``plan`` of ``cost``'s shape
splatter.splat              integer ``vertex_indices (n1, |V|)``, ``boundary_budget
                            (n1, loops)``, ``n1 = len(times)``
boundary_optimizer.optimize ``psi_v``, ``curvature (n1, |V|)``, ``n1`` the schedule's rows
generator_solver.solve      ``alpha``, integer ``indices (n1, 2g)``, ``n1`` of ``theta_exact``
detail_interpolator         ``psi_f (n1, |F|)`` (``interpolate``; ``n1`` the connection's
                            rows); a stream's ``frames(k0, k1)``: ``(k1 − k0, |F|)``
reconstructor.reconstruct   ``vectors (n1, |F|)``, ``residual (n1,)``
synchronizer.synchronize    complex ``z (m,)``, ``m`` the chain's size
magnitude_interpolator      ``magnitudes (len(times), |F|)``
==========================  =================================================================
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from polarinterp.errors import PluginError, PolarInterpError

__all__ = ["check_array", "check_result", "stage_failure"]

#: ``(name, value, shape, kind)``: ``kind`` ``"i"`` integer, ``"f"`` numeric, ``"c"`` complex.
_Item = tuple[str, Any, tuple[int, ...], str]


def check_array(label: str, name: str, value: Any, shape: tuple[int, ...], kind: str = "f",
                finite: bool = False) -> None:  # fmt: skip
    """Raise :class:`PluginError` unless ``value`` is an array of ``shape`` and ``kind``.

    Parameters
    ----------
    label : str
        Who returned it: ``"synchronizer 'damped' (polarinterp-damped 0.1.0)"``.
    name : str
        What it is (``"z"``, ``"frames(0, 8)"``).
    value : array_like
    shape : tuple of int
    kind : {"f", "i", "c"}
        Numeric (any integer, real or complex dtype), integer, or complex.
    finite : bool
        Also check every entry is finite (one pass; for a third-party stage's results).
    """
    a = np.asarray(value) if isinstance(value, np.ndarray) else _array(label, name, value)
    if a.shape != shape:
        raise PluginError(f"{label} returned {name} of shape {a.shape}, expected {shape} "
                          "(a bug of that stage; polarinterp.testing.check_plugin checks it)")
    if kind == "i" and a.size and not np.issubdtype(a.dtype, np.integer):
        raise PluginError(f"{label} returned {name} of dtype {a.dtype}, expected integers")
    if kind == "c" and a.size and not np.issubdtype(a.dtype, np.complexfloating):
        raise PluginError(f"{label} returned {name} of dtype {a.dtype}, expected complex "
                          "numbers (complex128)")  # fmt: skip
    if a.size and not np.issubdtype(a.dtype, np.number):
        raise PluginError(f"{label} returned {name} of dtype {a.dtype}, expected numbers")
    if finite and kind != "i" and a.size and not np.isfinite(a).all():
        bad = np.unravel_index(int(np.argmin(np.isfinite(a))), a.shape)
        raise PluginError(f"{label} returned {name} with {a[bad]} at {tuple(map(int, bad))} "
                          "(a bug of that stage: its results are finite)")  # fmt: skip


def _array(label: str, name: str, value: Any) -> np.ndarray:
    if value is None:
        raise PluginError(f"{label} returned no {name} (None)")
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as err:
        raise PluginError(f"{label} returned {name} that is not an array ({err})") from err


def _attr(label: str, result: Any, name: str) -> Any:
    if not hasattr(result, name):
        raise PluginError(f"{label} returned {type(result).__name__}, which has no '{name}'")
    return getattr(result, name)


def _rows(value: Any) -> int:
    shape = getattr(value, "shape", None)
    return int(shape[0]) if shape is not None else len(value)


def _preprocessor(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m = args[0]
    V, F, E, g = m.n_vertices, m.n_faces, m.n_edges, 2 * m.genus
    yield from (("theta", (E,), "f"), ("psi_v", (V,), "f"), ("psi_f", (F,), "f"),
                ("alpha", (g,), "f"), ("curvature", (V,), "f"), ("magnitudes", (F,), "f"),
                ("vertex_indices", (V,), "i"), ("boundary_indices", (m.n_boundary_loops,), "i"),
                ("generator_indices", (g,), "i"))  # fmt: skip


def _matcher(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    yield ("plan", tuple(np.shape(args[0].cost)), "i")


def _splatter(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m, prob = args
    n1 = len(prob.times)
    yield ("vertex_indices", (n1, m.n_vertices), "i")
    yield ("boundary_budget", (n1, m.n_boundary_loops), "i")


def _boundary(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m, prob = args
    n1 = _rows(prob.schedule.vertex_indices)
    yield ("psi_v", (n1, m.n_vertices), "f")
    yield ("curvature", (n1, m.n_vertices), "f")


def _generator(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m, prob = args
    n1 = _rows(prob.theta_exact)
    yield ("alpha", (n1, 2 * m.genus), "f")
    yield ("indices", (n1, 2 * m.genus), "i")


def _detail(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m, prob = args
    yield ("psi_f", (_rows(prob.connection), m.n_faces), "f")


def _reconstructor(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m, prob = args
    n1 = _rows(prob.connection)
    yield ("vectors", (n1, m.n_faces), "f")
    yield ("residual", (n1,), "f")


def _synchronizer(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    yield ("z", (int(args[0].C.shape[0]),), "c")


def _magnitudes(args: tuple[Any, ...]) -> Iterator[tuple[str, tuple[int, ...], str]]:
    m, prob = args
    yield ("magnitudes", (len(prob.times), m.n_faces), "f")


_CONTRACTS: dict[tuple[str, str], Callable[[tuple[Any, ...]], Iterator[Any]]] = {
    ("preprocessor", "decompose"): _preprocessor,
    ("matcher", "match"): _matcher,
    ("splatter", "splat"): _splatter,
    ("boundary_optimizer", "optimize"): _boundary,
    ("generator_solver", "solve"): _generator,
    ("detail_interpolator", "interpolate"): _detail,
    ("reconstructor", "reconstruct"): _reconstructor,
    ("synchronizer", "synchronize"): _synchronizer,
    ("magnitude_interpolator", "interpolate"): _magnitudes,
}


def check_result(label: str, kind: str, method: str, args: tuple[Any, ...], result: Any,
                 *, finite: bool = False) -> None:  # fmt: skip
    """Check a stage call's result against its interface (module table); other calls
    (a stream's ``result()``, a plugin's own methods) pass unchecked. ``finite``: every
    entry too (a third-party stage's; one pass over its arrays).

    Raises
    ------
    PluginError
        Naming ``label``, the array and the shapes.
    """
    contract = _CONTRACTS.get((kind, method))
    if contract is None:
        return
    if result is None:
        raise PluginError(f"{label} returned None from {method}()")
    for name, shape, dkind in contract(args):
        check_array(label, name, _attr(label, result, name), shape, dkind, finite)


def stage_failure(label: str, builtin: bool, err: BaseException) -> BaseException:
    """What a stage's exception becomes at the runner (module notes): ``err`` itself for
    polarinterp's own errors, a built-in stage's, and anything not an ``Exception``
    (interrupts); else a :class:`PluginError` naming ``label`` (``err`` its cause)."""
    if builtin or isinstance(err, PolarInterpError) or not isinstance(err, Exception):
        return err
    if isinstance(err, MemoryError):
        return err
    text = " ".join(str(err).split()) or "(no message)"
    failure = PluginError(f"{label} raised {type(err).__name__}: {text} (a bug of that "
                          "plugin; POLARINTERP_TRACEBACK=1 shows where)")
    failure.__cause__ = err
    return failure
