"""The one user-facing error class: a message naming the problem and a hint naming the fix.

The CLI turns a :class:`SaypaintError` into one line on stderr and exit status 2; every other
exception is a bug and keeps its traceback.
"""
from __future__ import annotations


class SaypaintError(Exception):
    """A problem with the user's input or options, with the fix in ``hint``."""

    def __init__(self, message: str, hint: str = ""):
        super().__init__(message)
        self.message = message
        self.hint = hint

    def one_line(self) -> str:
        text = self.message.rstrip(". ")
        if self.hint:
            text += f" — {self.hint}"
        return " ".join(text.split())

    def __str__(self) -> str:
        return self.one_line()
