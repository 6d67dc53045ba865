"""Small matplotlib figures of the reproduction (Agg backend, PNG under ``figures/``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

__all__ = ["bars", "lines"]


def lines(
    path: Path,
    x: Sequence[float],
    series: Mapping[str, Sequence[float]],
    *,
    xlabel: str,
    ylabel: str,
    title: str,
) -> str:
    """Line plot of several series over x; returns the file name."""
    fig, ax = plt.subplots(figsize=(5.5, 3.4), dpi=110)
    for label, ys in series.items():
        ax.plot(list(x), [float("nan") if v is None else v for v in ys], marker="o", label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path.name


def bars(
    path: Path,
    labels: Sequence[str],
    series: Mapping[str, Sequence[float]],
    *,
    ylabel: str,
    title: str,
) -> str:
    """Grouped bar chart (one group per label); returns the file name."""
    fig, ax = plt.subplots(figsize=(max(5.5, 0.5 * len(labels) + 2), 3.4), dpi=110)
    n = max(1, len(series))
    w = 0.8 / n
    for j, (name, ys) in enumerate(series.items()):
        xs = [i + (j - (n - 1) / 2) * w for i in range(len(labels))]
        ax.bar(xs, [0.0 if v is None else v for v in ys], width=w, label=name)
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=7)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    return path.name
