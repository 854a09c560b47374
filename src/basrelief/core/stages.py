"""Timing and progress for a run of stages: the small recorder the pipeline keeps its stage times and pictures in."""

from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Callable, Iterator

Progress = Callable[[str, int, int], None]  # (stage name, stages done, stages in all)


class StageRecorder:
    """Times named stages, keeps their pictures, and tells a progress callback as each one starts."""

    def __init__(self, names: list[str], progress: Progress | None = None):
        self.names = list(names)
        self.timings: dict[str, float] = {}
        self.images: dict[str, object] = {}
        self._progress = progress

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        if self._progress is not None:
            self._progress(name, len(self.timings), len(self.names))
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0

    def keep(self, name: str, image) -> None:
        """Keep a stage's picture for the sheet and the web page."""
        self.images[name] = image

    def done(self) -> None:
        if self._progress is not None:
            self._progress("done", len(self.names), len(self.names))
