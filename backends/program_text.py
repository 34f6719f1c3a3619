"""Text from the input (can names, robot and joint names, file names) made safe for one program
format each: a safe character set, everything else replaced, the length bounded.

A program moves a real arm and opens a real valve, so nothing a palette file or a URDF says may
end up as a statement. Each function returns text that cannot leave the literal or comment it is
written into, whatever it was given.
"""
from __future__ import annotations

import re
import unicodedata

MAX_LABEL = 60
"""Longest label written into a program (characters)."""

# Left out on purpose: quotes and backslashes (string ends and escapes), parentheses and ';'
# (G-code comments), '!', '~', '?' (GRBL's real-time commands, acted on anywhere in the stream),
# '*' (a RepRap checksum), '%' and '#' (program delimiters and parameters in some dialects).
_SAFE = re.compile(r"[^A-Za-z0-9 _.,:+\-/=@&']")
_IDENTIFIER = re.compile(r"[^A-Za-z0-9_]")


def _ascii(text: str) -> str:
    """Accents folded to their letters (é → e), other characters dropped later."""
    return unicodedata.normalize("NFKD", str(text)).encode("ascii", "ignore").decode("ascii")


def _label(text: str, limit: int) -> str:
    cleaned = _SAFE.sub("_", _ascii(text))
    cleaned = re.sub(r"\s+", " ", cleaned).strip()
    if len(cleaned) > limit:
        cleaned = cleaned[:limit - 3].rstrip() + "..."
    return cleaned


def urscript_string(text: str, limit: int = MAX_LABEL) -> str:
    """The inside of a URScript double-quoted string literal: no quote, no backslash, no control
    character, no line break (URScript strings have no escapes to rely on)."""
    return _label(text, limit)


def gcode_comment(text: str, limit: int = MAX_LABEL) -> str:
    """The inside of a G-code ``( … )`` comment: no parenthesis, no ``;`` (a comment to the end of
    the line in most dialects), no line break."""
    return _label(text, limit)


def identifier(text: str, fallback: str = "saypaint_job", limit: int = 40) -> str:
    """A program or function name: letters, digits and underscores, starting with a letter."""
    name = _IDENTIFIER.sub("_", _ascii(text))[:limit].strip("_")
    return name if name[:1].isalpha() else fallback


def csv_field(text: str, limit: int = 80) -> str:
    """A CSV header field: no comma, quote or line break, and no leading ``=+-@`` that a
    spreadsheet would run as a formula."""
    field = _label(text, limit).replace(",", "_").replace("'", "_")
    return field.lstrip("=+-@") or "_"
