"""Noise samples: recorded (the data-driven use) or generated (for experiments)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import NoiseSpec
from .errors import InputError
from .files import regular_file


def noise_samples(spec: NoiseSpec, n: int) -> np.ndarray:
    """Return the Z x n noise samples a config describes.

    Parameters
    ----------
    spec : NoiseSpec
        From the config's ``noise`` section.
    n : int
        State dimension.

    Returns
    -------
    (Z, n) float64 array.
    """
    if spec.samples_file is not None:
        return load_samples(spec.samples_file, n)
    return generate(spec.generator, spec.params, spec.count, np.random.default_rng(spec.seed), n)


def step_samples(spec: NoiseSpec, n: int, lump: int = 1) -> np.ndarray:
    """The per-step samples a build with ``lump`` T consumes: a recorded file as it is (its
    ``floor(Z / T)`` disjoint groups of T become the lumped samples, so it needs ``Z >= 2 T``);
    a generator's ``count`` lumped samples need ``count * T`` per-step draws.

    Returns
    -------
    (Z, n) float64 array, in drawing (recording) order.
    """
    if spec.samples_file is not None:
        data = load_samples(spec.samples_file, n)
        if len(data) < 2 * lump:
            raise InputError(spec.samples_file, f"need at least {2 * lump} noise samples for "
                             f"system.lump = {lump} (2 lumped samples of {lump} steps), got "
                             f"{len(data)}")
        return data
    return generate(spec.generator, spec.params, spec.count * lump,
                    np.random.default_rng(spec.seed), n)


def generate(kind: str, params: dict, count: int, rng: np.random.Generator,
             n: int) -> np.ndarray:
    """Draw ``count`` samples from one of the built-in families (deterministic given ``rng``)."""
    if kind == "gaussian":
        return rng.multivariate_normal(params["mean"], params["cov"], size=count,
                                       method="cholesky" if _pd(params["cov"]) else "eigh")
    if kind == "uniform":
        return rng.uniform(params["lower"], params["upper"], size=(count, n))
    if kind == "laplace":
        return rng.laplace(params["mean"], params["scale"], size=(count, n))
    if kind == "gaussian_mixture":
        comp = rng.choice(len(params["weights"]), size=count, p=params["weights"])
        out = np.empty((count, n))
        for k in range(len(params["weights"])):  # few components; vectorized within each
            idx = np.flatnonzero(comp == k)
            out[idx] = rng.multivariate_normal(params["means"][k], params["covs"][k],
                                               size=len(idx), method="eigh")
        return out
    if kind == "student_t":
        # Multivariate t: a Gaussian scaled by sqrt(df / chi2(df)).
        z = rng.multivariate_normal(np.zeros(n), params["cov"], size=count, method="eigh")
        g = rng.chisquare(params["df"], size=count)
        return params["mean"] + z * np.sqrt(params["df"] / g)[:, None]
    raise ValueError(f"unknown noise generator {kind!r}")  # pragma: no cover - validated


def load_samples(path: str | Path, n: int) -> np.ndarray:
    """Read recorded samples from ``.npy`` or ``.csv`` (one sample a row, n columns).

    Only regular files are read (a FIFO would block forever); every problem is one
    :class:`InputError` naming the file.
    """
    path = Path(path)
    if path.suffix not in (".npy", ".csv", ".txt"):
        raise InputError(path, "noise samples must be a .npy or .csv file")
    regular_file(path, "noise samples file")
    try:
        if path.suffix == ".npy":
            data = np.load(path, allow_pickle=False)
        else:
            data = np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None, ndmin=2)
    except (ValueError, EOFError, UnicodeDecodeError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else "the file is empty or truncated"
        raise InputError(path, f"cannot read noise samples: {text}") from None
    except OSError as exc:
        raise InputError(path, f"cannot read noise samples: {exc.strerror or exc}") from None
    if not isinstance(data, np.ndarray) or data.dtype.kind not in "biuf":
        kind = getattr(data, "dtype", type(data).__name__)
        raise InputError(path, f"noise samples must be real numbers, got dtype {kind}")
    data = np.asarray(data, dtype=np.float64)
    if data.ndim == 1 and n == 1:
        data = data[:, None]
    if data.ndim != 2 or data.shape[1] != n:
        raise InputError(path, f"noise samples must have {n} columns (the state dimension), "
                         f"got shape {data.shape}")
    if len(data) < 2:
        raise InputError(path, f"need at least 2 noise samples, got {len(data)}")
    bad = ~np.isfinite(data).all(axis=1)
    if bad.any():
        raise InputError(path, f"sample {int(np.flatnonzero(bad)[0])} is not finite (NaN or inf)")
    return data


def _pd(m: np.ndarray) -> bool:
    return bool(np.linalg.eigvalsh(m).min() > 0)
