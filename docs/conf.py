"""Sphinx configuration of the drillnes documentation (built with ``sphinx-build -W docs docs/_build/html``)."""

import shutil
import sys
from pathlib import Path

import jupyter_server_mathjax

import drillnes

project = "drillnes"
author = "the drillnes developers"
copyright = "2026, the drillnes developers"
version = release = drillnes.__version__

# The extensions of this site (docs/_ext): the architecture page's layers, generated from drillnes.LAYERS.
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_nb",
    "sphinx_gallery.gen_gallery",
    "architecture",
]

# Markdown pages are MyST; notebooks (the tutorial, the command-line page) are executed at every build, so a
# change that breaks them breaks the build.
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_merge_streams = True

exclude_patterns = [
    "_build",
    "numerics.md",
    "examples",
    "**.ipynb_checkpoints",
    "auto_examples/*.ipynb",
    "auto_examples/*.py",
    "auto_examples/*.zip",
    "auto_examples/*.md5",
    "auto_examples/*.json",
]

autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": False, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
napoleon_numpy_docstring = True
napoleon_google_docstring = False

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "write_computation_times": False,  # its page loads DataTables from a CDN
}

html_theme = "pydata_sphinx_theme"
html_title = f"drillnes {release}"
# MathJax from a Python package (MathJax 2.7 of jupyter-server-mathjax), served from the site itself: the pages
# render their formulas without a CDN, offline and in CI.
_MATHJAX = Path(jupyter_server_mathjax.__file__).parent / "static"
mathjax_path = "mathjax/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full"
# MathJax 2 reads its own configuration: the notebooks' sections carry tex2jax_ignore, and their formulas the class
# "math", which must still be typeset.
mathjax2_config = {
    "tex2jax": {
        "inlineMath": [["\\(", "\\)"]],
        "displayMath": [["\\[", "\\]"]],
        "processEscapes": True,
        "processClass": "tex2jax_process|mathjax_process|math|output_area",
    },
    # The package ships the STIX-Web fonts only (as Jupyter configures it).
    "HTML-CSS": {"availableFonts": [], "preferredFont": None, "webFont": "STIX-Web", "imageFont": None},
}
html_static_path = ["_static"]
html_js_files = ["page-state.js"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False


def _absolute_values_are_not_substitutions(app, what, name, obj, options, lines):
    """The docstrings write formulas in plain text, where |w| is an absolute value; reStructuredText would read
    it as a substitution reference. Escape the bars (no docstring uses substitutions or tables)."""
    lines[:] = [line.replace("|", "\\|") for line in lines]


def _copy_mathjax(app, exception):
    if exception is None and app.builder.format == "html":
        shutil.copytree(_MATHJAX, Path(app.outdir) / "_static" / "mathjax", dirs_exist_ok=True)


def setup(app):
    app.connect("autodoc-process-docstring", _absolute_values_are_not_substitutions)
    app.connect("build-finished", _copy_mathjax)
