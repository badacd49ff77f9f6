"""Sphinx configuration of the API reference (autodoc + napoleon). Built, warnings as errors, by
``python -m sphinx -W -b html docs/api docs/api/_build`` (tests/unit/test_api_docs.py)."""
import re

project = "spvmpi"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the docstrings give types and units
napoleon_numpy_docstring = True
napoleon_google_docstring = True
napoleon_use_ivar = True  # "Attributes" as a field list: dataclass fields are not described twice
exclude_patterns = ["_build"]
html_theme = "alabaster"
suppress_warnings = ["ref.python"]  # a short name documented in two modules (e.g. main)


_LITERAL = re.compile(r"(``.*?``)")


def _plain_text_maths(app, what, name, obj, options, lines):
    """The docstrings write norms as plain text (``|F_i|``, ``|t - s|``): outside inline
    literals a bar is escaped, so reStructuredText does not read it as a substitution."""
    for k, line in enumerate(lines):
        parts = _LITERAL.split(line)
        lines[k] = "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


def setup(app):
    app.connect("autodoc-process-docstring", _plain_text_maths)
