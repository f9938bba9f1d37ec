"""Learning curves from a run directory's CSV scalars (``runs/<name>/csv/<name>/scalars``),
shared by the planner's and the parser's reports."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path


def read_scalars(run: str | Path, name: str) -> list[tuple[int, float]]:
    """``(frames, value)`` of one logged scalar of a planner run (``runs/<name>``), the last
    value per step (a resumed run may log an iteration twice)."""
    run = Path(run)
    path = run / "csv" / run.name / "scalars" / f"{name}.csv"
    if not path.is_file():
        return []
    values: dict[int, float] = {}
    for line in path.read_text().split():
        step, value = line.split(",")
        values[int(float(step))] = float(value)
    return sorted(values.items())


def pyplot():
    """``matplotlib.pyplot`` on the file-only Agg backend (imported when first plotted)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_scalars(run: Path, out: Path, left: Sequence[str], right: Sequence[str] = (), *,
                 left_label: str = "validation accuracy", right_label: str = "training loss",
                 left_suffix: str = " (greedy)", title: str | None = None) -> Path | None:
    """The CSV scalars ``left`` (solid, on [0, 1]) and ``right`` (dashed, on a twin axis) of a
    run directory against epochs (their logged step); ``None`` when none of them was logged."""
    curves = {k: read_scalars(run, k) for k in (*left, *right)}
    curves = {k: v for k, v in curves.items() if v}
    if not curves:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for k in left:
        if k in curves:
            ax.plot(*zip(*curves[k], strict=True), "-o", markersize=3, label=f"{k}{left_suffix}")
    ax.set_xlabel("epoch")
    ax.set_ylabel(left_label)
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    seconds = [k for k in right if k in curves]
    if seconds:
        ax2 = ax.twinx()
        for i, k in enumerate(seconds, len(left)):  # colours after the left axis's
            ax2.plot(*zip(*curves[k], strict=True), "--", alpha=0.7, color=f"C{i % 10}",
                     label=k)
        ax2.set_ylabel(right_label)
        ax2.legend(loc="center right", fontsize=8)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title or Path(run).name)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
