"""Sphinx configuration: the docs/*.md pages (MyST) and the API reference from the numpydoc docstrings.

Build (from the repository root)::

    pip install -e ".[docs]"
    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from importlib.metadata import version as _version

project = "urbangng"
author = "urbangng developers"
copyright = "urbangng developers, BSD-3-Clause"
version = release = _version("urbangng")  # the installed package; autodoc imports it later

extensions = [
    "sphinx.ext.autodoc",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# Offline: the theme that ships with Sphinx, nothing fetched at build time.
html_theme = "alabaster"
html_title = f"urbangng {release}"

# MyST: anchors for the headings (down to ####) of the .md pages, so that page.md#heading links resolve.
myst_heading_anchors = 4

# autodoc: the public API as __all__ names it, in source order.
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc "Parameters" sections give the types
autodoc_default_options = {"members": True, "show-inheritance": False}

# numpydoc: class members come from autodoc (no autosummary stub pages).
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
