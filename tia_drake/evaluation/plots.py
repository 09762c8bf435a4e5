"""Evaluation figures (PNG bytes): the tool's paths and success by condition.

Figures are matplotlib ``Figure`` objects drawn without pyplot, so no backend or global figure state is
involved and worker processes can draw at once.
"""

from __future__ import annotations

import io

from matplotlib.figure import Figure


def _png(figure: Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return buffer.getvalue()


def plot_paths(results: list[dict]) -> bytes:
    """The tool frame's XY path in the task frame per episode, one panel per condition (green: success)."""
    labels = list(dict.fromkeys(r["condition"] for r in results))
    figure = Figure(figsize=(4.2 * len(labels), 4.0))
    axes = figure.subplots(1, len(labels), squeeze=False)
    for ax, label in zip(axes[0], labels):
        for r in (r for r in results if r["condition"] == label):
            path = r.get("tool_path_task") or []
            if path:
                xs, ys = [p[1] * 100 for p in path], [p[2] * 100 for p in path]
                ax.plot(xs, ys, color="tab:green" if r.get("success") else "tab:red", lw=0.8, alpha=0.7)
                ax.plot(xs[0], ys[0], "k.", ms=3)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("task x (cm)")
        ax.set_ylabel("task y (cm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    return _png(figure)


def plot_success(rows: list[dict]) -> bytes:
    """Success rate by condition with its Wilson 95 % interval."""
    figure = Figure(figsize=(max(3.5, 1.2 * len(rows) + 1.5), 3.2))
    ax = figure.subplots()
    rates = [100 * r["success_rate"] for r in rows]
    low = [rate - 100 * r["ci95"][0] for rate, r in zip(rates, rows)]
    high = [100 * r["ci95"][1] - rate for rate, r in zip(rates, rows)]
    ax.bar(range(len(rows)), rates, yerr=[low, high], capsize=4, color="tab:blue", alpha=0.8)
    ax.set_xticks(range(len(rows)), [r["condition"] for r in rows], rotation=20, ha="right", fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    for i, r in enumerate(rows):
        ax.text(i, 2, f"{r['successes']}/{r['episodes']}", ha="center", fontsize=8, color="white")
    return _png(figure)
