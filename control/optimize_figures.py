"""Figures of a gait optimisation: convergence and the Pareto front.

Needs matplotlib (``pip install 'snake-pin[plot]'``); PNGs written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from snake_pin.io import atomic_output

from .figures import _pyplot
from .optimize_space import FAILED, INFEASIBLE, MEASURES

__all__ = ["plot_convergence", "plot_pareto"]


def _save(plt, fig, path: str | os.PathLike, dpi: int) -> Path:
    path = Path(path)
    fig.tight_layout()
    with atomic_output(path) as tmp:  # a reader never sees half a PNG
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return path


def plot_convergence(result, path: str | os.PathLike, dpi: int = 100) -> Path:
    """Each evaluation's objective and the best so far, against the evaluation count.

    The objective is the measured one (speed [m/s] or cost of transport [-]) of the
    feasible gaits; infeasible and failed runs are drawn as crosses at the bottom/top.
    One panel per stage of a "pareto" search.
    """
    plt = _pyplot()
    table = result.table
    stages = sorted(table["stage"].unique())
    fig, axes = plt.subplots(len(stages), 1, figsize=(6, 2.6 * len(stages)), squeeze=False)
    start = 0
    for ax, stage in zip(axes[:, 0], stages, strict=True):
        rows = table[table["stage"] == stage]
        n = start + np.arange(1, len(rows) + 1)
        start += len(rows)
        target = rows["target_speed_m_per_s"].iloc[0]
        speed_stage = bool(pd.isna(target))
        column = MEASURES["speed"] if speed_stage else MEASURES["cot"]
        value = rows[column].astype(float).to_numpy()
        score = rows["objective"].astype(float).to_numpy()
        ok = score < INFEASIBLE
        shown = np.where(ok, value, np.nan)
        best = (np.fmax if speed_stage else np.fmin).accumulate(shown)
        ax.plot(n[ok], value[ok], ".", color="0.6", label="evaluations")
        ax.plot(n, best, "-", color="C0", label="best so far")
        bad = ~ok & (score < FAILED)
        if bad.any():
            ax.plot(n[bad], np.full(bad.sum(), np.nanmin(shown) if ok.any() else 0.0), "x",
                    color="C3", label="infeasible")  # fmt: skip
        name = "forward speed [m/s]" if speed_stage else "cost of transport [-]"
        title = "fastest gait" if speed_stage else f"cheapest gait at {float(target):.3g} m/s"
        ax.set(xlabel="evaluation", ylabel=name, title=title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    return _save(plt, fig, path, dpi)


def plot_pareto(result, path: str | os.PathLike, dpi: int = 100) -> Path:
    """Cost of transport against forward speed: every evaluated gait, and the front."""
    plt = _pyplot()
    table = result.table
    ok = (table[MEASURES["status"]] == "ok") & table["limits_met"].astype(bool)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(table.loc[ok, MEASURES["speed"]], table.loc[ok, MEASURES["cot"]], ".",
            color="0.7", label="evaluated gaits")  # fmt: skip
    front = result.front
    if front is not None and len(front):
        ax.plot(front[MEASURES["speed"]], front[MEASURES["cot"]], "o-", color="C0",
                label="Pareto front")  # fmt: skip
    ax.set(xlabel="forward speed [m/s]", ylabel="cost of transport [-]", yscale="log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(plt, fig, path, dpi)
