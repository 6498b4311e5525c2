"""The belief grid: P(target in cell) over the search area's bounding box (pure numpy).

Rows grow northwards and columns eastwards; cell [i, j] spans
east in [sw_e + j*s, sw_e + (j+1)*s), north in [sw_n + i*s, sw_n + (i+1)*s).
Cells whose centre lies outside the search polygon are excluded (mask False) and never
updated. Probabilities are stored flat (row-major) so that planners can index cells by one int.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tigris_companion import geometry
from tigris_companion.belief.sensor import clip_prob, entropy_bits
from tigris_companion.config import Mission


@dataclass(frozen=True)
class GridGeometry:
    """Where the cells are: south-west corner [m], cell side [m], shape (rows, cols)."""

    south_west_en_m: tuple[float, float]
    cell_size_m: float
    shape: tuple[int, int]

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    def centres_en_m(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat arrays (east_m, north_m) of every cell centre, row-major."""
        rows, cols = self.shape
        east = self.south_west_en_m[0] + (np.arange(cols) + 0.5) * self.cell_size_m
        north = self.south_west_en_m[1] + (np.arange(rows) + 0.5) * self.cell_size_m
        ee, nn = np.meshgrid(east, north)
        return ee.ravel(), nn.ravel()

    def cell_index(self, east_m, north_m) -> np.ndarray:
        """Flat index of the cell holding each point, -1 outside the grid."""
        j = np.floor((np.asarray(east_m) - self.south_west_en_m[0]) / self.cell_size_m).astype(np.int64)
        i = np.floor((np.asarray(north_m) - self.south_west_en_m[1]) / self.cell_size_m).astype(np.int64)
        ok = (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])
        return np.where(ok, i * self.shape[1] + j, -1)

    def to_json(self) -> dict:
        return {
            "south_west_en_m": list(self.south_west_en_m),
            "cell_size_m": self.cell_size_m,
            "shape": list(self.shape),
            "axis_order": ["north", "east"],
        }


@dataclass
class BeliefGrid:
    """Per-cell target probability with the mask of cells inside the search area."""

    geometry: GridGeometry
    inside: np.ndarray  # bool, flat
    prob: np.ndarray  # float64, flat; cells outside hold 0 and are never read
    centres_east_m: np.ndarray = field(repr=False)
    centres_north_m: np.ndarray = field(repr=False)
    _log_odds: np.ndarray | None = field(default=None, repr=False, compare=False)  # the folded state (`fold`)

    @classmethod
    def from_mission(cls, mission: Mission) -> "BeliefGrid":
        """The prior (`prior_map`), scaled to sum to `prior.expected_targets` over the area when it is given."""
        geom, prob, inside = prior_map(mission)
        wanted = mission.prior.expected_targets
        if wanted is not None:
            prob = prob * (wanted / prob.sum())  # the mission check keeps the sum positive and every cell below 1
        prob = np.where(inside, clip_prob(prob), 0.0)
        east, north = geom.centres_en_m()
        return cls(geom, inside, prob, east, north)

    def copy(self) -> "BeliefGrid":
        return BeliefGrid(self.geometry, self.inside, self.prob.copy(), self.centres_east_m, self.centres_north_m,
                          None if self._log_odds is None else self._log_odds.copy())

    @property
    def log_odds(self) -> np.ndarray:
        """Each cell's log-odds as folded, unbounded (from `prob` until the first `fold`)."""
        if self._log_odds is None:
            p = clip_prob(self.prob)
            self._log_odds = np.log(p) - np.log1p(-p)
        return self._log_odds

    def set_log_odds(self, log_odds: np.ndarray | None) -> None:
        """Restore the folded state (None: start it again from `prob`, e.g. after `prob` was set whole)."""
        self._log_odds = None if log_odds is None else np.array(log_odds, dtype=float)

    def fold(self, cells: np.ndarray, log_likelihood_ratio: np.ndarray) -> None:
        """Bayes updates of `cells`: their log-odds plus each one's log P(z | target) / P(z | none).

        The log-odds are kept unbounded, so updates commute: the frames of one camera, or of a team
        of aircraft, give the same belief (to rounding) in whatever order they arrive. `prob` is
        their logistic, kept in [PROB_FLOOR, 1 - PROB_FLOOR] so that entropies stay finite.
        """
        odds = self.log_odds[cells] + log_likelihood_ratio
        self._log_odds[cells] = odds
        self.prob[cells] = clip_prob(np.exp(-np.logaddexp(0.0, -odds)))

    def entropy_bits(self) -> float:
        """Total Shannon entropy of the cells inside the area [bit]."""
        return float(entropy_bits(self.prob[self.inside]).sum())

    def as_image(self) -> np.ndarray:
        """(rows, cols) array of probabilities, NaN outside the area (row 0 = south)."""
        img = np.where(self.inside, self.prob, np.nan)
        return img.reshape(self.geometry.shape)

    def save_npy(self, path) -> None:
        np.save(path, self.as_image())


def grid_geometry(mission: Mission) -> GridGeometry:
    """The cells over the bounding box of the mission's search area."""
    area = mission.area_en_m
    s = mission.grid.cell_size_m
    lo = area.min(axis=0)
    hi = area.max(axis=0)
    shape = (int(np.ceil((hi[1] - lo[1]) / s)), int(np.ceil((hi[0] - lo[0]) / s)))
    return GridGeometry((float(lo[0]), float(lo[1])), s, shape)


def prior_map(mission: Mission) -> tuple[GridGeometry, np.ndarray, np.ndarray]:
    """The mission's grid, its prior map (flat, 0 outside the area, unscaled) and which cells are inside.

    Each cell takes the highest of the background, each Gaussian and each polygon that covers it.
    """
    area = mission.area_en_m
    geom = grid_geometry(mission)
    east, north = geom.centres_en_m()
    inside = geometry.contains(area, east, north)
    prob = np.full(geom.size, mission.prior.background_probability)
    for g in mission.prior.gaussians:
        d2 = (east - g.center_en_m[0]) ** 2 + (north - g.center_en_m[1]) ** 2
        prob = np.maximum(prob, g.peak * np.exp(-0.5 * d2 / g.sigma_m**2))
    for p in mission.prior.polygons:
        poly = np.asarray(p.polygon_en_m, dtype=float)
        prob = np.where(geometry.contains(poly, east, north), np.maximum(prob, p.probability), prob)
    return geom, np.where(inside, prob, 0.0), inside
