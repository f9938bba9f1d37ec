"""Console progress that stays true under a time budget and readable in a log file.

- :func:`bar`: a tqdm bar on a terminal; elsewhere (a pipe, a log file, CI) a plain line every
  ``every`` seconds, so a long phase is never silent.
- :func:`epochs_left`: how many epochs a ``run.max_minutes`` budget still allows, for the
  epoch bar's total (and so its ETA).
- :func:`plain_library_logs`: TorchRL's coloured log lines without their ANSI codes when the
  output is not a terminal.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Iterable, Iterator
from typing import TypeVar

from tqdm.auto import tqdm

T = TypeVar("T")
HEARTBEAT_S = 30.0  # seconds between plain progress lines off a terminal


def on_terminal() -> bool:
    return sys.stdout.isatty()


def bar(items: Iterable[T], desc: str, total: int | None = None, unit: str = "it",
        every: float = HEARTBEAT_S) -> Iterator[T]:
    """``items`` with a transient tqdm bar on a terminal, else a ``desc: i/total`` line every
    ``every`` seconds."""
    if on_terminal():
        yield from tqdm(items, desc=desc, total=total, unit=unit, leave=False)
        return
    start = last = time.monotonic()
    for i, item in enumerate(items, 1):
        yield item
        now = time.monotonic()
        if now - last >= every:
            last = now
            of = f"/{total}" if total is not None else ""
            print(f"{desc}: {i}{of} {unit} in {now - start:.0f} s", flush=True)


def epochs_left(done: int, epochs: int, elapsed_s: float, budget_s: float) -> int:
    """The epochs a run ends with: ``epochs``, or fewer when the time budget (which stops the
    run after the epoch that crosses it) runs out first at the mean epoch time so far."""
    if done == 0 or elapsed_s <= 0:
        return epochs
    per_epoch = elapsed_s / done
    return min(epochs, done + max(1, math.ceil((budget_s - elapsed_s) / per_epoch)))


def plain_library_logs() -> None:
    """Drop the colour codes of TorchRL's log handler when the output is not a terminal."""
    if on_terminal():
        return
    for handler in logging.getLogger("torchrl").handlers:
        handler.setFormatter(logging.Formatter("%(asctime)s [torchrl][%(levelname)s] "
                                               "%(message)s"))
