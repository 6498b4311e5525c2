"""Which frames an aircraft holds: per origin aircraft, the set of that aircraft's frame seqs (pure).

A frame is named by (origin, seq): the aircraft whose camera took it and its own count of the
frames it folded. Every aircraft folds a frame into its belief only the first time the ledger
sees its name, so each frame counts exactly once wherever it came from and however often it
arrives. The digest (`held_ranges`) is what an aircraft tells its peers it holds; `missing`
answers one: the names this ledger holds that the digest lacks (the catch-up).
"""

from __future__ import annotations

MAX_RANGES_PER_ORIGIN = 64  # a digest's runs per origin; beyond, the oldest gaps are left for a later digest


class Ledger:
    def __init__(self):
        self._held: dict[str, set[int]] = {}

    def holds(self, origin: str, seq: int) -> bool:
        return seq in self._held.get(origin, ())

    def add(self, origin: str, seq: int) -> bool:
        """Record (origin, seq); True if it was new (the frame is to be folded)."""
        held = self._held.setdefault(origin, set())
        if seq in held:
            return False
        held.add(seq)
        return True

    def count(self, origin: str | None = None) -> int:
        if origin is not None:
            return len(self._held.get(origin, ()))
        return sum(len(s) for s in self._held.values())

    def next_seq(self, origin: str) -> int:
        """One past the highest seq held from `origin` (an aircraft numbers its own frames on from here)."""
        held = self._held.get(origin)
        return max(held) + 1 if held else 0

    def held_ranges(self) -> dict[str, list[list[int]]]:
        """Per origin, the held seqs as inclusive [first, last] runs, the newest MAX_RANGES_PER_ORIGIN."""
        return {origin: _runs(held)[-MAX_RANGES_PER_ORIGIN:] for origin, held in self._held.items()}

    def missing(self, digest: dict[str, list[list[int]]]) -> list[tuple[str, int]]:
        """The (origin, seq) this ledger holds and `digest` does not, oldest first per origin.

        Seqs below a digest's first run count as missing only if the digest's runs were not cut
        (MAX_RANGES_PER_ORIGIN): a full digest says nothing of what lies before it.
        """
        out = []
        for origin, held in self._held.items():
            runs = digest.get(origin, [])
            floor = runs[0][0] if len(runs) >= MAX_RANGES_PER_ORIGIN else 0
            for s in sorted(held):
                if s >= floor and not any(a <= s <= b for a, b in runs):
                    out.append((origin, s))
        return out

    def to_json(self) -> dict[str, list[list[int]]]:
        """Every run (not cut): what a belief snapshot records it holds."""
        return {origin: _runs(held) for origin, held in self._held.items()}

    @classmethod
    def from_json(cls, doc: dict[str, list[list[int]]]) -> "Ledger":
        ledger = cls()
        for origin, runs in doc.items():
            ledger._held[str(origin)] = {s for a, b in runs for s in range(int(a), int(b) + 1)}
        return ledger


def _runs(held: set[int]) -> list[list[int]]:
    """The seqs as inclusive [first, last] runs, in order."""
    runs: list[list[int]] = []
    for s in sorted(held):
        if runs and s == runs[-1][1] + 1:
            runs[-1][1] = s
        else:
            runs.append([s, s])
    return runs
