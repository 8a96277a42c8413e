"""JSON parsing with clean errors."""

from __future__ import annotations

import json

from mvcap.calib.formats._common import Where


def load_json(text: str, where: Where):
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise where.error(f"not valid JSON at line {e.lineno}, column {e.colno}: {e.msg}") from None
    except (RecursionError, ValueError) as e:
        raise where.error(f"not valid JSON: {type(e).__name__}") from None
