"""Where the time went: named stages, optionally shown as a tqdm progress bar."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager


class Stages:
    """Record seconds per stage; ``progress=True`` shows one bar step per stage on stderr."""

    def __init__(self, names: list[str], progress: bool = False, desc: str = ""):
        self.timings: dict[str, float] = {}
        self._bar = None
        if progress:  # tqdm is imported only when a bar is shown (start-up time)
            from tqdm import tqdm
            self._bar = tqdm(total=len(names), desc=desc, leave=False, unit="stage", delay=0.5)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self._bar is not None:
            self._bar.set_postfix_str(name, refresh=False)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
            if self._bar is not None:
                self._bar.update(1)

    def close(self) -> dict[str, float]:
        if self._bar is not None:
            self._bar.close()
        self.timings["total"] = sum(v for k, v in self.timings.items() if k != "total")
        return {k: round(v, 6) for k, v in self.timings.items()}
