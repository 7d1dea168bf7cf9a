"""Sphinx configuration of the lyapforce documentation.

Build (warnings are errors)::

    python -m sphinx -W -b html docs docs/_build/html

The API reference, the CLI reference, the problem-file reference, the errata table and the
robot pages are generated at build time from the code by ``_ext/lyapforce_docs.py``; the
notebooks are executed by myst-nb.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))
# The notebook kernels and `python -m lyapforce` subprocesses import this checkout too.
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import lyapforce  # noqa: E402

project = "lyapforce"
author = "lyapforce developers"
copyright = "lyapforce developers, BSD-3-Clause"  # noqa: A001 - Sphinx's name
version = release = lyapforce.__version__

extensions = [
    "lyapforce_docs",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
    "sphinx_copybutton",
]

exclude_patterns = ["_build", "**.ipynb_checkpoints", "generated/notebooks/*.py"]
templates_path = ["_templates"]
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
# Help texts name flags (--proof, --k-min): smartquotes would print them with an en dash
# ("proven with –proof"), which cannot be pasted back into a shell.
smartquotes = False

# -- API reference: autodoc + autosummary + numpydoc, robust to docstring edits elsewhere.
autosummary_generate = True
autosummary_imported_members = False
autodoc_typehints = "none"  # the numpydoc sections state the types
autodoc_member_order = "bysource"
autodoc_mock_imports: list[str] = []
numpydoc_show_class_members = False  # members come from the class template (autodoc)
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
numpydoc_xref_param_type = False
nitpicky = False

# -- notebooks: executed at build time, failures fail the build.
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
myst_enable_extensions = ["dollarmath"]

# -- HTML
html_theme = "alabaster"
html_title = f"lyapforce {release}"
html_static_path: list[str] = []
html_theme_options = {"description": "Certified gains for a force/position controller in elastic contact"}
