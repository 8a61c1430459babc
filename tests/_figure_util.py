"""Drawing a figure the way a report saves it, for tests that measure its layout."""

from __future__ import annotations

import warnings


def laid_out(fig):
    """Draw ``fig`` on an Agg canvas with warnings as errors ("constrained_layout not applied because
    axes sizes collapsed to zero" fails the test) and return the renderer to measure extents with."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        canvas.draw()
    return canvas.get_renderer()
