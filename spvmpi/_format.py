"""Number formatting for generated reports and tables (one helper for the whole package).

``fmt(x)`` writes ``x`` to a few significant digits, with `` ± err`` when an error is given, and
a placeholder for a missing or non-finite value, so that a table never shows ``nan``.
"""
from __future__ import annotations

import json
import math


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and not math.isfinite(x))


def fmt(x, err=None, digits: int = 3, err_digits: int = 2, missing: str = "—") -> str:
    """``x`` to ``digits`` significant digits (exact zero as "0"), then `` ± err`` to
    ``err_digits`` digits when ``err`` is finite; ``missing`` for None or a non-finite float.
    Values that are not numbers (e.g. strings) are written with ``str``."""
    if _missing(x):
        return missing
    if not isinstance(x, (int, float)) or isinstance(x, bool):
        return str(x)
    text = "0" if x == 0 else f"{x:.{digits}g}"
    if not _missing(err):
        text += f" ± {err:.{err_digits}g}"
    return text


def pm(x, err, digits: int = 4, err_digits: int = 2, missing: str = "—") -> str:
    """``x ± err`` with both always written (a missing part as ``missing``)."""
    return f"{fmt(x, digits=digits, missing=missing)} ± {fmt(err, digits=err_digits, missing=missing)}"


def document_json(doc, digits: int = 10) -> str:
    """``doc`` as the JSON text of a committed document, every finite float to ``digits``
    significant digits: the last bits of a least-squares fit differ between NumPy/BLAS builds,
    and a committed document must re-render byte for byte wherever its test runs."""
    def rounded(x):
        if isinstance(x, float) and math.isfinite(x):
            return float(f"{x:.{digits}g}")
        if isinstance(x, dict):
            return {k: rounded(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [rounded(v) for v in x]
        return x

    return json.dumps(rounded(doc), indent=1, default=float) + "\n"
