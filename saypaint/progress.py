"""Progress bars on stderr (tqdm), silent unless asked for, so library calls stay quiet."""
from __future__ import annotations

from collections.abc import Iterable


def progress_bar(iterable: Iterable, total: int | None = None, desc: str = "", enabled: bool = False):
    if not enabled:
        return iterable
    from tqdm.auto import tqdm
    return tqdm(iterable, total=total, desc=desc, leave=False, dynamic_ncols=True)
