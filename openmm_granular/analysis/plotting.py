"""The matplotlib set-up every figure of the package shares: a headless backend, one save.

Reduced units throughout: σ, m, K, τ (axis labels say which).
"""

from __future__ import annotations

import numpy as np

__all__ = ["pyplot", "save", "data_points", "empty_axes"]


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed).

    Examples
    --------
    >>> from openmm_granular.analysis.plotting import pyplot
    >>> plt = pyplot()
    >>> plt.get_backend().lower()
    'agg'
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path):
    """Save at 120 dpi and close (tight layout unless the figure has a layout engine).

    Examples
    --------
    >>> from openmm_granular.analysis.plotting import pyplot, save
    >>> plt = pyplot()
    >>> fig, ax = plt.subplots(figsize=(2, 1))
    >>> _ = ax.plot([0, 1], [1, 0])
    >>> path = getfixture("tmp_path") / "line.png"
    >>> save(fig, path)
    >>> path.stat().st_size > 0, plt.fignum_exists(fig.number)  # written, and closed
    (True, False)
    """
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=120)
    pyplot().close(fig)


def data_points(ax):
    """How many finite data points an axes draws.

    Counted: the (x, y) points of its lines, the offsets of its scatter plots, the
    vertices of its other collections (error bars, fills, line collections), the finite
    pixels of its images and meshes, and its patches (bars, disks) with finite vertices.
    A point with a NaN or an infinite coordinate is not counted, nor one at x <= 0 or
    y <= 0 on a log axis (which draws nothing there).

    Parameters
    ----------
    ax : matplotlib.axes.Axes

    Returns
    -------
    int

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().subplots()
    >>> _ = ax.plot([1, 2, np.nan], [1, 2, 3])
    >>> _ = ax.scatter([0.5], [0.5])
    >>> data_points(ax)
    3
    >>> ax.set_xscale("log")
    >>> data_points(ax)  # x = 0.5 is still drawn on a log axis, but not x <= 0
    3
    >>> _ = ax.plot([0.0, -1.0], [1.0, 1.0])
    >>> data_points(ax)
    3
    """
    from matplotlib.collections import PathCollection, QuadMesh

    logs = np.array([ax.get_xscale() == "log", ax.get_yscale() == "log"])

    def finite(xy):
        xy = np.asarray(xy, float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            shown = np.isfinite(xy) & ((xy > 0) | ~logs)
        return int(shown.all(axis=1).sum())

    count = sum(finite(np.column_stack([np.asarray(line.get_xdata(), float),
                                        np.asarray(line.get_ydata(), float)]))
                for line in ax.lines)
    for c in ax.collections:
        if isinstance(c, QuadMesh):
            count += int(np.isfinite(np.ma.filled(np.ma.asarray(c.get_array(), float),
                                                  np.nan)).sum())
        elif isinstance(c, PathCollection):
            count += finite(c.get_offsets()) if len(c.get_paths()) else 0
        else:
            count += sum(finite(p.vertices) for p in c.get_paths())
    for image in ax.images:
        count += int(np.isfinite(np.ma.filled(np.ma.asarray(image.get_array(), float),
                                              np.nan)).sum())
    return count + sum(1 for p in ax.patches if finite(p.get_verts()) > 0)


def empty_axes(fig):
    """The visible axes of a figure that draw no finite data point (:func:`data_points`).

    An axes switched off (``ax.axis("off")``) that holds only text counts as drawn.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    list of matplotlib.axes.Axes
        Empty for a figure whose every panel shows data.

    Examples
    --------
    >>> from matplotlib.figure import Figure
    >>> fig = Figure()
    >>> left, right = fig.subplots(1, 2)
    >>> _ = left.plot([1, 2], [0.5, 0.25])
    >>> _ = right.loglog([1, 2], [0.0, 0.0])  # a log axis draws no zero
    >>> empty_axes(fig) == [right]
    True
    """
    return [ax for ax in fig.axes if ax.get_visible() and data_points(ax) == 0
            and (ax.axison or not ax.texts)]
