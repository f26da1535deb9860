"""Matplotlib figures used by the CLI and the notebooks (matplotlib is imported lazily).

Every function takes arrays in edge units (degrees, deg/h, °C, s), returns the
``matplotlib.figure.Figure`` and, given ``path``, writes a PNG and closes it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["attitude_errors", "bias_tracking", "temperature_profile", "campaign_spread", "before_after"]


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # pragma: no cover - an interactive backend already in use
            pass
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, path):
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        _plt().close(fig)
    return fig


def attitude_errors(series, path=None, unit="arcmin"):
    """Roll, pitch and yaw errors per variant.

    Parameters
    ----------
    series : dict of str → (t_s (K,), att_err_deg (K, 3))
    path : str, optional
    unit : {'arcmin', 'deg'}
    """
    plt = _plt()
    k = 60.0 if unit == "arcmin" else 1.0
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for name, (t, e) in series.items():
        for i, ax in enumerate(axes):
            ax.plot(np.asarray(t) / 60.0, np.asarray(e)[:, i] * k, label=name, lw=1.0)
    for ax, lab in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        ax.set_ylabel(f"{lab} error [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=len(series), fontsize=8)
    axes[-1].set_xlabel("time [min]")
    return _finish(fig, path)


def bias_tracking(t_s, truth_dph, estimates, path=None):
    """True gyro bias against estimates, per axis.

    Parameters
    ----------
    t_s : ndarray (K,)
    truth_dph : ndarray (K, 3)
    estimates : dict of str → ndarray (K, 3), deg/h
    """
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    t = np.asarray(t_s) / 60.0
    for i, ax in enumerate(axes):
        ax.plot(t, truth_dph[:, i], "k", lw=1.5, label="truth")
        for name, est in estimates.items():
            ax.plot(t, est[:, i], lw=1.0, label=name)
        ax.set_ylabel(f"gyro {'xyz'[i]} bias [deg/h]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [min]")
    return _finish(fig, path)


def temperature_profile(t_s, temps_c, path=None):
    """Temperatures of the run (dict of label → (K,) °C)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for name, T in temps_c.items():
        ax.plot(np.asarray(t_s) / 60.0, T, label=name)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("temperature [°C]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, path)


def campaign_spread(values, path=None, label="yaw RMS [arcmin]"):
    """Spread of one metric over the runs of a campaign (dict of variant → (N,) values)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    names = list(values)
    ax.boxplot([values[n] for n in names])
    ax.set_xticks(range(1, len(names) + 1), names)
    for i, n in enumerate(names):
        ax.plot(np.full(len(values[n]), i + 1.0), values[n], "k.", alpha=0.5)
    ax.set_ylabel(label)
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    return _finish(fig, path)


def before_after(t_s, before, after, path=None, unit="deg/h"):
    """Gyro output before and after compensation, per axis (K, 3 arrays)."""
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(np.asarray(t_s) / 60.0, before[:, i], lw=0.8, label="before")
        ax.plot(np.asarray(t_s) / 60.0, after[:, i], lw=0.8, label="after")
        ax.set_ylabel(f"gyro {'xyz'[i]} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [min]")
    return _finish(fig, path)
