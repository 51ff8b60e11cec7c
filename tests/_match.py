"""Test helper: a ``pytest.raises(match=...)`` pattern for a whole error message, literally."""

from __future__ import annotations

import re


def whole(text: str) -> str:
    """``^text$`` with every character literal: a mutated word, argument name or number in the
    message no longer matches (a ``match="a"`` pattern would)."""
    return "^" + re.escape(text) + "$"
