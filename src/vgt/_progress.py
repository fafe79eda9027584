"""A progress bar (tqdm) shown only for work that takes more than a second, or a no-op."""

from __future__ import annotations


class _NoBar:
    """Stands in for a tqdm bar when progress is off or tqdm is not installed."""

    n = 0

    def set_description(self, _desc) -> None:
        pass

    def update(self, k=1) -> None:
        self.n += k

    def close(self) -> None:
        pass


def progress_bar(total: int, enabled: bool = True, desc: str | None = None, unit: str = "it"):
    """A tqdm bar on stderr that appears after 1 s (``delay``), or a no-op bar."""
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:  # the bar is optional
        return _NoBar()
    return tqdm(total=total, delay=1.0, leave=False, desc=desc, unit=unit)
