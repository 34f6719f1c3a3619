"""The command and step reference, generated from the code so that it cannot drift from it.

``python -m saypaint.cli.reference`` rewrites ``docs/reference.md``; a test regenerates it and fails
on any difference. Steps come from the catalog (their docstrings and config fields), commands
from the click group (their help and options).
"""
from __future__ import annotations

import dataclasses
import inspect
import sys
from pathlib import Path

import click

from saypaint.options import describe_options
from saypaint.passes import STEP_KINDS, registry

KIND_TITLES = {"frontend": "Front ends", "pass": "Passes", "backend": "Back ends"}
DEFAULT_PATH = Path(__file__).resolve().parents[2] / "docs" / "reference.md"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _step_section(spec) -> list[str]:
    doc = inspect.cleandoc(spec.fn.__doc__ or "")
    lines = [f"#### `{spec.name}`", "", doc or "(undocumented)", ""]
    facts = []
    if spec.suffixes:
        facts.append(f"reads {', '.join(f'`{s}`' for s in spec.suffixes)}")
    if spec.requires:
        facts.append(f"needs {', '.join(f'`{r}`' for r in spec.requires)}")
    if spec.provides:
        facts.append(f"provides {', '.join(f'`{p}`' for p in spec.provides)}")
    if facts:
        lines += ["; ".join(facts).capitalize() + ".", ""]
    rows = describe_options(spec.config)
    if rows:
        prefix = spec.name
        lines += ["| option | type | default | meaning |", "| --- | --- | --- | --- |"]
        lines += [f"| `{prefix}.{name}` | {_cell(kind)} | `{_cell(default)}` | {_cell(text)} |"
                  for name, kind, default, text in rows]
        lines.append("")
    else:
        lines += ["No options.", ""]
    return lines


def _command_section(name: str, command: click.Command, ctx: click.Context) -> list[str]:
    sub = click.Context(command, info_name=name, parent=ctx)
    usage = " ".join(command.collect_usage_pieces(sub))
    lines = [f"### `saypaint {name} {usage}`", "",
             inspect.cleandoc(command.help or ""), ""]
    opts = [p for p in command.params if isinstance(p, click.Option) and not p.hidden]
    if opts:
        lines += ["| option | meaning |", "| --- | --- |"]
        for p in opts:
            names = ", ".join(f"`{o}`" for o in p.opts + p.secondary_opts)
            extra = ""
            if p.show_default and p.default not in (None, False, ()):
                extra = f" (default `{p.default}`)"
            lines.append(f"| {names} | {_cell((p.help or '') + extra)} |")
        lines.append("")
    return lines


def reference_markdown() -> str:
    """The whole reference: every command, then every step with every option."""
    from saypaint.cli import main
    ctx = click.Context(main, info_name="saypaint")
    lines = ["# saypaint reference", "",
             "Generated from the code by `python -m saypaint.cli.reference`; do not edit by hand.", "",
             "## Commands", ""]
    for name in sorted(main.commands):
        lines += _command_section(name, main.commands[name], ctx)
    lines += ["## Steps", "",
              "Set a step's option with `--set STEP.OPTION=VALUE` (`compile`) or `--set OPTION=VALUE` "
              "(`run`, `export`). Tuples are comma-separated.", ""]
    steps = sorted(registry().values(), key=lambda s: (STEP_KINDS.index(s.kind), s.name))
    for kind in STEP_KINDS:
        lines += [f"### {KIND_TITLES[kind]}", ""]
        for spec in (s for s in steps if s.kind == kind):
            assert dataclasses.is_dataclass(spec.config)
            lines += _step_section(spec)
    lines += _svg_causes()
    return "\n".join(lines).rstrip() + "\n"


def _svg_causes() -> list[str]:
    """What the svg step counts when it cannot paint a drawing as drawn (``left out`` in inspect)."""
    from saypaint.compiler.frontends.svg.left_out import CAUSES
    lines = ["## SVG causes", "", "What `svg` counts, warns of and keeps in the job (`inspect`'s `left out`) when "
             "it cannot paint an element as drawn, and the change that paints it nearer.", "",
             "| cause | what happened | change |", "| --- | --- | --- |"]
    lines += [f"| `{cause}` | {_cell(words)} | {_cell(change)} |" for cause, (words, change) in CAUSES.items()]
    return lines + [""]


def main(argv: list[str] | None = None) -> None:
    target = Path(argv[0]) if argv else DEFAULT_PATH
    target.write_text(reference_markdown(), encoding="utf-8")


if __name__ == "__main__":  # pragma: no cover
    main(sys.argv[1:])
