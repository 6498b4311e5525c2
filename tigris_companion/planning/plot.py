"""Pictures of a plan: the belief as a heat map, the area, the path with headings, footprints."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.geometry import arc_length_m
from tigris_companion.planning.problem import Problem


def pyplot():
    """matplotlib.pyplot with the file-only Agg backend."""
    import matplotlib

    matplotlib.use("Agg")  # files only; never a window
    import matplotlib.pyplot as plt

    return plt


def draw_belief(ax, belief: BeliefGrid, area_en_m: np.ndarray, title: str, vmax: float | None = None):
    g = belief.geometry
    extent = (g.south_west_en_m[0], g.south_west_en_m[0] + g.shape[1] * g.cell_size_m,
              g.south_west_en_m[1], g.south_west_en_m[1] + g.shape[0] * g.cell_size_m)
    img = ax.imshow(belief.as_image(), origin="lower", extent=extent, cmap="magma", vmin=0.0, vmax=vmax)
    ring = np.vstack([area_en_m, area_en_m[:1]])
    ax.plot(ring[:, 0], ring[:, 1], color="cyan", lw=1.2, label="search area")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(title)
    ax.set_aspect("equal")
    return img


def draw_path(ax, problem: Problem, poses: np.ndarray, label: str, colour: str = "lime", footprints: int = 6):
    ax.plot(poses[:, 0], poses[:, 1], color=colour, lw=1.5, label=label)
    s = arc_length_m(poses)
    every = max(1, len(poses) // 25)
    ax.quiver(poses[::every, 0], poses[::every, 1], np.cos(poses[::every, 3]), np.sin(poses[::every, 3]),
              color=colour, scale=40, width=0.003)
    ax.plot(*poses[0, :2], "o", color="white", ms=6, label="start")
    for target in np.linspace(0, s[-1], footprints + 2)[1:-1]:
        k = int(np.searchsorted(s, target))
        corners = problem.coverage.footprint_en_m(poses[k])
        ring = np.vstack([corners, corners[:1]])
        ax.plot(ring[:, 0], ring[:, 1], color="white", lw=0.8, alpha=0.8)


def plot_plan(path: Path, problem: Problem, poses: np.ndarray, title: str) -> None:
    """Save a PNG of the prior, the area, the path with headings and a few camera footprints."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 7.5), dpi=110)
    img = draw_belief(ax, problem.belief, problem.area_en_m, title)
    draw_path(ax, problem, poses, "planned path")
    fig.colorbar(img, ax=ax, label="P(target in cell)", shrink=0.8)
    ax.legend(loc="lower right", fontsize=8, framealpha=0.6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
