"""Paper-style figures as PNG: each metric against the number of humans with its shaded 90% interval."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display, and the same pixels on every machine

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from idipsc.eval.stats import Estimate
from idipsc.eval.trials import Evaluation
from idipsc.fileio import write_atomic
from idipsc.sim.scenarios import HUMAN_COUNTS

# (key in the summaries, axis label with its unit, file stem)
METRIC_AXES: tuple[tuple[str, str, str], ...] = (
    ("force", "mean social force (m/s²)", "force"),
    ("blame", "mean blame (dimensionless)", "blame"),
    ("time_to_goal", "time to goal (s)", "time"),
)
DPI = 130
# The tab10 colours in a fixed order per figure, so a policy keeps its colour across the three panels.
COLORS: tuple[tuple[float, float, float], ...] = tuple(plt.get_cmap("tab10")(i)[:3] for i in range(10))


def _save(fig: Figure, path: Path) -> None:
    # Rendered in memory, then written atomically: a PNG is never left half-written.
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    plt.close(fig)
    write_atomic(path, buf.getvalue())


def _panel(ax: Axes, ev: Evaluation, key: str, label: str) -> None:
    for i, e in enumerate(ev.entries):
        rows = ev.by_humans(e.name)
        pts: list[tuple[int, Estimate]] = [(h, r[key]) for h, r in rows.items() if r[key].n > 0]
        if not pts:
            continue
        xs = [h for h, _ in pts]
        color = COLORS[i % len(COLORS)]
        ax.plot(xs, [p.mean for _, p in pts], marker="o", color=color, label=e.name, linewidth=1.8)
        # All three metrics are non-negative: a t-interval from few trials is not drawn below zero.
        low = [max(0.0, p.low) for _, p in pts]
        ax.fill_between(xs, low, [p.high for _, p in pts], color=color, alpha=0.2, linewidth=0)
    ax.set_xticks(list(HUMAN_COUNTS))
    ax.set_xlabel("number of humans")
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)


def metric_figures(ev: Evaluation, out_dir: Path, prefix: str) -> list[Path]:
    """One PNG per metric and one with the three side by side (as the paper's figure); the paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for key, label, stem in METRIC_AXES:
        fig, ax = plt.subplots(figsize=(5.2, 3.8))
        _panel(ax, ev, key, label)
        ax.set_title(f"{label.split(' (')[0]} vs. humans (shaded: 90% CI)", fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = out_dir / f"{prefix}_{stem}.png"
        _save(fig, path)
        paths.append(path)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for ax, (key, label, _) in zip(axes, METRIC_AXES, strict=True):
        _panel(ax, ev, key, label)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="upper center",
        ncol=max(1, len(labels)),
        fontsize=9,
        title=f"{ev.plan.trials} {ev.plan.kind} trials per policy; shaded: 90% confidence interval",
        title_fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.86))
    path = out_dir / f"{prefix}_all.png"
    _save(fig, path)
    paths.append(path)
    return paths


def rate_figure(ev: Evaluation, out_dir: Path, stem: str, key: str = "success", title: str = "success rate") -> Path:
    """Bars of a rate per policy (percent) with Wilson 90% intervals as error bars."""
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [e.name for e in ev.entries]
    est = [ev.summary(n)[key] for n in names]
    fig, ax = plt.subplots(figsize=(1.4 * len(names) + 2.0, 3.8))
    means = [100 * e.mean for e in est]
    err = [[100 * (e.mean - e.low) for e in est], [100 * (e.high - e.mean) for e in est]]
    ax.bar(names, means, yerr=err, capsize=4, color=[COLORS[i % len(COLORS)] for i in range(len(names))])
    for i, (m, e) in enumerate(zip(means, est, strict=True)):
        ax.text(i + 0.08, 100 * e.high + 2, f"{m:.0f}%", ha="left", fontsize=9)
    ax.set_ylim(0, 110)
    ax.set_ylabel(f"{title} (%)")
    ax.set_xlabel("policy")
    ax.set_title(f"{title} over {ev.plan.trials} {ev.plan.kind} trials (bars: 90% CI)", fontsize=10)
    fig.tight_layout()
    path = out_dir / f"{stem}.png"
    _save(fig, path)
    return path


def grouped_bars(
    groups: Sequence[str],
    series: dict[str, Sequence[float]],
    out: Path,
    *,
    ylabel: str,
    title: str,
    xlabel: str = "demonstration set",
) -> Path:
    """Grouped bars (e.g. satisfaction of each policy on each demonstration set), values in percent."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 3.8))
    width = 0.8 / max(1, len(series))
    for i, (name, values) in enumerate(series.items()):
        xs = [g + (i - (len(series) - 1) / 2) * width for g in range(len(groups))]
        ax.bar(xs, values, width, label=name, color=COLORS[i % len(COLORS)])
        for x, v in zip(xs, values, strict=True):
            ax.text(x, v + 1.5, f"{v:.0f}", ha="center", fontsize=8)
    ax.set_xticks(range(len(groups)), groups)
    ax.set_ylim(0, 110)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, out)
    return out
