"""What every report shares: number formatting, CSV tables and PNG figures (written atomically)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .files import atomic_path


def fmt(v, digits: int = 3, signed: bool = False) -> str:
    """A table cell: floats to ``digits`` places (with a sign if ``signed``), None as a dash."""
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:+.{digits}f}" if signed else f"{v:.{digits}f}"
    return str(v)


def write_csv(path: Path, rows: list[dict]) -> Path:
    columns: list[str] = []
    for r in rows:
        columns += [k for k in r if k not in columns and not k.startswith("_")]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (round(v, 5) if isinstance(v, float) else v) for k, v in r.items() if not k.startswith("_")})
    with atomic_path(path) as tmp:
        tmp.write_text(buf.getvalue(), encoding="utf-8")
    return path


def layer_labels(layers) -> list[str]:
    """Axis labels "1 layer", "2 layers", ... for layer counts."""
    return [f"{n} layer{'s' if int(n) > 1 else ''}" for n in layers]


def save_figure(fig, path: Path, title: str | None = None, rect: tuple[float, float, float, float] | None = None) -> Path:
    """Lay out, write atomically as PNG and close a matplotlib figure. ``rect``: the part of the
    figure the panels are laid out in (left, bottom, right, top in 0..1; e.g. room below them for
    a figure-wide legend)."""
    import matplotlib.pyplot as plt

    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout(**({"rect": rect} if rect else {}))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path
