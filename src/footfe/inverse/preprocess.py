"""Images for the objective: which image, smoothing, median filtering, Rician noise at a given SNR.

The study compared the model with *recoloured* images (the segmentation painted with one
uniform intensity per tissue, :func:`footfe.phantom.mri.recoloured`): that is the default
of :func:`objective_image`. The raw T1 image can be used instead, optionally
median-filtered (SimpleITK) to suppress noise while keeping tissue edges.

:func:`smoothed` is the objective's image model: Eq. 3.3 assumes each tissue point
carries its intensity, which a sampled image does only where the intensity is smooth on
the voxel scale (an MRI is band-limited by its point spread; a painted segmentation's step
edges are not, and resampling them moves the edge by a fraction of a voxel). The twin
smooths its recoloured image by :data:`SMOOTH_MM` before warping it, and ``footfe
identify --images`` smooths a user's images by the same default (``--smooth-mm``).

:func:`rician_noise` adds magnitude-image noise: ``|I + n1 + i n2|`` with ``n1, n2``
independent normal of standard deviation ``sigma = signal / snr``; a voxel of true value
``A`` then follows the Rice distribution with ``b = A / sigma`` and scale ``sigma``.

Example
-------
>>> import numpy as np
>>> from footfe.imaging import Image
>>> from footfe.inverse.preprocess import rician_noise
>>> img = Image(np.full((20, 20, 20), 1000.0))
>>> noisy = rician_noise(img, snr=20.0, seed=1)
>>> bool(abs(noisy.array.mean() - 1001.25) < 3.0)  # Rice mean ~ A + sigma^2 / (2 A), sigma = 50
True
"""

from __future__ import annotations

import numpy as np
import SimpleITK as sitk

from ..imaging.image import Image
from .sitk_bridge import as_sitk, from_sitk_array

KINDS = ("recoloured", "t1")
#: Gaussian sigma (mm) of the objective's image model (module docstring; measured in
#: docs/inverse.md, "Why E(truth) was not ~0").
SMOOTH_MM = 1.0


def smoothed(image: Image, sigma_mm: float) -> Image:
    """``image`` smoothed by a Gaussian of standard deviation ``sigma_mm`` (mm, per axis in
    voxels of its spacing; edges continued); ``sigma_mm = 0`` returns it unchanged.

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> a = np.zeros((9, 9, 9)); a[4:] = 100.0  # a step edge, 1 mm voxels
    >>> row = smoothed(Image(a), 1.0).array[:, 4, 4]
    >>> round(float(row[3]), 1), round(float(row[4]), 1)  # continuous Gaussian: 100 Phi(-/+0.5) = 30.9 / 69.1
    (30.1, 69.9)
    """
    from scipy import ndimage

    if not sigma_mm >= 0:
        raise ValueError(f"smoothed: sigma_mm must be >= 0 mm, got {sigma_mm!r}")
    if sigma_mm == 0:
        return image
    sig = float(sigma_mm) / np.asarray(image.spacing, dtype=float)
    return image.with_array(ndimage.gaussian_filter(np.asarray(image.array, float), sig, mode="nearest"))


def rician_noise(image: Image, snr: float, seed: int = 0, signal: float | None = None) -> Image:
    """``image`` with Rician noise of ``sigma = signal / snr`` (float32).

    Parameters
    ----------
    image : Image
        Noise-free magnitude image (arbitrary intensity units).
    snr : float
        Signal-to-noise ratio, > 0.
    seed : int
        Seed of the noise.
    signal : float, optional
        Intensity that ``snr`` refers to; default the image's largest value (fat in the
        recoloured and T1 phantom images).
    """
    if not snr > 0:
        raise ValueError(f"rician_noise: snr must be > 0, got {snr!r}")
    a = np.asarray(image.array, dtype=float)
    s = float(np.max(a)) if signal is None else float(signal)
    if not s > 0:
        raise ValueError("rician_noise: the signal intensity must be > 0")
    sigma = s / float(snr)
    rng = np.random.default_rng(seed)
    n1 = rng.normal(0.0, sigma, a.shape)
    n2 = rng.normal(0.0, sigma, a.shape)
    return image.with_array(np.sqrt((a + n1) ** 2 + n2**2).astype(np.float32))


def median_filtered(image: Image, radius: int = 1) -> Image:
    """SimpleITK median filter over a (2 radius + 1)^3 voxel neighbourhood (float32).

    >>> import numpy as np
    >>> from footfe.imaging import Image
    >>> a = np.zeros((5, 5, 5)); a[2, 2, 2] = 100.0  # one hot voxel: removed
    >>> float(median_filtered(Image(a)).array.max())
    0.0
    """
    if int(radius) < 0:
        raise ValueError(f"median_filtered: radius must be >= 0 voxels, got {radius!r}")
    if int(radius) == 0:
        return image.with_array(np.asarray(image.array, dtype=np.float32))
    out = sitk.GetArrayFromImage(sitk.Median(as_sitk(image), [int(radius)] * 3))
    return image.with_array(from_sitk_array(out))


def objective_image(images: dict, kind: str = "recoloured", median_radius: int = 0, snr: float | None = None,
                    seed: int = 0) -> Image:
    """The image the objective samples, from an image set such as
    :func:`footfe.phantom.images.phantom_images` (``{"labels", "t1", "recoloured"}``).

    Parameters
    ----------
    kind : {"recoloured", "t1"}
        Recoloured (the study's choice) or the raw T1 image.
    median_radius : int
        Median filter radius in voxels (0 = none), applied after the noise.
    snr : float, optional
        Add Rician noise at this SNR (:func:`rician_noise`) first.
    """
    if kind not in KINDS:
        raise ValueError(f"objective_image: kind must be one of {KINDS}, got {kind!r}")
    if kind not in images:
        raise ValueError(f"objective_image: the image set has no {kind!r} image (has {sorted(images)})")
    img = images[kind]
    if snr is not None:
        img = rician_noise(img, snr, seed=seed)
    return median_filtered(img, median_radius) if median_radius else img
