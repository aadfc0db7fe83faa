"""Contact search between disks: who touches whom, and by how much.

One neighbour search (scipy's ``cKDTree``) serves every place in the package that needs
pairs from positions: input validation, the largest overlap of a run, and (later) pair
forces for the stress tensor.  Periodic axes use the minimum image; open axes never wrap.

Reduced units throughout: lengths in mean diameters σ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["Contacts", "find_contacts", "minimum_image"]


@dataclass(frozen=True)
class Contacts:
    """Pairs of disks closer than the sum of their radii (plus an optional margin).

    Attributes
    ----------
    i, j : ndarray of int, shape (n_pairs,)
        Particle indices, ``i < j``.
    distance : ndarray, shape (n_pairs,)
        Centre-to-centre distance r_ij, in σ.
    sigma : ndarray, shape (n_pairs,)
        Contact distance σ_ij = R_i + R_j, in σ.
    separation : ndarray, shape (n_pairs, 2)
        Minimum-image vector r_j - r_i, in σ.
    """

    i: np.ndarray
    j: np.ndarray
    distance: np.ndarray
    sigma: np.ndarray
    separation: np.ndarray

    @property
    def overlap(self) -> np.ndarray:
        """Overlap δ_ij = σ_ij - r_ij (positive when compressed), in σ."""
        return self.sigma - self.distance

    @property
    def relative_overlap(self) -> np.ndarray:
        """Dimensionless strain δ_ij / σ_ij, the argument of the Hertz law."""
        return self.overlap / self.sigma

    def max_relative_overlap(self) -> float:
        """Largest δ_ij/σ_ij over the pairs in contact (0.0 if none overlap)."""
        if self.distance.size == 0:
            return 0.0
        return float(max(0.0, self.relative_overlap.max()))


def minimum_image(delta, box, periodic):
    """Apply the minimum-image convention along the periodic axes.

    Parameters
    ----------
    delta : ndarray, shape (..., 2)
        Separation vectors, in σ.
    box : array_like, shape (2,)
        Box lengths, in σ.
    periodic : array_like of bool, shape (2,)
        Which axes are periodic.

    Returns
    -------
    ndarray, shape (..., 2)
        The separations folded into [-L/2, L/2) along periodic axes.
    """
    delta = np.array(delta, dtype=float, copy=True)
    box = np.asarray(box, dtype=float)
    for axis in range(2):
        if periodic[axis]:
            delta[..., axis] -= box[axis] * np.round(delta[..., axis] / box[axis])
    return delta


def find_contacts(positions, radii, box, periodic, *, margin=0.0) -> Contacts:
    """Find every pair with r_ij < R_i + R_j + margin.

    Parameters
    ----------
    positions : ndarray, shape (n, 2)
        Disk centres, in σ.
    radii : ndarray, shape (n,)
        Disk radii, in σ.
    box : array_like, shape (2,)
        Box lengths, in σ (the period along periodic axes; ignored along open ones).
    periodic : array_like of bool, shape (2,)
        Which axes are periodic.
    margin : float, optional
        Extra distance added to the contact criterion, in σ (0 keeps strict overlaps
        r < σ_ij only; a small positive value also returns near-contacts).

    Returns
    -------
    Contacts
    """
    positions = np.asarray(positions, dtype=float)
    radii = np.asarray(radii, dtype=float)
    n = positions.shape[0]
    if n < 2:
        empty = np.zeros(0)
        return Contacts(np.zeros(0, int), np.zeros(0, int), empty, empty, np.zeros((0, 2)))
    cutoff = 2.0 * float(radii.max()) + margin
    # cKDTree only knows fully periodic or fully open boxes: fold periodic axes into
    # [0, L) and give open axes a period so long that nothing can wrap within the cutoff.
    shifted = positions - positions.min(axis=0)
    boxsize = np.empty(2)
    for axis in range(2):
        if periodic[axis]:
            boxsize[axis] = float(box[axis])
            shifted[:, axis] = np.mod(positions[:, axis], boxsize[axis])
        else:
            boxsize[axis] = float(shifted[:, axis].max()) + 2.0 * cutoff + 1.0
    # np.mod can return exactly L for tiny negative inputs; cKDTree wants [0, L).
    shifted = np.where(shifted >= boxsize, 0.0, shifted)
    tree = cKDTree(shifted, boxsize=boxsize)
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    sep = minimum_image(positions[j] - positions[i], box, periodic)
    dist = np.sqrt(np.einsum("ij,ij->i", sep, sep))
    sig = radii[i] + radii[j]
    keep = dist < sig + margin
    return Contacts(i[keep], j[keep], dist[keep], sig[keep], sep[keep])
