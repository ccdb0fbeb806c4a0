"""The plugin scaffold: a ready third-party package from templates (``polarinterp new-plugin``).

:func:`plan_plugin` renders the files of a new plugin package — ``pyproject.toml`` with
the ``polarinterp`` entry point, ``README.md``, ``src/<package>/plugin.py`` (the hooks and
``POLARINTERP_API``), a stage skeleton with its options model (``stage.py``), a backend
skeleton (``backend.py``) and ``tests/`` written with the conformance kit — from the
templates in ``polarinterp/scaffold/templates/`` (:mod:`string.Template`, ``${name}``
placeholders). :func:`write_plugin` writes them atomically. Every generated package works
and passes the kit as generated: a stage skeleton either implements its contract
(matcher on an lp backend, magnitudes) or delegates to the built-in exact implementation
until its author replaces the body; a backend skeleton is a small working solver
(scipy's ``linprog``, SuperLU, the eigenvector method, Dijkstra).
``examples/plugin-template/`` is this scaffold's output for ``polarinterp-template
--stage matcher --backend lp`` (a test regenerates and compares it). One concept — what a
generated package contains — hence one module: the per-kind tables and the file renderers.
"""

from __future__ import annotations

import keyword
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from string import Template

from polarinterp import __version__
from polarinterp.errors import InputError
from polarinterp.hookspecs import API_VERSION
from polarinterp.records import BACKEND_KINDS, STAGE_KINDS

__all__ = ["PluginSpec", "plan_plugin", "write_plugin"]

_DIST_RE = re.compile(r"^[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?$")


def _template(name: str) -> Template:
    text = resources.files("polarinterp.scaffold").joinpath("templates", name).read_text(
        encoding="utf-8"
    )
    return Template(text)


def _camel(name: str) -> str:
    return "".join(p[:1].upper() + p[1:] for p in re.split(r"[-_.+]", name) if p)


@dataclass(frozen=True)
class PluginSpec:
    """What to generate.

    Attributes
    ----------
    dist : str
        Distribution name (``pip install <dist>``), e.g. ``"polarinterp-greedy"``.
    stage : str or None
        A stage kind of :data:`polarinterp.records.STAGE_KINDS` to write a skeleton for.
    backend : str or None
        A backend kind of :data:`polarinterp.records.BACKEND_KINDS`.
    heuristic : bool
        Declare the stage ``"heuristic"`` (its results then say ``feasible``).
    name : str or None
        The implementation name (default: ``dist`` without a ``polarinterp-`` prefix).
    """

    dist: str
    stage: str | None = None
    backend: str | None = None
    heuristic: bool = False
    name: str | None = None

    def __post_init__(self) -> None:
        if not _DIST_RE.match(self.dist):
            raise InputError(
                f"new-plugin: {self.dist!r} is not a distribution name (letters, digits, "
                "'.', '_', '-'; starting and ending with a letter or digit)"
            )
        pkg = self.package
        if not pkg.isidentifier() or keyword.iskeyword(pkg) or pkg in _TAKEN_PACKAGES:
            why = ("would shadow polarinterp or a package it uses" if pkg in _TAKEN_PACKAGES else
                   "is a Python keyword" if keyword.iskeyword(pkg) else
                   "is not a Python identifier")  # fmt: skip
            raise InputError(f"new-plugin: {self.dist!r} gives the import package {pkg!r}, which "
                             f"{why}; choose another distribution name, e.g. "
                             "'polarinterp-<name>'")
        if self.stage is None and self.backend is None:
            raise InputError("new-plugin: give --stage KIND, --backend KIND or both")
        if self.stage is not None and self.stage not in STAGE_KINDS:
            raise InputError(f"new-plugin: unknown stage kind {self.stage!r} — choose one of: "
                             f"{', '.join(STAGE_KINDS)}")
        if self.backend is not None and self.backend not in BACKEND_KINDS:
            raise InputError(f"new-plugin: unknown backend kind {self.backend!r} — choose one "
                             f"of: {', '.join(BACKEND_KINDS)}")
        if self.heuristic and self.stage is None:
            raise InputError("new-plugin: --heuristic describes a stage; give --stage KIND")
        impl = self.impl
        if not re.match(r"^[a-z0-9][a-z0-9._+-]*$", impl):
            raise InputError(f"new-plugin: implementation name {impl!r} must be lower-case "
                             "letters, digits and '.', '_', '+', '-' (give --impl-name)")
        taken = _builtin_label(self.stage, self.backend, impl)
        if taken is not None:  # a config could not choose it: the name would be unusable
            raise InputError(f"new-plugin: {taken} is built in; choose another implementation "
                             "name with --impl-name")

    @property
    def package(self) -> str:
        """The import package: ``dist`` lower-cased with ``-``/``.`` as ``_``."""
        return re.sub(r"[-.]+", "_", self.dist).lower()

    @property
    def entry(self) -> str:
        """The entry-point name: ``dist`` without a ``polarinterp-`` prefix."""
        d = self.dist.lower()
        return d[len("polarinterp-"):] if d.startswith("polarinterp-") and d != "polarinterp-" \
            else d

    @property
    def impl(self) -> str:
        """The implementation name (stage and backend alike: names are per kind)."""
        return self.name or self.entry


#: Import packages a plugin must not be called: it would shadow polarinterp or what it uses.
_TAKEN_PACKAGES = frozenset({"polarinterp", "numpy", "scipy", "pluggy", "pydantic", "yaml", "igl",
                             "cvxpy", "highspy", "pyamg", "pytest"})


def _builtin_label(stage: str | None, backend: str | None, impl: str) -> str | None:
    """The label of the built-in stage or backend already called ``impl``, if any."""
    from polarinterp.registry import get_plugin_manager

    pm = get_plugin_manager(autoload=False)
    for rec in pm.stages(stage) if stage is not None else ():
        if rec.name == impl:
            return rec.label
    for brec in pm.backends(backend) if backend is not None else ():
        if brec.name == impl:
            return brec.label
    return None


# stage kind → (interface, method, signature, result type, built-in, its class, its module,
#               its options class or None, extra class attributes, call arguments,
#               title, class docstring, method docstring, has a status field)
_DELEGATES: dict[str, tuple] = {
    "preprocessor": (
        "Preprocessor", "decompose", "mesh: TriMesh, field: KeyframeField", "PolarKeyframe",
        "polar", "PolarPreprocessor", "polarinterp.plugins.preprocessor", None, "",
        "mesh, field", "a keyframe field to its polar representation (§3.1)",
        "Principal matching and polar Hodge decomposition of a keyframe.",
        "Polar representation of ``field`` (see :class:`polarinterp.stages.Preprocessor`).",
        False, ("KeyframeField", "PolarKeyframe"),
    ),
    "splatter": (
        "Splatter", "splat", "mesh: TriMesh, problem: SplatProblem", "CurvatureSchedule",
        "geodesic", "GeodesicSplatter", "polarinterp.plugins.splatter",
        "GeodesicSplatterOptions",
        '    backend_kind: ClassVar[str | None] = "geodesic"\n'
        '    required_capabilities: ClassVar[frozenset[str]] = frozenset({"paths"})\n',
        "mesh, problem", "matched indices dragged along geodesics (§6.1)",
        "Indices move at constant speed along geodesic vertex paths.",
        "Per-frame indices and loop budgets (see :class:`polarinterp.stages.Splatter`).",
        False, ("CurvatureSchedule", "SplatProblem"),
    ),
    "boundary_optimizer": (
        "BoundaryOptimizer", "optimize", "mesh: TriMesh, problem: BoundaryProblem",
        "PotentialSequence", "exact", "ExactBoundaryOptimizer",
        "polarinterp.plugins.boundary_optimizer", "ExactBoundaryOptions", "",
        "mesh, problem", "loop budgets spread over the boundary (§6.2, eq. 6)",
        "Smoothest-in-time curvature potentials honouring eq. 6.",
        "Potentials of eq. 6 (see :class:`polarinterp.stages.BoundaryOptimizer`).",
        True, ("BoundaryProblem", "PotentialSequence"),
    ),
    "generator_solver": (
        "GeneratorSolver", "solve", "mesh: TriMesh, problem: GeneratorProblem",
        "GeneratorSequence", "dp", "DPGeneratorSolver", "polarinterp.plugins.generator_solver",
        "DPOptions", "", "mesh, problem",
        "generator indices and the harmonic part over time (§7, eq. 7)",
        "Integer generator indices of eq. 7 and the harmonic coefficients they imply.",
        "Generator indices per frame (see :class:`polarinterp.stages.GeneratorSolver`).",
        True, ("GeneratorProblem", "GeneratorSequence"),
    ),
    "detail_interpolator": (
        "DetailInterpolator", "interpolate", "mesh: TriMesh, problem: DetailProblem",
        "DetailSequence", "closed", "ClosedDetailInterpolator",
        "polarinterp.plugins.detail_interpolator", "ClosedDetailOptions", "", "mesh, problem",
        "the detail function over time (§8, eq. 8)",
        "Smoothest-in-time detail function of eq. 8.",
        "Detail function per frame (see :class:`polarinterp.stages.DetailInterpolator`).",
        True, ("DetailProblem", "DetailSequence"),
    ),
    "reconstructor": (
        "Reconstructor", "reconstruct", "mesh: TriMesh, problem: ReconstructionProblem",
        "FrameVectors", "tree", "TreeReconstructor", "polarinterp.plugins.reconstructor", None,
        "", "mesh, problem", "unit vectors from the interpolated connection (§9)",
        "Unit representatives per face and frame from the interpolated connection.",
        "Unit vectors per face and frame (see :class:`polarinterp.stages.Reconstructor`).",
        False, ("FrameVectors", "ReconstructionProblem"),
    ),
    "synchronizer": (
        "Synchronizer", "synchronize", "problem: SynchronizationProblem", "Synchronization",
        "chain", "ChainSynchronizer", "polarinterp.plugins.synchronizer",
        "SynchronizerOptions", "", "problem",
        "one global rotation per frame (§9, eq. 9)",
        "Global rotation per frame (eq. 9).",
        "Rotations per frame (see :class:`polarinterp.stages.Synchronizer`).",
        True, ("Synchronization", "SynchronizationProblem"),
    ),
}

_BACKEND_CLASS = {"poisson": "Poisson", "lp": "LP", "sdp": "SDP", "geodesic": "Geodesic"}
_INTERFACE = {
    "preprocessor": "Preprocessor",
    "matcher": "Matcher",
    "splatter": "Splatter",
    "boundary_optimizer": "BoundaryOptimizer",
    "generator_solver": "GeneratorSolver",
    "detail_interpolator": "DetailInterpolator",
    "reconstructor": "Reconstructor",
    "synchronizer": "Synchronizer",
    "magnitude_interpolator": "MagnitudeInterpolator",
}
_NEEDS_BACKEND = {"matcher": "lp", "splatter": "geodesic"}


def _stage_module(spec: PluginSpec, cls: str) -> str:
    kind = spec.stage
    assert kind is not None
    caps = 'frozenset({"heuristic"})' if spec.heuristic else "frozenset()"
    if kind == "matcher":
        status, comment = ('"feasible"', "  # a heuristic: not proven optimal") \
            if spec.heuristic else ("str(res.status)", "")
        return _template("stage_matcher.py.tmpl").substitute(
            impl=spec.impl, stage_class=cls, capabilities=caps, status=status,
            status_comment=comment)
    if kind == "magnitude_interpolator":
        return _template("stage_magnitude_interpolator.py.tmpl").substitute(
            impl=spec.impl, stage_class=cls, capabilities=caps)
    (iface, method, signature, result, builtin, bcls, bmod, bopts, attrs, call, title, doc,
     mdoc, has_status, types) = _DELEGATES[kind]
    stdlib = ["from typing import ClassVar"]
    if spec.heuristic and has_status:
        stdlib.insert(0, "import dataclasses")
    third = [f"from {bmod} import {', '.join(sorted({bcls, bopts} - {None}))}"]
    if "mesh" in signature:
        third.append("from polarinterp.mesh import TriMesh")
    third.append(f"from polarinterp.stages import {', '.join(sorted({iface, *types}))}")
    third.append("from pydantic import BaseModel, ConfigDict")
    imports = ["\n".join(stdlib), "\n".join(sorted(third, key=lambda x: x.split()[1]))]
    if spec.heuristic and has_status:
        ret = 'dataclasses.replace(result, status="feasible")  # a heuristic: not proven'
    else:
        ret = "result"
    delegate_options = ("self.options.model_dump(), self.backends" if bopts
                        else "None, self.backends")
    options_doc = (f"\n\n    It extends ``{bopts}``, the options of the built-in it delegates to."
                   if bopts else "")
    text = _template("stage_delegate.py.tmpl").substitute(
        impl=spec.impl, stage_class=cls, kind=kind, kind_title=title, method=method,
        builtin=builtin, builtin_import=f"{bmod}.{bcls}", interface=iface,
        imports="\n\n".join(imports),
        options_base=bopts or "BaseModel", options_doc=options_doc, stage_doc=doc,
        class_attrs=attrs, capabilities=caps, signature=signature, result=result,
        method_doc=mdoc, builtin_class=bcls, delegate_options=delegate_options,
        call_args=call, return_expr=ret,
    )
    return text.replace("\n\n\n\n", "\n\n\n")


def _hooks(spec: PluginSpec, stage_cls: str | None, backend_cls: str | None) -> str:
    out = []
    if backend_cls:
        out.append(
            "\n\n@hookimpl\ndef polarinterp_register_backends() -> Iterator[BackendRecord]:\n"
            f'    """The {spec.backend} backend ``{spec.impl}``."""\n'
            f"    yield BackendRecord.from_class({backend_cls})\n"
        )
    if stage_cls:
        out.append(
            "\n\n@hookimpl\ndef polarinterp_register_stages() -> Iterator[StageRecord]:\n"
            f'    """The {spec.stage} ``{spec.impl}``."""\n'
            f"    yield {stage_cls}.record()\n"
        )
    return "".join(out).rstrip("\n")


def _tests(spec: PluginSpec, stage_cls: str | None, backend_cls: str | None) -> tuple[str, str]:
    kit = ["check_plugin"]
    lines: list[str] = [f"from {spec.package} import plugin"]
    tests: list[str] = []
    if backend_cls:
        kit.append("check_backend")
        lines.append(f"from {spec.package}.backend import {backend_cls}")
        tests.append(
            "\n\ndef test_backend_conforms() -> None:\n"
            f'    """The {spec.backend} backend alone: its contract and numerical checks."""\n'
            f"    check_backend({backend_cls})\n"
        )
    if stage_cls:
        kit.append("check_stage")
        lines.append(f"from {spec.package}.stage import {stage_cls}")
        need = _NEEDS_BACKEND.get(spec.stage or "")
        heur = ", heuristic=True" if spec.heuristic else ""
        if need is None:
            body = f"    check_stage({stage_cls}(){heur})\n"
            doc = f"The {spec.stage} alone, on the kit's pipeline inputs."
        elif backend_cls and spec.backend == need:
            body = f'    check_stage({stage_cls}(backends={{"{need}": {backend_cls}()}}){heur})\n'
            doc = f"The {spec.stage} on this package's own {need} backend."
        else:
            lines.append("from polarinterp.registry import get_plugin_manager")
            body = (
                "    pm = get_plugin_manager(autoload=False)\n"
                f'    backend = pm.default_backend("{need}", {stage_cls}.required_capabilities)\n'
                f'    check_stage({stage_cls}(backends={{"{need}": backend.create()}}){heur})\n'
            )
            doc = f"The {spec.stage} on polarinterp's default {need} backend."
        tests.append(f"\n\ndef test_stage_conforms() -> None:\n" f'    """{doc}"""\n' + body)
    head = "\n".join([
        *sorted(x for x in lines if x.startswith("from polarinterp.")),
        f"from polarinterp.testing import {', '.join(sorted(kit))}",
    ])
    own = "\n".join(sorted(x for x in lines if not x.startswith("from polarinterp.")))
    return head + "\n\n" + own, "".join(tests).rstrip("\n")


def plan_plugin(spec: PluginSpec) -> dict[str, str]:
    """The files of the package, ``{relative path: text}`` (nothing is written).

    Parameters
    ----------
    spec : PluginSpec

    Returns
    -------
    dict of str to str
    """
    camel = _camel(spec.impl)
    stage_cls = f"{camel}{_INTERFACE[spec.stage]}" if spec.stage else None
    backend_cls = f"{camel}{_BACKEND_CLASS[spec.backend]}" if spec.backend else None
    parts = [f"a {spec.stage} stage" if spec.stage else "",
             f"a {spec.backend} backend" if spec.backend else ""]
    what = " and ".join(p for p in parts if p)
    what = what.replace("a lp ", "an lp ")
    description = f"A polarinterp plugin: {what} named '{spec.impl}'"
    api = f"{API_VERSION[0]}.{API_VERSION[1]}"
    files: dict[str, str] = {}
    pkg = f"src/{spec.package}"
    record_imports = ", ".join(
        r for r, c in (("BackendRecord", backend_cls), ("StageRecord", stage_cls)) if c
    )
    class_imports = "\n".join(
        f"from {spec.package}.{m} import {c}"
        for m, c in (("backend", backend_cls), ("stage", stage_cls)) if c
    )
    files[f"{pkg}/plugin.py"] = _template("plugin.py.tmpl").substitute(
        record_imports=f"from polarinterp.records import {record_imports}\n",
        class_imports=class_imports, api=api, hooks=_hooks(spec, stage_cls, backend_cls),
    ) + "\n"
    files[f"{pkg}/__init__.py"] = _template("init.py.tmpl").substitute(description=description)
    if stage_cls:
        files[f"{pkg}/stage.py"] = _stage_module(spec, stage_cls)
    if backend_cls:
        files[f"{pkg}/backend.py"] = _template(f"backend_{spec.backend}.py.tmpl").substitute(
            impl=spec.impl, backend_class=backend_cls)
    imports, tests = _tests(spec, stage_cls, backend_cls)
    n_b, n_s = int(bool(backend_cls)), int(bool(stage_cls))
    counts = f'{{"backends": {n_b}, "stages": {n_s}, "meshes": 0, "numerical": {n_b + n_s}}}'
    files[f"tests/test_{spec.package}.py"] = _template("test.py.tmpl").substitute(
        dist=spec.dist, imports=imports, counts=counts, tests=tests) + "\n"
    files["pyproject.toml"] = _template("pyproject.toml.tmpl").substitute(
        dist=spec.dist, description=description, entry=spec.entry, package=spec.package,
        polarinterp_version=".".join(__version__.split(".")[:2]))
    files["README.md"] = _readme(spec, stage_cls, backend_cls, description, api)
    return files


def _readme(spec: PluginSpec, stage_cls: str | None, backend_cls: str | None,
            description: str, api: str) -> str:
    args = [spec.dist]
    contents, labels, usage = [], [], []
    if spec.stage:
        args.append(f"--stage {spec.stage}")
        heur = " It declares the `heuristic` capability." if spec.heuristic else ""
        contents.append(f"* **{spec.stage} `{spec.impl}`** (`src/{spec.package}/stage.py`, "
                        f"class `{stage_cls}` with its options model `{stage_cls}Options`)."
                        + heur)
        labels.append(f"{spec.stage} '{spec.impl}'")
        usage.append(f"  {spec.stage}:\n    name: {spec.impl}\n    options: {{}}")
    if spec.heuristic:
        args.append("--heuristic")
    if spec.backend:
        args.append(f"--backend {spec.backend}")
        contents.append(f"* **{spec.backend} backend `{spec.impl}`** "
                        f"(`src/{spec.package}/backend.py`, class `{backend_cls}`).")
        labels.append(f"{spec.backend} backend '{spec.impl}'")
    if spec.name:
        args.append(f"--name {spec.name}")
    config = [f"plugins: [{spec.dist}]     # optional: a missing or broken install is an error"]
    if usage:
        config.append("stages:")
        config.extend(usage)
        if spec.backend and _NEEDS_BACKEND.get(spec.stage or "") == spec.backend:
            config[-1] = config[-1].replace("    options: {}", f"    backend: {spec.impl}\n"
                                            "    options: {}")
    if spec.backend:
        config.append(f"backends:\n  {spec.backend}: {spec.impl}")
    usage_text = "Select it in a run config (`polarinterp validate my-run.yaml` checks it):\n\n" \
        "```yaml\n" + "\n".join(config) + "\n```"
    kind = "stage" if spec.stage and not spec.backend else (
        "backend" if spec.backend and not spec.stage else "")
    return _template("README.md.tmpl").substitute(
        dist=spec.dist, description=description,
        args=" ".join(args), contents="\n".join(contents), package=spec.package,
        entry=spec.entry, api=api, plugins_type=f" --type {kind}" if kind else "",
        usage=usage_text, labels=", ".join(f"`{lab}`" for lab in labels),
    )


def write_plugin(spec: PluginSpec, directory: str | Path, *, force: bool = False) -> Path:
    """Render the package and write it to ``directory`` atomically.

    Parameters
    ----------
    spec : PluginSpec
    directory : path
        The package's root; it must not exist (or be empty) unless ``force``.
    force : bool
        Replace an existing non-empty directory.

    Returns
    -------
    Path
        ``directory``.

    Raises
    ------
    InputError
        ``directory`` exists and is not empty (without ``force``), or its parent does
        not exist.
    """
    from polarinterp.io.atomic import atomic_output_dir

    files = plan_plugin(spec)
    target = Path(directory)
    if not force and target.is_dir() and any(target.iterdir()):
        raise InputError(f"{target}: directory exists and is not empty (choose another "
                         "--dir, or --force to replace it)")
    with atomic_output_dir(target, overwrite=force) as tmp:
        for rel, text in files.items():
            path = Path(tmp) / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
    return target
