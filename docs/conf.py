"""Sphinx configuration: the API reference (``docs/api/``) and the Markdown docs.

Build: ``pip install -e '.[docs]'`` then ``sphinx-build -W -b html docs docs/_build/html``
(warnings are errors; ``.ci/run`` does exactly this). Open ``docs/_build/html/index.html``.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from polarinterp import __version__  # noqa: E402

project = "polarinterp"
author = "the polarinterp authors"
release = version = __version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# numpydoc-style docstrings, read by napoleon
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # "Attributes" as :ivar: fields (no duplicate attribute entries)
napoleon_use_rtype = False
napoleon_custom_sections = [("Shapes", "params_style")]

autodoc_default_options = {
    "members": True,
    "member-order": "bysource",
    "show-inheritance": True,
    "ignore-module-all": True,  # a module documents what it defines, not what it re-exports
}
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autoclass_content = "class"
autodoc_class_signature = "separated"
add_module_names = False

# Docstrings write sizes as |V|, |E|, |F|, |B| (vertices, edges, faces, boundary loops);
# in reStructuredText those are substitution references, so define them as themselves.
rst_prolog = "\n".join(
    f".. |{s}| replace:: \\|{s}\\|" for s in ("V", "E", "F", "B", "F_r", "E_int", "T", "S")
) + "\n"

myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

html_theme = "alabaster"
html_title = f"polarinterp {release}"
html_static_path: list[str] = []
html_theme_options = {"page_width": "1100px", "sidebar_width": "260px"}
