"""Wall-time accounting shared by the pipeline and the app."""

from __future__ import annotations

import time


class Timer:
    """`with Timer(timings, "decode"):` adds the block's wall seconds to timings["decode"]."""

    def __init__(self, timings: dict, name: str, digits: int = 4):
        self.timings, self.name, self.digits = timings, name, digits

    def __enter__(self):
        self.start = time.perf_counter()

    def __exit__(self, *exc):
        total = self.timings.get(self.name, 0.0) + time.perf_counter() - self.start
        self.timings[self.name] = round(total, self.digits)
