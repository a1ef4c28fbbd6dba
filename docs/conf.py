"""Sphinx configuration of the wetgran documentation (``make docs``)."""

from __future__ import annotations

import os
import sys

# the package's sources, so that autodoc documents this tree (an installed
# wetgran, e.g. the editable install of ``make``, is the same code)
sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "workflow")))

project = "wetgran"
author = "the wetgran developers"
copyright = "the wetgran developers; GPL-2.0-only"

try:
    import importlib.metadata

    release = importlib.metadata.version("wetgran")
except Exception:  # pragma: no cover - a tree without an installed wetgran
    release = "0+unknown"
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinxarg.ext",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "data", "figures", "Thumbs.db", ".DS_Store"]

myst_enable_extensions = ["dollarmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
# sphinx-argparse registers a domain without ``resolve_any_xref``; MyST reports
# that once per build, it is not a problem of the pages
suppress_warnings = ["myst.domains"]

autodoc_member_order = "bysource"
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

html_theme = "alabaster"
html_title = f"wetgran {release}"
html_theme_options = {"description": "Yield stress of wet granular matter with LAMMPS"}
