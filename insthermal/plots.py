"""Matplotlib figures used by the CLI and the notebooks (matplotlib is imported lazily).

Every function takes arrays in edge units (degrees, deg/h, °C, s), returns the
``matplotlib.figure.Figure`` and, given ``path``, writes a PNG and closes it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["navigation_solution", "bias_temperature_map", "drift_before_after", "allan_before_after",
           "residual_vs_temperature", "position_errors", "trajectory_ne", "campaign_metrics", "VARIANT_STYLE",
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


def _linear_errors(axes, series, sigma, k, labels, unit):
    """Errors per variant on linear axes with ±3σ bands; a variant far larger than the rest (``none``, free
    inertial) is drawn to the frame's edge and its RMS said in the legend instead of flattening the others."""
    sigma = sigma or {}
    t_of = {name: np.asarray(t) / 60.0 for name, (t, _) in series.items()}
    e_of = {name: np.asarray(e, dtype=float) * k for name, (_, e) in series.items()}
    lim = np.zeros(len(axes))
    for name, e in e_of.items():
        if name == "none" and len(series) > 1:
            continue
        for i in range(len(axes)):
            y = np.abs(e[:, i][np.isfinite(e[:, i])])
            if y.size:
                lim[i] = max(lim[i], float(np.percentile(y, 99.5)))
            if name in sigma and np.isfinite(sigma[name][:, i]).any():
                lim[i] = max(lim[i], float(np.nanpercentile(3 * np.asarray(sigma[name])[:, i] * k, 99.5)))
    for j, name in enumerate(series):
        st, e, t = _style(name, j), e_of[name], t_of[name]
        for i, ax in enumerate(axes):
            big = lim[i] > 0 and np.nanmax(np.abs(e[:, i])) > 1.3 * lim[i]
            lab = name + (f" (RMS {np.sqrt(np.nanmean(e[:, i] ** 2)):.3g} {unit}, off scale)" if big else "")
            ax.plot(t, e[:, i], label=lab, lw=1.0, **st)
            if name in sigma and np.isfinite(sigma[name][:, i]).any():
                s3 = 3 * np.asarray(sigma[name])[:, i] * k
                ax.fill_between(t, -s3, s3, color=st["color"], alpha=0.12, lw=0)
    for i, (ax, lab) in enumerate(zip(axes, labels, strict=True)):
        if lim[i] > 0:
            ax.set_ylim(-1.3 * lim[i], 1.3 * lim[i])
        ax.axhline(0, color="k", lw=0.6)
        ax.set_ylabel(f"{lab} error [{unit}]")
        ax.set_title(f"{lab} error, bands ±3σ of the filter", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=min(len(series), 3), loc="upper left")
    axes[-1].set_xlabel("time [min]")


def attitude_errors(series, path=None, unit="arcmin", title=None, sigma=None):
    """Roll, pitch and yaw errors per variant on linear axes, with the filter's ±3σ bands.

    Angle errors are wrapped to ±180° first. A variant far beyond the others (``none``) runs off the frame,
    its RMS in the legend, so that the filtered variants and their bands stay readable.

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
    fig, axes = _figure(3, 1, figsize=(9, 8), sharex=True)
    wrapped = {n: (t, (np.asarray(e, dtype=float) + 180.0) % 360.0 - 180.0) for n, (t, e) in series.items()}
    _linear_errors(axes, wrapped, sigma, k, ("roll", "pitch", "yaw"), unit)
    fig.suptitle(title or "attitude errors (bands ±3σ of the filter)")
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


def temperature_profile(t_s, temps_c, path=None, title=None):
    """Temperatures of the run (dict of label → (K,) °C)."""
    fig, ax = _figure(figsize=(9, 3.8))
    for name, T in temps_c.items():
        ax.plot(np.asarray(t_s) / 60.0, T, label=name)
    ax.set_xlabel("time [min]")
    ax.set_ylabel("temperature [°C]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "temperatures of the run: ambient, the unit's nodes and its sensor", fontsize=10)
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


_PLOT_BINS = 2000
"""Bins of a long series' envelope (:func:`_envelope`): more than a figure's pixel width."""


def _envelope(t, y, bins=_PLOT_BINS):
    """A long series thinned for drawing: each of ``bins`` runs of consecutive samples as its minimum and maximum,
    in time order, so that the line drawn has the same extremes at any width up to ``bins`` pixels.

    A day at 10 Hz is 864,000 epochs: drawn whole, its figure took 17 s and 550 MB, the peak of the run.

    Parameters
    ----------
    t, y : ndarray, shape (K,)
        Times and values; NaN values are gaps, and a run of NaN stays one (a NaN point at its start).
    bins : int

    Returns
    -------
    t, y : ndarray, shape (M,)
        The series itself when K ≤ 4·bins, else M ≤ 2·bins samples of it.
    """
    K = t.shape[0]
    if K <= 4 * bins:
        return t, y
    w = -(-K // bins)
    pad = np.full(bins * w, np.nan)
    pad[:K] = y
    Y = pad.reshape(bins, w)
    finite = np.isfinite(Y)
    lo = np.argmin(np.where(finite, Y, np.inf), axis=1)
    hi = np.argmax(np.where(finite, Y, -np.inf), axis=1)
    base = np.arange(bins) * w
    empty = ~finite.any(axis=1)
    lo[empty] = hi[empty] = 0  # an all-NaN run: its first sample, NaN
    idx = np.sort(np.column_stack([base + np.minimum(lo, hi), base + np.maximum(lo, hi)]), axis=1).ravel()
    idx = idx[idx < K]
    return t[idx], y[idx]


def _band_envelope(t, lo, hi, bins=_PLOT_BINS):
    """A ±kσ band thinned as :func:`_envelope`: each run of samples as its lowest ``lo`` and highest ``hi`` from its
    first time to its last (the band drawn contains every sample's)."""
    K = t.shape[0]
    if K <= 4 * bins:
        return t, lo, hi
    a = np.arange(0, K, -(-K // bins))  # the runs of _envelope: the line and its band are cut alike
    b = np.r_[a[1:], K] - 1
    with np.errstate(invalid="ignore"):
        lo_b = np.fmin.reduceat(lo, a)
        hi_b = np.fmax.reduceat(hi, a)
    return (np.column_stack([t[a], t[b]]).ravel(), np.repeat(lo_b, 2), np.repeat(hi_b, 2))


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
    fig, axes = _figure(4, 1, figsize=(9, 10), sharex=True)
    # yaw unwrapped (no jump at ±180°), each angle as its change from the start
    rpy = np.degrees(np.unwrap(sol.rpy, axis=0))
    srpy = np.degrees(sol.sigma_rpy()) * 60.0
    for i, lab in enumerate(("roll", "pitch", "yaw")):
        axes[0].plot(*_envelope(t, rpy[:, i] - rpy[0, i]), lw=1.0, label=f"{lab} − {np.degrees(sol.rpy[0, i]):.2f}°")
        if np.isfinite(srpy[:, i]).any():
            axes[1].semilogy(*_envelope(t, 3 * srpy[:, i]), lw=1.0, label=f"3σ {lab}")
    axes[0].set_ylabel("attitude change [deg]")
    axes[0].set_title("attitude (yaw unwrapped), as the change from the start", fontsize=9)
    axes[0].legend(fontsize=8, ncol=3)
    axes[1].set_ylabel("attitude 3σ [arcmin]")
    axes[1].set_title("the filter's attitude uncertainty (3σ)", fontsize=9)
    if np.isfinite(srpy).any():
        axes[1].legend(fontsize=8, ncol=3)
    b = sol.gyro_bias / DPH_TO_RPS
    for i, a in enumerate("xyz"):
        axes[2].plot(*_envelope(t, b[:, i]), lw=1.0, label=f"gyro {a}: f(T) + b̂")
        s = sol.sigma[:, 9 + i] / DPH_TO_RPS
        if np.isfinite(s).any():
            axes[2].fill_between(*_band_envelope(t, b[:, i] - 3 * s, b[:, i] + 3 * s), alpha=0.15)
    axes[2].set_ylabel("gyro bias removed [deg/h]")
    axes[2].set_title("gyro bias removed, f(T) + b̂ (bands ±3σ of b̂)", fontsize=9)
    axes[2].legend(fontsize=8, ncol=3)
    ok = np.isfinite(sol.nis)
    if ok.any():
        axes[3].semilogy(*_envelope(t[ok], np.maximum(sol.nis[ok], 1e-6)), ".", ms=2, label="NIS")
        dof = int(np.median(sol.nis_dof[ok]))
        lo, hi = chi2.ppf([0.025, 0.975], dof)
        axes[3].axhline(lo, color="k", lw=0.8, ls="--", label=f"95 % χ²({dof}) band")
        axes[3].axhline(hi, color="k", lw=0.8, ls="--")
        axes[3].legend(fontsize=8)
    axes[3].set_ylabel("NIS [-]")
    axes[3].set_title("normalised innovation squared of each epoch's updates", fontsize=9)
    axes[-1].set_xlabel("time since start [min]")
    fig.suptitle(f"{sol.info.get('name', 'solution')}: {'filtered' if sol.info.get('filter') else 'free inertial'}")
    for ax in axes:
        ax.grid(alpha=0.3)
    return _finish(fig, path)


def _thermal_samples(model, record, average_s=None):
    """1 s (model.average_s) averages of a record: time, temperature, rate and the bias target in deg/h,
    each run's level removed (the model predicts the drift relative to each run's level)."""
    from insthermal.records import block_average, temperature_rate
    from insthermal.units import DPH_TO_RPS

    avg = model.average_s if average_s is None else average_s
    # the model's input temperature (through its lag, where it has one): the axis its curve is drawn against
    T_in = model.input_temperature(record.t_s, record.temp_c) if hasattr(model, "input_temperature") \
        else record.temp_c
    t, T, g = block_average(record.t_s, T_in, record.gyro, avg)
    rate = temperature_rate(t, T)
    return t, T, rate, g / DPH_TO_RPS


def bias_temperature_map(model, records, path=None, title=None, test=None, compare=None, compare_label="before"):
    """The figure a thermal engineer reads first: gyro bias against temperature, one panel per axis.

    Calibration samples (averaged as for the fit; heating red, cooling blue, so that hysteresis shows),
    the fitted curve across and beyond the calibrated range (shaded), the extrapolation on each side
    drawn dashed; optionally a test record's samples in grey.

    Parameters
    ----------
    model : ThermalBiasModel or SelectedModel
    records : sequence of ThermalRecord
        The calibration runs.
    path : str, optional
    title : str, optional
    test : ThermalRecord, optional
    compare : ThermalBiasModel or SelectedModel, optional
        Another model drawn over the same samples (before/after a recalibration: one figure, two curves), each
        curve aligned to the samples' level.
    compare_label : str
    """
    import warnings as _w

    from insthermal.model import ExtrapolationWarning
    from insthermal.units import DPH_TO_RPS

    recs = list(records) if isinstance(records, list | tuple) else [records]
    fig, axes = _figure(1, 3, figsize=(13, 4.2))
    lo, hi = float(model.x_lo_[0]), float(model.x_hi_[0])
    span = hi - lo
    allT = [r.temp_c for r in recs] + ([test.temp_c] if test is not None else [])
    gl = min(lo - 0.15 * span, min(float(x.min()) for x in allT))
    gh = max(hi + 0.15 * span, max(float(x.max()) for x in allT))
    grid = np.linspace(gl, gh, 400)
    avg = getattr(model, "average_s", 1.0)
    with _w.catch_warnings():
        _w.simplefilter("ignore", ExtrapolationWarning)
        uses_rate = getattr(model, "uses_rate", False)
        curve = model.predict(grid, temp_rate_cps=np.zeros_like(grid) if uses_rate else None, lagged=True)
        curve = curve / DPH_TO_RPS
        samples = []
        for r in recs:
            t, T, rate, g = _thermal_samples(model, r, avg)
            pred = model.predict(T, temp_rate_cps=rate if uses_rate else None, lagged=True) / DPH_TO_RPS
            # each run's level is its own (turn-on bias): align the samples to the curve on that run
            samples.append((T, rate, g - (g - pred).mean(axis=0)))
        other = None
        if compare is not None:
            pc = compare.predict(grid, temp_rate_cps=np.zeros_like(grid) if uses_rate else None, lagged=True)
            pc = pc / DPH_TO_RPS
            # the same level as the main curve over the samples' range (each model carries its own level)
            Ts = np.concatenate([x[0] for x in samples])
            m = (grid >= Ts.min()) & (grid <= Ts.max())
            other = pc - (pc[m] - curve[m]).mean(axis=0) if m.any() else pc
        if test is not None:
            t, T, rate, g = _thermal_samples(model, test, avg)
            pred = model.predict(T, temp_rate_cps=rate if uses_rate else None, lagged=True) / DPH_TO_RPS
            test_s = (T, g - (g - pred).mean(axis=0))
    inside = (grid >= lo) & (grid <= hi)
    for i, ax in enumerate(axes):
        ax.axvspan(lo, hi, color="#2ca02c", alpha=0.07, lw=0, label=f"calibrated {lo:.1f}–{hi:.1f} °C")
        for T, rate, g in samples:
            heat = rate >= 0
            ax.plot(T[heat], g[heat, i], ".", ms=2, color="#d62728", alpha=0.35)
            ax.plot(T[~heat], g[~heat, i], ".", ms=2, color="#1f77b4", alpha=0.35)
        if test is not None:
            ax.plot(test_s[0], test_s[1][:, i], ".", ms=2, color="0.5", alpha=0.3)
        if other is not None:
            ax.plot(grid, other[:, i], color="#ff7f0e", lw=1.5, ls="-.", label=compare_label)
        ax.plot(grid[inside], curve[inside, i], "k", lw=1.8, label="fitted f(T)")
        for side in (grid < lo, grid > hi):
            ax.plot(grid[side], curve[side, i], "k--", lw=1.2)
        enabled = bool(np.asarray(getattr(model, "enabled_", [True] * 3))[i])
        ax.set_title(f"gyro {'xyz'[i]}" + ("" if enabled else " (not compensated)"), fontsize=10)
        ax.set_xlabel("temperature [°C]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("bias, each run's level removed [deg/h]")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="#d62728", marker=".", ls="", label="heating (dT/dt ≥ 0)"),
               Line2D([], [], color="#1f77b4", marker=".", ls="", label="cooling"),
               Line2D([], [], color="k", label="fitted f(T)"),
               Line2D([], [], color="k", ls="--", label="extrapolation")]
    if test is not None:
        handles.append(Line2D([], [], color="0.5", marker=".", ls="", label="test record"))
    if other is not None:
        handles.append(Line2D([], [], color="#ff7f0e", ls="-.", label=compare_label))
    axes[2].legend(handles=handles, fontsize=8, loc="best")
    fig.suptitle(title or f"bias against temperature ({avg:g} s averages); shaded: the calibrated range")
    return _finish(fig, path)


def drift_before_after(t_s, before_dph, after_dph, window_s=60.0, path=None, title=None):
    """The drift a user sees: ``window_s`` averages of the gyro before and after compensation, per axis."""
    from insthermal.metrics import window_average

    t = np.asarray(t_s, dtype=float)
    wb = window_average(t, np.asarray(before_dph), window_s)
    wa = window_average(t, np.asarray(after_dph), window_s)
    tw = (np.arange(wb.shape[0]) + 0.5) * window_s / 60.0
    fig, axes = _figure(3, 1, figsize=(9, 7), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(tw, wb[:, i] - wb[:, i].mean(), color="#7f7f7f", lw=1.2, label="before (raw)")
        ax.plot(tw, wa[:, i] - wa[:, i].mean(), color="#1f77b4", lw=1.2, label="after W = ω − f(T)")
        ax.set_ylabel(f"gyro {'xyz'[i]} [deg/h]")
        ax.grid(alpha=0.3)
        red = np.std(wb[:, i]) / max(np.std(wa[:, i]), 1e-300)
        ax.text(0.99, 0.05, f"std {np.std(wb[:, i]):.3g} → {np.std(wa[:, i]):.3g} deg/h ({red:.1f}×)",
                transform=ax.transAxes, ha="right", fontsize=8)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [min]")
    fig.suptitle(title or f"drift: {window_s:g} s averages, each curve's mean removed")
    return _finish(fig, path)


def allan_before_after(before_dph, after_dph, rate_hz, path=None, title=None):
    """Overlapping Allan deviation of each axis before and after compensation (allantools)."""
    from insthermal.metrics import allan_deviation

    fig, ax = _figure(figsize=(7, 4.5))
    for i in range(3):
        c = f"C{i}"
        tb, ab = allan_deviation(np.asarray(before_dph)[:, i], rate_hz)
        ta, aa = allan_deviation(np.asarray(after_dph)[:, i], rate_hz)
        ax.loglog(tb, ab, color=c, ls=":", lw=1.2, label=f"{'xyz'[i]} before")
        ax.loglog(ta, aa, color=c, lw=1.5, label=f"{'xyz'[i]} after")
    ax.set_xlabel("averaging time τ [s]")
    ax.set_ylabel("Allan deviation [deg/h]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, ncol=2)
    fig.suptitle(title or "Allan deviation before and after compensation: the thermal ramp is the τ^{+1} rise")
    return _finish(fig, path)


def residual_vs_temperature(temp_c, residual_dph, path=None, title=None, calibrated=None):
    """What the model leaves, against temperature, per axis (a pattern here is a model that misses)."""
    fig, axes = _figure(1, 3, figsize=(13, 3.8), sharey=True)
    T = np.asarray(temp_c, dtype=float)
    for i, ax in enumerate(axes):
        if calibrated is not None:
            ax.axvspan(*calibrated, color="#2ca02c", alpha=0.07, lw=0)
        r = np.asarray(residual_dph, dtype=float)[:, i]
        ax.plot(T, r, ".", ms=1.5, alpha=0.2, color="0.5", label="samples")
        # binned means (0.5 °C, or 40 bins over a wide range) with their standard errors: the pattern a model misses
        ok = np.isfinite(T) & np.isfinite(r)
        if ok.sum() > 10:
            width = max(0.5, float(np.ptp(T[ok])) / 40.0)
            b = np.floor(T[ok] / width)
            u, inv, cnt = np.unique(b, return_inverse=True, return_counts=True)
            m = np.bincount(inv, r[ok]) / cnt
            sd = np.sqrt(np.maximum(np.bincount(inv, r[ok] ** 2) / cnt - m**2, 0.0) / np.maximum(cnt - 1, 1))
            keep = cnt >= 5
            ax.errorbar((u[keep] + 0.5) * width, m[keep], yerr=2 * sd[keep], fmt="o-", ms=3, lw=1.2, color="C3",
                        label=f"mean per {width:.2g} °C (±2 SE)")
            # scaled to the means (the pattern), not to the samples' noise, which runs off the frame
            lim = float(np.nanmax(np.abs(m[keep]) + 2 * sd[keep])) if keep.any() else 0.0
            if lim > 0:
                ax.set_ylim(-3.0 * lim, 3.0 * lim)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xlabel("temperature [°C]")
        ax.set_title(f"gyro {'xyz'[i]}", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("residual ω − f(T), level removed [deg/h]")
    axes[2].legend(fontsize=8, loc="best")
    fig.suptitle(title or "residual against temperature: binned means (±2 SE) over the samples (grey, off the frame "
                          "where noisy); shaded: the calibrated range")
    return _finish(fig, path)


def position_errors(series, path=None, title=None, sigma=None):
    """North, east, down position errors per variant on linear axes, with ±3σ where given (m); a variant far
    beyond the others runs off the frame, its RMS in the legend."""
    fig, axes = _figure(3, 1, figsize=(9, 8), sharex=True)
    _linear_errors(axes, series, sigma, 1.0, ("north", "east", "down"), "m")
    fig.suptitle(title or "position errors (bands ±3σ of the filter)")
    return _finish(fig, path)


def trajectory_ne(north_m, east_m, path=None, title=None, fixes=None):
    """The trajectory seen from above (north against east, m), with the aiding fixes if given."""
    fig, ax = _figure(figsize=(6, 6))
    ax.plot(east_m, north_m, "k", lw=1.0, label="trajectory")
    ax.plot(east_m[0], north_m[0], "go", label="start")
    if fixes is not None:
        ax.plot(fixes[1], fixes[0], ".", ms=2, color="#ff7f0e", alpha=0.5, label="position fixes")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(title or "trajectory (north–east)")
    return _finish(fig, path)


def campaign_metrics(summaries, path=None, title=None):
    """The spread over the seeds of every headline metric: attitude RMS per axis and variant (arcmin)."""
    variants = summaries[0]["variants"]
    fig, axes = _figure(1, 3, figsize=(13, 4))
    for i, a in enumerate(("roll", "pitch", "yaw")):
        data = [[60 * s[v]["attitude_error_deg"][a]["rms"] for s in summaries] for v in variants]
        ax = axes[i]
        ax.boxplot(data, tick_labels=variants)
        for j, v in enumerate(variants):
            ax.plot(np.full(len(data[j]), j + 1), data[j], ".", color=_style(v, j)["color"], alpha=0.6)
        ax.set_yscale("log")
        ax.set_title(f"{a} RMS over {len(summaries)} seeds", fontsize=10)
        ax.set_ylabel("[arcmin]")
        ax.grid(alpha=0.3, which="both")
    fig.suptitle(title or "campaign: spread of the attitude RMS per variant")
    return _finish(fig, path)
