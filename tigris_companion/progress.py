"""A progress bar for long work, on stderr, only when a person is watching (a terminal)."""

from __future__ import annotations

import sys

from tqdm import tqdm


class Progress:
    """`with Progress("planning", total=5.0, unit="s") as bar: bar.fraction(0.4)`."""

    def __init__(self, description: str, total: float, unit: str):
        self._bar = tqdm(total=total, desc=description, unit=unit, disable=not sys.stderr.isatty(), leave=False,
                         bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} {unit} [{elapsed}<{remaining}]")
        self._total = total

    def fraction(self, done: float) -> None:
        """Move the bar to `done` (0..1) of the total."""
        target = min(max(done, 0.0), 1.0) * self._total
        if target > self._bar.n:
            self._bar.update(target - self._bar.n)

    def describe(self, text: str, refresh: bool = False) -> None:
        """Replace the bar's description (a status line); shown at the next move, or now with `refresh`."""
        self._bar.set_description_str(text, refresh=refresh)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self._bar.close()


def trial_bar(total: int, done: int, description: str, show: bool | None = None, postfix: str | None = None) -> tqdm:
    """A bar over `total` trials, `done` of them already done, with the rate and the ETA.

    `show` None: on a terminal it redraws twice a second; elsewhere (a log under nohup) it writes
    a line every 30 s. False: no bar.
    """
    tty = sys.stderr.isatty() if show is None else show
    return tqdm(total=total, initial=done, desc=description, unit="trial", disable=show is False,
                mininterval=0.5 if tty else 30.0, file=sys.stderr, dynamic_ncols=True, postfix=postfix)
