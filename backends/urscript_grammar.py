"""The URScript the ``arm`` back end writes, as a grammar: every line must be one of these
statements, so a program with anything else in it — an inserted ``movel``, a ``speedj``, a second
``def``, a string that breaks out of its quotes — is not read at all.

    def NAME():
      # comment
      set_digital_out(INT, True|False)
      movej([FLOAT, …], a=FLOAT, v=FLOAT)
      servoj([FLOAT, …], t=FLOAT, lookahead_time=FLOAT, gain=FLOAT)
      popup("TEXT", title="saypaint", blocking=True)
      sleep(FLOAT)
      write_output_integer_register(INT, INT)
      if read_output_integer_register(INT) == INT:
        popup("TEXT", title="saypaint", blocking=True)
        halt
      end
    end
    NAME()

FLOAT is a plain decimal number (no NaN, no infinity, no exponent); TEXT has no quote or
backslash.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

_F = r"-?[0-9]+(?:\.[0-9]+)?"
_LIST = rf"\[({_F}(?:, {_F})*)\]"
_NAME = r"[A-Za-z][A-Za-z0-9_]*"

STATEMENTS: dict[str, re.Pattern] = {
    "comment": re.compile(r"  #[^\r\n]*"),
    "set_digital_out": re.compile(r"  set_digital_out\(([0-9]{1,2}), (True|False)\)"),
    "movej": re.compile(rf"  movej\({_LIST}, a=({_F}), v=({_F})\)"),
    "servoj": re.compile(rf"  servoj\({_LIST}, t=({_F}), lookahead_time=({_F}), gain=({_F})\)"),
    "popup": re.compile(r'  popup\("([^"\\\r\n]*)", title="saypaint", blocking=True\)'),
    "sleep": re.compile(rf"  sleep\(({_F})\)"),
    "progress": re.compile(r"  write_output_integer_register\(([0-9]{1,2}), ([0-9]{1,9})\)"),
    "guard": re.compile(r"  if read_output_integer_register\(([0-9]{1,2})\) == ([0-9]{1,9}):"),
    "guard_popup": re.compile(r'    popup\("([^"\\\r\n]*)", title="saypaint", blocking=True\)'),
    "halt": re.compile(r"    halt"),
    "guard_end": re.compile(r"  end"),
}
GUARD = ("guard", "guard_popup", "halt", "guard_end")
"""The statements, in order, of the guard against running a finished program again."""


class ScriptError(ValueError):
    """A line that is not a statement the back end writes."""


@dataclass(frozen=True)
class Statement:
    line: int
    """1-based line number in the program."""
    kind: str
    args: tuple


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(", "))


def _args(kind: str, m: re.Match) -> tuple:
    if kind == "set_digital_out":
        return int(m.group(1)), m.group(2) == "True"
    if kind == "movej":
        return _floats(m.group(1)), float(m.group(2)), float(m.group(3))
    if kind == "servoj":
        return _floats(m.group(1)), float(m.group(2)), float(m.group(3)), float(m.group(4))
    if kind == "popup":
        return (m.group(1),)
    if kind == "sleep":
        return (float(m.group(1)),)
    if kind in ("progress", "guard"):
        return int(m.group(1)), int(m.group(2))
    if kind == "guard_popup":
        return (m.group(1),)
    return ()


def parse(text: str) -> list[Statement]:
    """The program's body statements in order; raises ScriptError naming the first line that is
    not one of the grammar's."""
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if len(lines) < 3:
        raise ScriptError("the program is shorter than def, end and a call")
    head = re.fullmatch(rf"def ({_NAME})\(\):", lines[0])
    if head is None:
        raise ScriptError(f"line 1 is not 'def NAME():': {lines[0][:60]!r}")
    name = head.group(1)
    if lines[-2] != "end" or lines[-1] != f"{name}()":
        raise ScriptError(f"the program does not end with 'end' and '{name}()'")
    out = []
    for number, line in enumerate(lines[1:-2], start=2):
        for kind, pattern in STATEMENTS.items():
            m = pattern.fullmatch(line)
            if m is not None:
                out.append(Statement(number, kind, _args(kind, m)))
                break
        else:
            raise ScriptError(f"line {number} is not a statement saypaint writes: {line[:60]!r}")
    return out
