"""The analysis's figures, made one way: matplotlib's object API on an Agg canvas.

No pyplot: no global figure state to close, no backend to switch, nothing shared
between threads. Every module that draws takes its figure from :func:`figure` and writes
it with :func:`save` (a file) or :func:`png` (bytes, for the HTML reports).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 110  # dots per inch of a saved figure unless the caller says otherwise


def figure(**kwargs: Any) -> Figure:
    """A new figure (``matplotlib.figure.Figure`` keyword arguments) on its own canvas."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Path, dpi: int = DPI) -> Path:
    """Write ``fig`` as an image file at ``path`` (format from its suffix); return the path."""
    fig.savefig(path, dpi=dpi)
    return path


def png(fig: Figure, dpi: int = DPI) -> bytes:
    """``fig`` as PNG bytes."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()
