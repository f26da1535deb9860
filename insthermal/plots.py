"""Matplotlib figures used by the CLI and the notebooks (matplotlib is imported lazily).

Every function takes arrays in edge units (degrees, deg/h, °C, s), returns the
``matplotlib.figure.Figure`` and, given ``path``, writes a PNG and closes it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["navigation_solution",
           "attitude_errors", "bias_tracking", "temperature_profile", "campaign_spread", "before_after"]


def _figure(rows=1, cols=1, figsize=(9, 4), **kw):
    """A Figure and its axes on matplotlib's object-oriented API: no pyplot state, the user's backend untouched."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, **kw)


def _finish(fig, path):
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def attitude_errors(series, path=None, unit="arcmin", title=None, sigma=None):
    """Roll, pitch and yaw errors per variant (symmetric-log scale, so that ``none`` does not flatten the rest).

    Parameters
    ----------
    series : dict of str → (t_s (K,), att_err_deg (K, 3))
    path : str, optional
    unit : {'arcmin', 'deg'}
    title : str, optional
    sigma : dict of str → ndarray (K, 3), optional
        1σ of roll, pitch, yaw in degrees (±3σ bands).
    """
    k = 60.0 if unit == "arcmin" else 1.0
    fig, axes = _figure(3, 1, figsize=(9, 7.5), sharex=True)
    sigma = sigma or {}
    small = []
    for j, (name, (t, e)) in enumerate(series.items()):
        st = _style(name, j)
        for i, ax in enumerate(axes):
            y = np.asarray(e)[:, i] * k
            ax.plot(np.asarray(t) / 60.0, y, label=name, lw=1.0, **st)
            if name in sigma and np.isfinite(sigma[name][:, i]).any():
                s3 = 3 * np.asarray(sigma[name])[:, i] * k
                ax.fill_between(np.asarray(t) / 60.0, -s3, s3, color=st["color"], alpha=0.1, lw=0)
            if name != "none":
                small.append(np.nanpercentile(np.abs(y), 50))
    lin = max(min(small) if small else 1.0, 1e-3)
    for ax, lab in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        ax.set_yscale("symlog", linthresh=lin)
        ax.set_ylabel(f"{lab} error [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=len(series), fontsize=8)
    axes[-1].set_xlabel("time [min]")
    fig.suptitle(title or "attitude errors (symmetric log scale; bands ±3σ of the filter)")
    return _finish(fig, path)


# one colour and line style per variant, in every figure
VARIANT_STYLE = {"none": ("#7f7f7f", ":"), "rbf": ("#1f77b4", "--"), "ekf": ("#d62728", "-."),
                 "rbf+ekf": ("#2ca02c", "-"), "rbf-rate+ekf": ("#9467bd", "-")}


def _style(name, i=0):
    c, ls = VARIANT_STYLE.get(name, (f"C{(i + 5) % 10}", "-"))
    return {"color": c, "ls": ls}


def bias_tracking(t_s, truth_dph, estimates, path=None, sigma=None, title=None, truth_label="true total bias"):
    """True gyro bias against the total bias each variant removed (f(T) + b̂), per axis, with ±3σ bands.

    Parameters
    ----------
    t_s : ndarray (K,)
    truth_dph : ndarray (K, 3)
        The true total additive bias (turn-on + thermal + instability), deg/h.
    estimates : dict of str → ndarray (K, 3), deg/h
    path : str, optional
    sigma : dict of str → ndarray (K, 3), optional
        The filter's 1σ of its bias estimate, deg/h (bands of ±3σ).
    title : str, optional
    """
    fig, axes = _figure(3, 1, figsize=(9, 7.5), sharex=True)
    t = np.asarray(t_s) / 60.0
    sigma = sigma or {}
    for i, ax in enumerate(axes):
        ax.plot(t, truth_dph[:, i], "k", lw=1.5, label=truth_label)
        for j, (name, est) in enumerate(estimates.items()):
            st = _style(name, j)
            ax.plot(t, est[:, i], lw=1.0, label=name, **st)
            if name in sigma and np.isfinite(sigma[name][:, i]).any():
                ax.fill_between(t, est[:, i] - 3 * sigma[name][:, i], est[:, i] + 3 * sigma[name][:, i],
                                color=st["color"], alpha=0.12, lw=0)
        ax.set_ylabel(f"gyro {'xyz'[i]} bias [deg/h]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [min]")
    fig.suptitle(title or "gyro bias: truth and what each variant removed (f(T) + b̂), bands ±3σ")
    return _finish(fig, path)


def temperature_profile(t_s, temps_c, path=None):
    """Temperatures of the run (dict of label → (K,) °C)."""
    fig, ax = _figure(figsize=(9, 3.5))
    for name, T in temps_c.items():
        ax.plot(np.asarray(t_s) / 60.0, T, label=name)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("temperature [°C]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _finish(fig, path)


def campaign_spread(values, path=None, label="yaw RMS [arcmin]"):
    """Spread of one metric over the runs of a campaign (dict of variant → (N,) values)."""
    fig, ax = _figure(figsize=(7, 4))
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
    fig, axes = _figure(3, 1, figsize=(9, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(np.asarray(t_s) / 60.0, before[:, i], lw=0.8, label="before")
        ax.plot(np.asarray(t_s) / 60.0, after[:, i], lw=0.8, label="after")
        ax.set_ylabel(f"gyro {'xyz'[i]} [{unit}]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [min]")
    return _finish(fig, path)


def navigation_solution(sol, path=None):
    """A navigation solution at a glance: attitude with ±3σ, bias estimates with ±3σ, NIS with its band.

    Parameters
    ----------
    sol : insthermal.navigate.NavSolution
    path : str, optional
    """
    from scipy.stats import chi2

    from insthermal.units import DPH_TO_RPS

    t = (sol.t_s - sol.t_s[0]) / 60.0
    fig, axes = _figure(3, 1, figsize=(9, 8), sharex=True)
    rpy = np.degrees(sol.rpy)
    srpy = np.degrees(sol.sigma_rpy())
    for i, lab in enumerate(("roll", "pitch", "yaw")):
        axes[0].plot(t, rpy[:, i] - rpy[0, i], lw=1.0, label=f"{lab} − {rpy[0, i]:.2f}°")
        if np.isfinite(srpy[:, i]).any():
            axes[0].fill_between(t, rpy[:, i] - rpy[0, i] - 3 * srpy[:, i], rpy[:, i] - rpy[0, i] + 3 * srpy[:, i],
                                 alpha=0.15)
    axes[0].set_ylabel("attitude change [deg]\n(band ±3σ)")
    axes[0].legend(fontsize=8, ncol=3)
    b = sol.gyro_bias / DPH_TO_RPS
    for i, a in enumerate("xyz"):
        axes[1].plot(t, b[:, i], lw=1.0, label=f"gyro {a}: f(T) + b̂")
        s = sol.sigma[:, 9 + i] / DPH_TO_RPS
        if np.isfinite(s).any():
            axes[1].fill_between(t, b[:, i] - 3 * s, b[:, i] + 3 * s, alpha=0.15)
    axes[1].set_ylabel("gyro bias removed [deg/h]\n(band ±3σ of b̂)")
    axes[1].legend(fontsize=8, ncol=3)
    ok = np.isfinite(sol.nis)
    if ok.any():
        axes[2].semilogy(t[ok], np.maximum(sol.nis[ok], 1e-6), ".", ms=2, label="NIS")
        dof = int(np.median(sol.nis_dof[ok]))
        lo, hi = chi2.ppf([0.025, 0.975], dof)
        axes[2].axhline(lo, color="k", lw=0.8, ls="--", label=f"95 % χ²({dof}) band")
        axes[2].axhline(hi, color="k", lw=0.8, ls="--")
        axes[2].legend(fontsize=8)
    axes[2].set_ylabel("NIS [-]")
    axes[-1].set_xlabel("time since start [min]")
    fig.suptitle(f"{sol.info.get('name', 'solution')}: {'filtered' if sol.info.get('filter') else 'free inertial'}")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _finish(fig, path)
