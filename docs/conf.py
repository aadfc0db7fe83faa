"""Sphinx configuration of the openmm-granular documentation.

Build: ``pip install ".[docs]"`` then ``sphinx-build -W --keep-going -b html docs
docs/_build/html``.  The tutorials (``docs/tutorials/*.py``) are executed at build time
by sphinx-gallery, on small sizes, and their figures embedded.
"""

import os
import re
import sys

from sphinx.ext import autosummary

import openmm_granular

project = "openmm-granular"
author = "the openmm-granular developers"
release = version = openmm_granular.__version__
copyright = "2026, the openmm-granular developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "results/**/*.md", "tutorials/*", "gallery/*.ipynb",
                    "gallery/*.py", "gallery/*.zip", "gallery/*.md5", "gallery/*.json"]

# Smart quotes and ellipses, but no dashes: "--quick" outside a literal must stay an option,
# not become "–quick" (the pages write their en dashes as "–").
smartquotes_action = "qe"

myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

autosummary_generate = True
# A summary is the docstring's first sentence, cut at ". "; the docstrings cite the paper's
# figures and equations ("(Fig. 2a)"), so these are abbreviations, not ends of sentences.
autosummary.WELL_KNOWN_ABBREVIATIONS = (*autosummary.WELL_KNOWN_ABBREVIATIONS,
                                        "Fig.", "Figs.", "Eq.", "Eqs.", "Ref.", "Sec.")
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_mock_imports = []
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

sphinx_gallery_conf = {
    "image_scrapers": ("gallery_checks.scrape_checked",),  # refuses empty panels
    "examples_dirs": "tutorials",
    "gallery_dirs": "gallery",
    "filename_pattern": r"/t\d\d_",  # every tutorial is executed
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "show_memory": False,
    "default_thumb_file": None,
    "abort_on_example_error": True,
}

html_theme = "furo"
html_title = f"openmm-granular {version}"
html_static_path = []

# the tutorials run the package's own defaults, quietly
os.environ.setdefault("TQDM_DISABLE", "1")
os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")  # the sweep tutorial's cluster
sys.path.insert(0, os.path.abspath(".."))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # gallery_checks


# The docstrings write |v|, |E - E_0|, |ΔE/E| as physicists do; to reStructuredText a bar
# starts a substitution.  Bars outside ``literals`` are escaped as the docstrings are read.
_LITERAL = re.compile(r"(``.*?``)")


def _escape_bars(app, what, name, obj, options, lines):
    for i, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("|", "+")):
            parts = _LITERAL.split(line)
            lines[i] = "".join(p if p.startswith("``") else p.replace("|", r"\|")
                               for p in parts)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
