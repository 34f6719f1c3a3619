"""The command line: click commands over the library. The library never imports this package.

``main`` is the ``saypaint`` command (``commands``); ``clip`` adds the CLIP training commands to it.
"""
from saypaint.cli import clip as _clip  # noqa: F401  (registers make-captions, finetune-clip, eval-clip)
from saypaint.cli.commands import main

__all__ = ["main"]
