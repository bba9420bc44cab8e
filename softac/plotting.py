"""Plots used by the chapters: gridworld policies, and learning curves over seeds."""
from __future__ import annotations

import numpy as np

from softac.tabular import MOVES

ARROWS = {"up": (0, 1), "down": (0, -1), "left": (-1, 0), "right": (1, 0)}  # (dx, dy) in plot coordinates


def plot_grid(ax, mdp, values, pi=None, title: str = "", cmap: str = "viridis", fmt: str = "{:.2f}"):
    """Heatmap of per-state ``values`` on a GridMDP, with arrows whose length is pi(a|s)."""
    from matplotlib.patches import Rectangle

    grid = mdp.to_grid(values)
    image = ax.imshow(grid, cmap=cmap)
    rows, cols = mdp.shape
    for r in range(rows):
        for c in range(cols):
            ch = mdp.layout[r][c]
            if ch == "#":
                ax.add_patch(Rectangle((c - 0.5, r - 0.5), 1, 1, color="0.25"))
            elif ch != ".":
                ax.text(c, r, ch, ha="center", va="center", color="w", fontsize=12, weight="bold")
    if pi is not None:
        for s, (r, c) in enumerate(mdp.cells):
            if mdp.terminal[s]:
                continue
            for a, move in enumerate(MOVES):  # action a is the a-th move of the grid, whatever order ARROWS has
                dx, dy = ARROWS[move]
                length = 0.42 * pi[s, a]
                if length > 0.02:
                    ax.arrow(c, r, dx * length, -dy * length, head_width=0.08, color="w", length_includes_head=True)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title)
    return image


def plot_learning_curves(ax, steps, returns, label: str | None = None, color=None):
    """Mean over seeds with a band from the worst to the best seed.  returns: (n_seeds, n_points); nan marks a
    point a seed has not reached. The line is solid where every seed has a value and dashed (unlabelled, over the
    seeds that have one) where some have not: a seed still running must not bend the mean where it stops."""
    steps, returns = np.asarray(steps), np.asarray(returns, dtype=np.float64)
    mean = np.nanmean(returns, axis=0)
    every_seed = np.isfinite(returns).all(axis=0)
    (line,) = ax.plot(steps, np.where(every_seed, mean, np.nan), label=label, color=color)
    if not every_seed.all():  # dashed over the points some seed lacks, joined to the solid part's neighbours
        near_gap = ~every_seed | np.convolve(~every_seed, [1, 1, 1], mode="same").astype(bool)
        ax.plot(steps, np.where(near_gap, mean, np.nan), color=line.get_color(), ls="--", lw=line.get_linewidth() * 0.8)
    ax.fill_between(steps, np.nanmin(returns, axis=0), np.nanmax(returns, axis=0), color=line.get_color(), alpha=0.2, lw=0)
    return line


def legend_or_pending(ax, has_results: bool | None = None, fontsize: float = 7) -> None:
    """The axes' legend, or "no committed results yet" across it when it has nothing to show (a chapter plots
    whatever the run queue has committed so far). ``has_results`` defaults to whether anything on the axes is
    labelled; pass it where labelled reference lines (published curves) are drawn with or without results."""
    if has_results is None:
        has_results = bool(ax.get_legend_handles_labels()[0])
    if has_results:
        ax.legend(fontsize=fontsize)
    else:
        ax.text(0.5, 0.5, "no committed results yet", ha="center", transform=ax.transAxes)


def read_csv(path) -> dict[str, np.ndarray]:
    """A CSV of numbers as {column: array} (empty dict for a missing or empty file); an empty cell is nan (the run
    queue leaves one where a resumed run's older rows lack a column, e.g. alpha)."""
    import csv
    from pathlib import Path

    path = Path(path)
    if not path.exists():
        return {}
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows])
            for k in rows[0]} if rows else {}

