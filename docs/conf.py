"""Sphinx configuration of peginsert's documentation: the design document (``method.md``, read
by MyST) and the API reference, built from the numpydoc docstrings by autodoc and napoleon.

Build it with ``sphinx-build -W -b html docs docs/_build/html`` (``pip install -e '.[docs]'``);
``tests/test_docs.py`` does the same with warnings as errors.
"""

from __future__ import annotations

import peginsert

project = "peginsert"
author = "the peginsert authors"
copyright = "the peginsert authors"
release = peginsert.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]

# numpydoc docstrings, read by napoleon (numpy style only).
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = False

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}
autosummary_generate = False
# Type fields such as "ndarray, shape (n, 3)" name no object, and the many fields called "n"
# would make them ambiguous references: those are not warnings worth failing on.
suppress_warnings = ["ref.python"]

# Headings of method.md become link targets ("method.md#geometry-of-the-chamfer-crossing").
myst_heading_anchors = 3

html_theme = "alabaster"
html_title = f"peginsert {release}"
