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


# --------------------------------------------------------------------------------------
# the module reference: one page per module of the package, written at each build
# --------------------------------------------------------------------------------------

MODULES_DIR = os.path.join(os.path.dirname(__file__), "reference", "modules")


def _modules() -> list[str]:
    """The package's modules, without the ones kept at an old path (they forward)."""
    import pkgutil

    import wetgran

    names = []
    for info in pkgutil.walk_packages(wetgran.__path__, "wetgran."):
        spec = info.module_finder.find_spec(info.name)  # type: ignore[call-arg]
        origin = getattr(spec, "origin", None) if spec is not None else None
        if origin and "deprecation import forward" in open(origin, encoding="utf-8").read():
            continue
        names.append(info.name)
    return sorted(names)


def _page(name: str) -> str:
    """A module's page; a subpackage's shows its docstring (its names are documented
    in the modules that define them)."""
    import importlib

    is_package = hasattr(importlib.import_module(name), "__path__")
    options = "" if is_package else "   :members:\n"
    return f"# `{name}`\n\n```{{eval-rst}}\n.. automodule:: {name}\n{options}```\n"


def _write_module_pages(app: object) -> None:
    os.makedirs(MODULES_DIR, exist_ok=True)
    wanted = {f"{name}.md": _page(name) for name in _modules()}
    for stale in set(os.listdir(MODULES_DIR)) - set(wanted):
        os.remove(os.path.join(MODULES_DIR, stale))
    for page, text in wanted.items():
        path = os.path.join(MODULES_DIR, page)
        if not os.path.exists(path) or open(path, encoding="utf-8").read() != text:
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(text)


def setup(app: object) -> None:
    app.connect("builder-inited", _write_module_pages)  # type: ignore[attr-defined]
