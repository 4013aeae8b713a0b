"""Sphinx configuration of mmac's documentation site (``scripts/docs`` builds it, warnings as
errors). Pages are Markdown (MyST); the API reference comes from the numpydoc-style
docstrings (napoleon); the gallery runs ``examples/gallery/*.py`` at build time
(sphinx-gallery) and keeps their figures."""

from __future__ import annotations

import os
import pathlib

import mmac

ROOT = pathlib.Path(__file__).resolve().parents[1]
os.environ.setdefault("MPLBACKEND", "Agg")

project = "mmac"
author = "the mmac developers"
copyright = "2026, the mmac developers"
release = mmac.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "auto_examples/*.ipynb", "auto_examples/*.py", "auto_examples/*.zip"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
# Links from the Markdown pages to files of the repository (tests, examples) are plain text
# here: the site documents the package, the repository is one click away.
# The docstrings' types ("array_like, shape (n,)") become cross-references word by word; "n"
# names several attributes (Plant.n, Scenario.n): that ambiguity is not worth a warning.
suppress_warnings = ["myst.xref_missing", "ref.python"]

# The docstrings are numpydoc-style; napoleon reads them without numpydoc's validation.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_ivar = True  # "Attributes" as fields: no second description of dataclass fields
napoleon_use_rtype = False
autosummary_generate = True
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented"
autodoc_member_order = "bysource"

html_theme = "pydata_sphinx_theme"
html_title = f"mmac {release}"
html_static_path: list = []
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples" / "gallery"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "show_memory": False,
}
