"""What every implementation (solver backend, stage, built-in mesh) shares: options and
availability.

* :class:`NoOptions` — the options model of an implementation that takes none;
* :func:`coerce_options` — the one validator of an implementation's options (records,
  stage and backend constructors all call it), and :func:`validate_config_options`, the
  strict one a config's ``options`` go through (as strict as the rest of a config);
* :func:`missing_modules` — which optional modules are not installed, checked with
  :func:`importlib.util.find_spec` without importing them, and :func:`install_hint`,
  the one way of saying how to install them;
* :func:`option_descriptions`, :func:`options_schema`, :func:`options_summary` — what
  ``polarinterp schema --plugins`` and ``polarinterp plugins --json`` say about an
  implementation's options. A field's description is its pydantic
  ``Field(description=…)``; without one, its entry in the numpydoc ``Attributes`` (or
  ``Parameters``) section of the options model's docstring.
"""

from __future__ import annotations

import copy
import importlib.metadata
import importlib.util
import inspect
import re
from collections.abc import Iterable, Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from polarinterp.errors import InputError, PolarInterpError

__all__ = [
    "NoOptions",
    "coerce_options",
    "install_hint",
    "missing_modules",
    "option_descriptions",
    "options_schema",
    "options_summary",
    "validate_config_options",
]


class NoOptions(BaseModel):
    """Options model of an implementation that takes none (unknown keys forbidden)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def coerce_options(
    model: type[BaseModel],
    options: BaseModel | Mapping[str, Any] | None,
    what: str,
    error: type[PolarInterpError] = InputError,
) -> BaseModel:
    """``options`` as an instance of ``model``.

    Parameters
    ----------
    model : pydantic model class
        The implementation's ``Options`` (unknown keys forbidden, every field defaulted).
    options : model instance, other pydantic model, mapping or None
        ``None`` gives every default; another model is validated through its dump.
    what : str
        Names the implementation in error messages (``"lp backend 'highs-lp'"``).
    error : PolarInterpError subclass
        Raised when ``options`` fails validation or has the wrong type.

    Returns
    -------
    pydantic.BaseModel
        An instance of ``model``.
    """
    if options is None:
        return model()
    if isinstance(options, model):
        return options
    if isinstance(options, BaseModel):
        options = options.model_dump()
    if isinstance(options, Mapping):
        try:
            return model.model_validate(dict(options))
        except ValidationError as err:
            raise error(f"{what}: bad options: {options_problems(err, model)}") from err
    raise error(
        f"{what}: options must be {model.__name__}, a mapping or None, not {type(options).__name__}"
    )


def options_problems(err: ValidationError, model: type[BaseModel]) -> str:
    """pydantic's errors of an options model in one line, option by option
    (``"scale: input should be greater than 0 (got -1.0)"``; no documentation links)."""
    import difflib

    parts = []
    for e in err.errors(include_url=False):
        where = ".".join(str(p) for p in e["loc"])
        if e["type"] == "extra_forbidden":
            key = str(e["loc"][-1]) if e["loc"] else "?"
            close = difflib.get_close_matches(key, list(model.model_fields), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            parts.append(f"unknown option '{key}'{hint}; options: "
                         f"{', '.join(model.model_fields) or 'none'}")  # fmt: skip
            continue
        msg = str(e["msg"]).removeprefix("Value error, ")
        text = repr(e.get("input"))
        got = f" (got {text if len(text) <= 60 else text[:59] + '…'})" if "input" in e else ""
        parts.append(f"{where + ': ' if where else ''}{msg[:1].lower()}{msg[1:]}{got}")
    return "; ".join(parts)


def validate_config_options(model: type[BaseModel], options: Mapping[str, Any]) -> BaseModel:
    """A config's ``options`` for ``model``, validated strictly, as a config's own keys are.

    pydantic's strict mode on the options as JSON data (what YAML and a resolved config
    give): ``"20"``, ``20.0`` or ``true`` is no integer, ``"no"`` or ``1`` no boolean,
    ``"0.25"`` no float — whatever the options model says about strictness — while an
    integer is a float and a list is a tuple or a set; NaN and infinities, and numpy
    scalars and arrays given from Python, are numbers and lists as in YAML. Options that
    are no such data (other objects given in Python) are validated strictly as Python
    data.

    Raises
    ------
    pydantic.ValidationError
    """
    import json

    def plain(obj: Any) -> Any:  # numpy scalars and arrays, given from Python
        if hasattr(obj, "tolist"):
            return obj.tolist()
        raise TypeError(type(obj).__name__)

    data = dict(options)
    try:
        text = json.dumps(data, default=plain)  # NaN / Infinity are read back by pydantic
    except (TypeError, ValueError):
        return model.model_validate(data, strict=True)
    return model.model_validate_json(text, strict=True)


def missing_modules(modules: Iterable[str]) -> tuple[str, ...]:
    """Modules among ``modules`` that cannot be imported, checked without importing them.

    Uses :func:`importlib.util.find_spec`, looked up at call time (tests monkeypatch it).
    For a dotted name the parent packages are imported by Python's import machinery
    (never the module itself); if a parent is missing the module counts as missing.

    Parameters
    ----------
    modules : iterable of str
        Module names, e.g. ``("pyamg", "igl")``.

    Returns
    -------
    tuple of str
        The missing ones, in input order.
    """
    missing: list[str] = []
    for module in modules:
        try:
            found = importlib.util.find_spec(module) is not None
        except (ImportError, ValueError):
            # ImportError: a parent package is missing; ValueError: a module in
            # sys.modules whose __spec__ is None. Neither is usable.
            found = False
        if not found:
            missing.append(module)
    return tuple(missing)


def _declared_extras(distribution: str) -> frozenset[str]:
    """Extras a distribution declares (empty if it is not installed)."""
    try:
        return frozenset(importlib.metadata.metadata(distribution).get_all("Provides-Extra") or ())
    except importlib.metadata.PackageNotFoundError:
        return frozenset()


def install_hint(
    extra: str | None, missing: Iterable[str], distribution: str = "polarinterp"
) -> str:
    """How to install what is missing, e.g. ``pip install 'polarinterp[fast]'``.

    Parameters
    ----------
    extra : str or None
        Read as an extra of ``distribution`` when that distribution declares it
        (``Provides-Extra``), else as a package name.
    missing : iterable of str
        The missing modules (the first names the package when there is no ``extra``).
    distribution : str
        Who ships the implementation.

    Returns
    -------
    str
        ``""`` when nothing is missing and there is no extra.
    """
    missing = tuple(missing)
    if extra:
        if extra in _declared_extras(distribution):
            return f"pip install '{distribution}[{extra}]'"
        return f"pip install {extra}"
    return f"pip install {missing[0]}" if missing else ""


_SECTIONS = ("Attributes", "Parameters")
_ENTRY_RE = re.compile(r"^(?P<names>[A-Za-z_][\w]*(?:\s*,\s*[A-Za-z_][\w]*)*)\s*(?::.*)?$")


def _docstring_entries(doc: str) -> dict[str, str]:
    """``{field: description}`` from the numpydoc Attributes/Parameters sections of ``doc``.

    An entry is a ``name : type`` line (several names separated by commas share the
    description) followed by its more indented description lines, joined into one line.
    """
    lines = inspect.cleandoc(doc or "").splitlines()
    out: dict[str, str] = {}
    i = 0
    while i < len(lines) - 1:
        head, rule = lines[i].strip(), lines[i + 1].strip()
        if head in _SECTIONS and rule and set(rule) == {"-"}:
            i += 2
            names: list[str] = []
            while i < len(lines):
                line = lines[i]
                if i + 1 < len(lines) and lines[i + 1].strip() and set(
                    lines[i + 1].strip()
                ) == {"-"} and line.strip():
                    break  # the next section header
                if line.strip() and not line.startswith((" ", "\t")):
                    m = _ENTRY_RE.match(line.strip())
                    names = [n.strip() for n in m.group("names").split(",")] if m else []
                elif line.strip() and names:
                    for n in names:
                        out[n] = f"{out.get(n, '')} {line.strip()}".strip()
                i += 1
            continue
        i += 1
    return out


def option_descriptions(model: type[BaseModel]) -> dict[str, str]:
    """One line of description per option of ``model`` (empty string when undocumented).

    ``Field(description=…)`` wins; otherwise the field's entry in the numpydoc
    ``Attributes``/``Parameters`` section of the docstring of ``model`` or of a base
    class (options models often extend a shared one).

    Parameters
    ----------
    model : pydantic model class

    Returns
    -------
    dict of str to str
        Keyed by field name, in field order.
    """
    from_doc: dict[str, str] = {}
    for cls in reversed(model.__mro__):
        if isinstance(cls, type) and issubclass(cls, BaseModel) and cls is not BaseModel:
            from_doc.update(_docstring_entries(cls.__doc__ or ""))
    return {
        name: " ".join((info.description or from_doc.get(name, "")).split())
        for name, info in model.model_fields.items()
    }


def options_schema(model: type[BaseModel]) -> dict[str, Any]:
    """``model.model_json_schema()`` with every property's ``description`` filled in.

    Descriptions come from :func:`option_descriptions`; a property that already has one
    (from ``Field(description=…)``) keeps it.
    """
    schema = copy.deepcopy(model.model_json_schema())
    props = schema.get("properties", {})
    for name, text in option_descriptions(model).items():
        key = model.model_fields[name].alias or name
        if text and key in props and not props[key].get("description"):
            props[key]["description"] = text
    return schema


def _type_text(prop: Mapping[str, Any]) -> str:
    if "enum" in prop:
        return "one of " + ", ".join(repr(v) for v in prop["enum"])
    if "type" in prop:
        return str(prop["type"])
    if "const" in prop:
        return repr(prop["const"])
    for key in ("anyOf", "oneOf"):
        if key in prop:
            return " or ".join(_type_text(p) for p in prop[key])
    if "$ref" in prop:
        return str(prop["$ref"]).rsplit("/", 1)[-1]
    return "any"


def options_summary(model: type[BaseModel]) -> list[dict[str, Any]]:
    """Every option as ``{"name", "type", "default", "description"}`` (plain data).

    ``type`` is a short text from the JSON schema (``"number"``, ``"boolean or null"``,
    ``"one of 'uniform', 'area'"``), ``default`` the JSON form of the default.
    """
    schema = model.model_json_schema()
    props = schema.get("properties", {})
    defaults = model().model_dump(mode="json")
    out = []
    for name, text in option_descriptions(model).items():
        key = model.model_fields[name].alias or name
        out.append({
            "name": key,
            "type": _type_text(props.get(key, {})),
            "default": defaults.get(name),
            "description": text,
        })
    return out
