"""Pictures of the grains themselves: each disk drawn to scale, coloured by its speed.

The frames come from a run's mdtraj trajectory (``run_impulse(..., trajectory=PATH)``,
synchronous velocities): :func:`snapshots` draws chosen moments side by side with one
colour bar (|v|/U_p on a log scale, so that the solitary wave, the smaller waves it
breaks into and the noisy state behind it show on one scale), and :func:`animate`
writes every frame to a GIF (matplotlib's Pillow writer) or, where ffmpeg is installed,
an MP4.  ``openmm-granular render RUN`` makes both from a run file.

Reduced units: positions in σ, velocities in σ/τ, times in τ.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .plotting import pyplot, save

__all__ = ["load_frames", "moments", "snapshots", "animate"]


def load_frames(path):
    """A run file and its trajectory: (run, times τ, positions σ (f, n, 2), speeds σ/τ (f, n)).

    Parameters
    ----------
    path : str or Path
        A run file made with a trajectory (``run_impulse(..., trajectory=PATH)``); a
        relative trajectory path is looked up beside it too.

    Examples
    --------
    >>> import openmm_granular as g
    >>> tmp = getfixture("tmp_path")
    >>> run = g.run_impulse(g.hexagonal(30, 4), 0.01, steps=400, interval=20,
    ...                     platform="Reference", output=tmp / "run.h5",
    ...                     trajectory=tmp / "t.h5", trajectory_interval=200)
    >>> from openmm_granular.analysis.render import load_frames
    >>> run, times, positions, speeds = load_frames(tmp / "run.h5")
    >>> positions.shape, speeds.shape  # a frame every 200 of the 400 steps, 120 grains
    ((2, 120, 2), (2, 120))
    >>> round(float(times[1] / times[0]), 4), run["packing"].radii.size
    (2.0, 120)
    """
    from mdtraj.formats import HDF5TrajectoryFile

    from ..engine.runfile.reader import load_run

    run = load_run(path)
    name = run["parameters"].get("trajectory")
    if not name:
        raise ValueError(f"{path} has no trajectory: run it with run_impulse(..., "
                         f"trajectory=PATH) (openmm-granular impulse --trajectory PATH)")
    trajectory = Path(name)
    if not trajectory.exists():
        trajectory = Path(path).parent / trajectory.name
    with HDF5TrajectoryFile(str(trajectory), "r") as f:
        frames = f.read()
    speed = np.linalg.norm(np.asarray(frames.velocities, float)[:, :, :2], axis=2)
    return (run, np.asarray(frames.time, float),
            np.asarray(frames.coordinates, float)[:, :, :2], speed)


def moments(times, fractions=(0.15, 0.5, 1.0)):
    """Frame indices nearest to the given fractions of the recorded time span.

    Examples
    --------
    >>> from openmm_granular.analysis.render import moments
    >>> moments([0.0, 1.0, 2.0, 3.0, 4.0])
    [1, 2, 4]
    >>> moments([0.0, 1.0, 2.0, 3.0, 4.0], fractions=(0.0, 0.75))
    [0, 3]
    """
    t = np.asarray(times, float)
    if t.size == 0:
        raise ValueError("the trajectory has no frames")
    targets = t[0] + np.asarray(fractions, float) * (t[-1] - t[0])
    return [int(np.argmin(np.abs(t - x))) for x in targets]


def _disks(ax, positions, radii, values, norm, cmap="inferno"):
    from matplotlib.collections import EllipseCollection

    d = 2.0 * np.asarray(radii, float)
    disks = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=positions,
                              offset_transform=ax.transData, cmap=cmap, norm=norm,
                              edgecolors="none")
    disks.set_array(np.asarray(values, float))
    ax.add_collection(disks)
    lo, hi = positions.min(axis=0) - 1.0, positions.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    return disks


def _norm(speed, scale, floor):
    from matplotlib.colors import LogNorm

    top = max(float(np.nanmax(speed)) / scale, 10 * floor)
    return LogNorm(vmin=floor, vmax=top, clip=True)


def snapshots(run, path, *, fractions=(0.15, 0.5, 1.0), floor=1e-3, title=None):
    """Three (or more) moments of a run as disks coloured by |v|/U_p; saved to ``path``.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    run : str or Path
        A run file with a trajectory (:func:`load_frames`).
    path : str or Path
        The PNG.
    fractions : sequence of float
        Moments, as fractions of the recorded time span (dimensionless; default: the
        solitary wave, its decay into smaller waves, the noisy state).
    floor : float
        Lowest |v|/U_p of the colour scale, dimensionless (slower grains get its colour).
    title : str, optional

    Returns
    -------
    list of float
        The times drawn, τ.

    Examples
    --------
    >>> import openmm_granular as g
    >>> tmp = getfixture("tmp_path")
    >>> run = g.run_impulse(g.hexagonal(30, 4), 0.01, steps=400, interval=20,
    ...                     platform="Reference", output=tmp / "run.h5",
    ...                     trajectory=tmp / "t.h5", trajectory_interval=200)
    >>> from openmm_granular.analysis.render import snapshots
    >>> drawn = snapshots(tmp / "run.h5", tmp / "snapshots.png", fractions=(0.0, 1.0))
    >>> len(drawn), (tmp / "snapshots.png").stat().st_size > 0
    (2, True)
    """
    run, times, positions, speed = load_frames(run)
    scale = float(run["parameters"]["impact_speed"])
    radii = run["packing"].radii
    frames = moments(times, fractions)
    norm = _norm(speed[frames], scale, floor)
    plt = pyplot()
    width = float(np.ptp(positions[0, :, 0])) + 2
    height = float(np.ptp(positions[0, :, 1])) + 2
    fig, axes = plt.subplots(len(frames), 1, figsize=(10, 0.8 + len(frames) * max(
        1.2, 9.0 * height / width)), squeeze=False, layout="constrained")
    for ax, f in zip(axes[:, 0], frames):
        disks = _disks(ax, positions[f], radii, speed[f] / scale, norm)
        ax.set_title(f"t = {times[f]:.4g} τ", fontsize=9)
        ax.set_ylabel("y (σ)")
    axes[-1, 0].set_xlabel("x (σ)")
    fig.colorbar(disks, ax=axes[:, 0].tolist(), label=r"$|v|/U_p$", shrink=0.9)
    if title:
        fig.suptitle(title, fontsize=10)
    save(fig, path)
    return [float(times[f]) for f in frames]


def animate(run, path, *, fps=15, floor=1e-3):
    """Every trajectory frame of a run file as an animation: ``.gif`` (Pillow) or ``.mp4``
    (ffmpeg).

    Returns
    -------
    Path

    Examples
    --------
    >>> import openmm_granular as g
    >>> tmp = getfixture("tmp_path")
    >>> run = g.run_impulse(g.hexagonal(30, 4), 0.01, steps=400, interval=20,
    ...                     platform="Reference", output=tmp / "run.h5",
    ...                     trajectory=tmp / "t.h5", trajectory_interval=200)
    >>> from openmm_granular.analysis.render import animate
    >>> movie = animate(tmp / "run.h5", tmp / "run.gif", fps=5)
    >>> movie.name, movie.stat().st_size > 0
    ('run.gif', True)
    """
    from matplotlib import animation

    path = Path(path)
    if path.suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation {path}: the name must end in .gif or .mp4")
    if path.suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError("an .mp4 needs ffmpeg, which is not installed; ask for a .gif")
    run, times, positions, speed = load_frames(run)
    scale = float(run["parameters"]["impact_speed"])
    norm = _norm(speed, scale, floor)
    plt = pyplot()
    width = float(np.ptp(positions[0, :, 0])) + 2
    height = float(np.ptp(positions[0, :, 1])) + 2
    fig, ax = plt.subplots(figsize=(10, 1.2 + 9.0 * height / width), layout="constrained")
    disks = _disks(ax, positions[0], run["packing"].radii, speed[0] / scale, norm)
    fig.colorbar(disks, ax=ax, label=r"$|v|/U_p$")
    label = ax.set_title("")

    def draw(f):
        disks.set_offsets(positions[f])
        disks.set_array(speed[f] / scale)
        label.set_text(f"t = {times[f]:.4g} τ")
        return disks, label

    movie = animation.FuncAnimation(fig, draw, frames=len(times), blit=False)
    writer = (animation.PillowWriter(fps=fps) if path.suffix == ".gif"
              else animation.FFMpegWriter(fps=fps))
    path.parent.mkdir(parents=True, exist_ok=True)
    movie.save(str(path), writer=writer)
    plt.close(fig)
    return path
