"""Progress bars on stderr (tqdm), silent unless asked for, so library calls stay quiet."""
from __future__ import annotations

from collections.abc import Iterable


def progress_bar(iterable: Iterable, total: int | None = None, desc: str = "", enabled: bool = False):
    if not enabled:
        return iterable
    from tqdm.auto import tqdm
    return tqdm(iterable, total=total, desc=desc, leave=False, dynamic_ncols=True)


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_counter(total: int, desc: str = "", enabled: bool = False):
    """A bar counted up by hand (``update``, ``close``), for work that finishes out of order."""
    if not enabled:
        return _Silent()
    from tqdm.auto import tqdm
    return tqdm(total=total, desc=desc, leave=False, dynamic_ncols=True)
