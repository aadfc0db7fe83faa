"""The matplotlib set-up every figure of the package shares: a headless backend, one save.

Reduced units throughout: σ, m, K, τ (axis labels say which).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["pyplot", "save"]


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
    import os

    if fig.get_layout_engine() is None:
        fig.tight_layout()
    path = Path(path)  # written whole, then renamed: two processes never mix their bytes
    partial = path.with_name(f"{path.stem}.{os.getpid()}.partial{path.suffix}")
    try:
        fig.savefig(partial, dpi=120, format=path.suffix.lstrip(".") or None)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
        pyplot().close(fig)
