"""Same inputs and seed → the same bytes on the CPU, however busy the machine is.

Some of torch's default CPU kernels (index_add's parallel accumulation, which the renderer and
its gradients use) round differently as their threads happen to be scheduled: three fits run side
by side on two cores gave three different sets of strokes (1e-8 apart), a fit alone always the same
one. Torch's deterministic kernels remove that; on the GPU they are left off (some CUDA kernels
have none, and bit-identical output is promised on the CPU only).

The switch is thrown on torch's own flag: ``torch.use_deterministic_algorithms`` also imports
``torch._inductor`` to set its compiler's flag, a slow import on the first pass of every command, for
a compiler saypaint never calls (its flag is kept in step once something else has imported it).
"""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def deterministic(device: str) -> Iterator[None]:
    """Torch's deterministic algorithms while the block runs on ``device`` 'cpu'; restored after.
    Where torch is not imported (a step that does not use it), there is nothing to switch."""
    import sys
    if device != "cpu" or "torch" not in sys.modules:
        yield
        return
    import torch
    before = torch.are_deterministic_algorithms_enabled()
    warn_only = torch.is_deterministic_algorithms_warn_only_enabled()
    _use_deterministic(True, False)
    try:
        yield
    finally:
        _use_deterministic(before, warn_only)


def _use_deterministic(mode: bool, warn_only: bool) -> None:
    """``torch.use_deterministic_algorithms`` without importing torch's compiler (see above)."""
    import sys

    import torch
    set_flag = getattr(torch._C, "_set_deterministic_algorithms", None)
    if set_flag is None:                                     # a torch without it: the public call
        torch.use_deterministic_algorithms(mode, warn_only=warn_only)
        return
    inductor = sys.modules.get("torch._inductor.config")
    if inductor is not None:
        inductor.deterministic = mode
    set_flag(mode, warn_only=warn_only)
