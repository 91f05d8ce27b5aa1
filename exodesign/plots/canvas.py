"""The figure canvas every plotting module draws on: no pyplot state, no backend switch (safe in notebooks)."""

from __future__ import annotations

import io

__all__ = ["figure", "png"]


def figure(figsize):
    """A matplotlib ``Figure`` on its own Agg canvas; ``figsize`` in inches."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def png(fig, dpi) -> bytes:
    """The figure as PNG bytes at ``dpi`` (>= 100 for reports)."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
