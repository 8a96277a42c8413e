"""Cells of the CSV files mvcap writes, safe to open in Excel, LibreOffice or Google Sheets.

A spreadsheet reads a cell that starts with ``=``, ``+``, ``-`` or ``@`` (and, in some, a tab or a carriage
return) as a formula: a trial folder named ``=HYPERLINK(...)`` would run as one in study.csv. As OWASP's
"CSV Injection" page advises, such text cells get a leading apostrophe (``'=1+2*3``), which the spreadsheet
shows as the text itself. Numbers mvcap writes stay numbers: an int or float value is never changed
(``-0.5`` stays ``-0.5``), and neither is text that is a plain decimal number (``-12.5``, ``+3``,
``1e-05``), which a spreadsheet reads as that number, not as a formula.

Every CSV writer of mvcap passes its cells through :func:`csv_cell`; the ``csv`` module does the quoting.
"""

from __future__ import annotations

import re

#: first characters that make a spreadsheet evaluate a cell (OWASP, CSV Injection)
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")
_PLAIN_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def csv_text(text: str) -> str:
    """``text`` as a CSV cell that no spreadsheet evaluates: with a leading ``'`` when it starts like a formula
    (:data:`FORMULA_STARTS`) and is not a plain decimal number."""
    if text.startswith(FORMULA_STARTS) and not _PLAIN_NUMBER.fullmatch(text):
        return "'" + text
    return text


def csv_cell(value, float_format: str = "") -> str:
    """A CSV cell for ``value``: "" for None, an int or float (``float_format``, e.g. ".4g") as the number,
    anything else as its text through :func:`csv_text`."""
    if value is None:
        return ""
    if isinstance(value, float):
        return format(value, float_format)
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return csv_text(str(value))
