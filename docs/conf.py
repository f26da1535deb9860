"""Sphinx configuration of the insthermal documentation (``make docs``)."""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

project = "insthermal"
author = "insthermal developers"
from insthermal import __version__ as release  # noqa: E402

extensions = ["myst_nb", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax", "sphinxarg.ext"]
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_ivar = True
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "none"
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
# the notebooks run at build time (INSTHERMAL_FAST=1 shortens them, as in the tests)
nb_execution_mode = "force"
nb_execution_timeout = 900
nb_execution_raise_on_error = True
nb_execution_show_tb = True
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
# the scientific-Python ecosystem's theme (numpy, scipy, pandas); wide enough for usage lines and code cells
html_theme = "pydata_sphinx_theme"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2, "secondary_sidebar_items": ["page-toc"]}
html_static_path = []
copyright = "insthermal developers"
# options are printed as typed: no "--" turned into an en-dash, no curly quotes
smartquotes = False
# napoleon turns "t_s : ndarray" into fields whose names several classes share: not a broken reference
suppress_warnings = ["myst.header", "ref.python"]
# cross-references to names outside the project are not errors
nitpicky = False
os.environ.setdefault("MPLBACKEND", "Agg")
