"""Same inputs and seed → the same bytes on the CPU, however busy the machine is.

Some of torch's default CPU kernels (index_add's parallel accumulation, which the renderer and
its gradients use) round differently as their threads happen to be scheduled: three fits run side
by side on two cores gave three different sets of strokes (1e-8 apart), a fit alone always the same
one. Torch's deterministic kernels remove that; on the GPU they are left off (some CUDA kernels
have none, and bit-identical output is promised on the CPU only).
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator


@contextmanager
def deterministic(device: str) -> Iterator[None]:
    """Torch's deterministic algorithms while the block runs on ``device`` 'cpu'; restored after."""
    if device != "cpu":
        yield
        return
    import torch
    before = torch.are_deterministic_algorithms_enabled()
    warn_only = torch.is_deterministic_algorithms_warn_only_enabled()
    torch.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(before, warn_only=warn_only)
