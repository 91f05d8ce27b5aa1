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


def png(fig, dpi, *, tight: bool = True) -> bytes:
    """The figure as PNG bytes at ``dpi`` (>= 100 for reports).

    ``tight=False`` keeps the figure's own layout (its grid's margins): no ``tight_layout`` pass,
    which measures every label once more before the drawing (about a third of a large figure's time).
    """
    if tight:
        fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
