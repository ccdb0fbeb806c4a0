"""Common base of every stage interface, and plain-data helpers.

A stage is a pure function of its inputs and options: an implementation holds its
validated options and the backend instances it was built with, and every method
takes and returns plain data (frozen dataclasses of numpy arrays and scalars), so a
result can be serialised (:func:`to_arrays`), cached, compared across
implementations and replayed from the resolved config.
"""

from __future__ import annotations

import dataclasses
from abc import ABC
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp
from pydantic import BaseModel

from polarinterp.errors import ConfigError, InputError
from polarinterp.options import NoOptions, coerce_options
from polarinterp.records import StageRecord

__all__ = ["Stage", "to_arrays"]


class Stage(ABC):
    """Base class of stage implementations.

    Class attributes describe the implementation for its :class:`StageRecord`
    (see :meth:`record`); instances are built by the registry as
    ``cls(options, backends)``.

    Parameters
    ----------
    options : Options instance or mapping, optional
        Validated against :attr:`Options` (``None``: every default).
    backends : mapping of str to backend, optional
        Backend instances by kind: :attr:`backend_kind` and every kind in :attr:`uses`.

    Attributes
    ----------
    stage : str
        The stage kind (set by each interface).
    name : str
        Implementation name (set by each implementation).
    Options : type of pydantic.BaseModel
        Unknown keys forbidden, every field defaulted.
    backend_kind : str or None
        Backend kind selected per stage in the config (``stages.<stage>.backend``).
    required_capabilities : frozenset of str
        Capabilities that backend must have.
    uses : tuple of str
        Further backend kinds taken from the config's run-wide ``backends:``.
    capabilities : frozenset of str
        Flags describing the implementation (``"paper"``, ``"exact"`` …);
        ``"heuristic"`` when it does not guarantee the optimum of its stage's problem
        (its results then say ``status="feasible"`` unless they prove optimality, and the
        conformance kit does not check optimality).
    requires : tuple of str
        Optional modules it imports.
    extra : str or None
        The extra that installs them.
    mesh_factors : tuple of str
        The mesh's factorisations it may use (:data:`polarinterp.records.MESH_FACTORS`):
        a run may build them in the background ahead of the stage.
    """

    stage: ClassVar[str]
    name: ClassVar[str] = ""
    Options: ClassVar[type[BaseModel]] = NoOptions
    backend_kind: ClassVar[str | None] = None
    required_capabilities: ClassVar[frozenset[str]] = frozenset()
    uses: ClassVar[tuple[str, ...]] = ()
    capabilities: ClassVar[frozenset[str]] = frozenset()
    requires: ClassVar[tuple[str, ...]] = ()
    extra: ClassVar[str | None] = None
    mesh_factors: ClassVar[tuple[str, ...]] = ()

    options: BaseModel
    backends: dict[str, Any]

    def __init__(
        self,
        options: BaseModel | Mapping[str, Any] | None = None,
        backends: Mapping[str, Any] | None = None,
    ) -> None:
        self.options = coerce_options(
            self.Options, options, f"{self.stage} '{self.name}'", ConfigError
        )
        self.backends = dict(backends or {})

    def backend(self, kind: str) -> Any:
        """The backend instance of ``kind`` this stage was built with.

        Raises
        ------
        InputError
            If it was built without one.
        """
        try:
            return self.backends[kind]
        except KeyError:
            raise InputError(
                f"{self.stage} '{self.name}' was built without a {kind} backend"
            ) from None

    @classmethod
    def record(cls, *, name: str | None = None, priority: int = 0, **overrides: Any) -> StageRecord:
        """The :class:`StageRecord` registering this class (it is its own factory).

        Parameters
        ----------
        name : str, optional
            Default :attr:`name`.
        priority : int, default 0
            Defaults prefer higher priorities.
        **overrides
            Any other :class:`StageRecord` field (e.g. ``capabilities_for``).
        """
        doc = (cls.__doc__ or "").strip().splitlines()
        fields: dict[str, Any] = {
            "name": name or cls.name,
            "stage": cls.stage,
            "factory": cls,
            "options_model": cls.Options,
            "backend_kind": cls.backend_kind,
            "required_capabilities": cls.required_capabilities,
            "uses": cls.uses,
            "capabilities": cls.capabilities,
            "requires": cls.requires,
            "extra": cls.extra,
            "mesh_factors": cls.mesh_factors,
            "description": doc[0] if doc else "",
            "priority": priority,
        }
        fields.update(overrides)
        return StageRecord(**fields)


def to_arrays(result: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten a stage dataclass into ``{dotted_name: ndarray or scalar}`` for ``np.savez``.

    Nested dataclasses are flattened with dotted names; tuples of arrays become
    ``name.0``, ``name.1`` …; a scipy sparse matrix becomes its CSR parts
    ``name.data``, ``name.indices``, ``name.indptr``, ``name.shape``; ``None`` fields are
    omitted.

    Parameters
    ----------
    result : dataclass instance
        Any input or output type of :mod:`polarinterp.stages`.
    prefix : str
        Prepended to every key.

    Returns
    -------
    dict
    """
    if not dataclasses.is_dataclass(result) or isinstance(result, type):
        raise InputError(f"to_arrays expects a dataclass instance, got {type(result).__name__}")
    out: dict[str, Any] = {}
    for f in dataclasses.fields(result):
        value = getattr(result, f.name)
        key = f"{prefix}{f.name}"
        if value is None:
            continue
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(to_arrays(value, prefix=f"{key}."))
        elif isinstance(value, tuple) and all(isinstance(v, np.ndarray) for v in value):
            for i, v in enumerate(value):
                out[f"{key}.{i}"] = v
        elif sp.issparse(value):
            csr = sp.csr_matrix(value)
            csr.sum_duplicates()
            for part in ("data", "indices", "indptr"):
                out[f"{key}.{part}"] = np.asarray(getattr(csr, part))
            out[f"{key}.shape"] = np.asarray(csr.shape, dtype=np.int64)
        else:
            out[key] = np.asarray(value) if not isinstance(value, str) else value
    return out
