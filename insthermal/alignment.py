"""Initial attitude for real logs: static coarse alignment (levelling and gyrocompassing).

Over a static window the accelerometers measure −g in body axes and the gyros the earth
rate (Groves 2nd ed. §5.6.2; Titterton & Weston §10.2)::

    f̄_b = C_nbᵀ (0, 0, −g)          →  roll = atan2(−f̄_y, −f̄_z),  pitch = atan2(f̄_x, √(f̄_y² + f̄_z²))
    ω̄_l = R_y(pitch) R_x(roll) ω̄_b   →  yaw = atan2(−ω̄_l,y, ω̄_l,x)

with ω̄_l the mean (thermally compensated) gyro rate resolved in the levelled body frame,
whose horizontal part is Ω_ie cos L along north. The classic error budget: a horizontal
accelerometer bias b tilts the solution by b/g; an east gyro bias ε_E turns the heading by
ε_E/(Ω_ie cos L); white gyro noise adds σ_ω/(Ω_ie cos L) with σ_ω = ARW/√T.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from insthermal import earth
from insthermal.kalman import _kf_update
from insthermal.rotation import euler_to_dcm
from insthermal.screening import is_positive_number

__all__ = ["Alignment", "coarse_alignment", "AlignmentWarning", "find_still_window", "find_still_spans",
           "start_at_window", "static_thresholds", "window_gyro_bias"]


class AlignmentWarning(UserWarning):
    """The alignment ran but its heading is poorly determined (near a pole, or gyros too poor)."""


@dataclass(frozen=True)
class Alignment:
    """Result of a static coarse alignment.

    Attributes
    ----------
    rpy : ndarray, shape (3,)
        Roll, pitch, yaw, rad.
    C_nb : ndarray, shape (3, 3)
    span_s : tuple of float
        Time span of the window used, s.
    f_b : ndarray, shape (3,)
        Mean specific force, m/s².
    omega_b : ndarray, shape (3,)
        Mean compensated body rate, rad/s.
    heading_noise_rad : float
        1σ of the heading from the gyro noise seen in the window (biases not included): the horizontal rates' noise
        over the window, per axis, over Ω cos L.
    tilt_noise_rad : float
        1σ of each tilt from the accelerometer noise seen in the window, per axis.
    rate_noise_rad_s : ndarray, shape (3,)
        1σ of ``omega_b`` per axis from the scatter of the window's 1 s means (the noise and whatever the unit does
        in the window), rad/s.
    """

    rpy: np.ndarray
    C_nb: np.ndarray
    span_s: tuple
    f_b: np.ndarray
    omega_b: np.ndarray
    heading_noise_rad: float
    tilt_noise_rad: float
    rate_noise_rad_s: np.ndarray | None = None


_REPROCESSED = 3.0  # how much wider a window's noise is told where the filter sees the window's data again
_STAMP_TOL_S = 1e-9  # s: far under any IMU interval, far over a time stamp's rounding


def static_thresholds(gyro_arw_dpsh=None, accel_vrw_mpsph=None):
    """The static test's limits on 1 s means: 0.1 deg/s and 0.1 m/s² (a parked vehicle rocks), or six times the 1 s
    noise of a noisier unit's datasheet (ARW/√1 s, VRW/√1 s) where that is larger."""
    w = 0.1 if gyro_arw_dpsh is None else max(0.1, 6.0 * gyro_arw_dpsh / 60.0)
    f = 0.1 if accel_vrw_mpsph is None else max(0.1, 6.0 * accel_vrw_mpsph / 60.0)
    return w, f


def _second_means(record, i0, i1, thermal_bias=None):
    """1 s means of the body rate and specific force over rows [i0, i1) (the rows themselves at ≤ 1 Hz)."""
    k = max(1, int(round(1.0 / record.dt)))
    nb = (i1 - i0) // k
    dth = record.dtheta[i0:i0 + nb * k]
    if thermal_bias is not None:
        dth = dth - np.asarray(thermal_bias, dtype=float)[i0:i0 + nb * k] * record.intervals()[i0:i0 + nb * k, None]
    wb = dth.reshape(nb, k, 3).sum(axis=1) / (k * record.dt)
    fb = record.dv[i0:i0 + nb * k].reshape(nb, k, 3).sum(axis=1) / (k * record.dt)
    return wb, fb, k


def find_still_spans(record, thermal_bias=None, max_rate_dev_dps=0.1, max_accel_dev_mps2=0.1, min_s=2.0):
    """Every span of ``min_s`` or more where the unit is still: every 1 s mean within the limits of the span's mean.

    Runs of seconds whose rate and specific force change by less than half the limits from one second to the
    next are candidates; each is trimmed at its end until it passes the static test. The first and last second of
    each run are left out (the motion starts or stops inside them).

    Parameters
    ----------
    record : NavRecord
    thermal_bias : ndarray, shape (N, 3), optional
    max_rate_dev_dps, max_accel_dev_mps2 : float
    min_s : float
        The shortest span kept, s.

    Returns
    -------
    ndarray, shape (J, 2)
        (start_s, end_s) in the record's time stamps: a span holds the rows with start_s < t ≤ end_s.
    """
    n = len(record)
    wb, fb, k = _second_means(record, 0, n, thermal_bias)
    lw, lf = math.radians(max_rate_dev_dps), max_accel_dev_mps2
    if wb.shape[0] < 2:
        return np.zeros((0, 2))
    quiet = (np.abs(np.diff(wb, axis=0)).max(axis=1) < 0.5 * lw) & (np.abs(np.diff(fb, axis=0)).max(axis=1) < 0.5 * lf)
    edges = np.flatnonzero(np.diff(np.r_[0, quiet.astype(int), 0]))
    spans = []
    for j, e in zip(edges[::2], edges[1::2], strict=True):
        a, b = j + 1, e  # seconds [a, b): transitions j..e-1 quiet join seconds j..e; drop the end seconds
        a, b = (j, e + 1) if j == 0 or e + 1 - j < 4 else (a, b)
        while b - a >= 2:
            if (np.abs(wb[a:b] - wb[a:b].mean(axis=0)).max() <= lw
                    and np.abs(fb[a:b] - fb[a:b].mean(axis=0)).max() <= lf):
                break
            b = a + max(2, int((b - a) * 0.9)) if b - a > 2 else a
        if b - a >= 2 and (b - a) * k * record.dt >= min_s - 1e-9:
            t0 = record.t0_s if a == 0 else float(record.t_s[a * k - 1])
            spans.append((t0, float(record.t_s[b * k - 1])))
    return np.asarray(spans, dtype=float).reshape(-1, 2)


def find_still_window(record, thermal_bias=None, max_rate_dev_dps=0.1, max_accel_dev_mps2=0.1, min_s=2.0,
                      moving_s=None):
    """The alignment window of ``--align auto``: the earliest still span (:func:`find_still_spans`) at least half
    as long as the longest (the navigation starts at the window, so an early one loses least of the record, and
    half the length costs a gyrocompass √2 in heading noise at most).

    Parameters
    ----------
    record, thermal_bias, max_rate_dev_dps, max_accel_dev_mps2, min_s
        As :func:`find_still_spans`.
    moving_s : ndarray, shape (M,), optional
        Times (s) at which the aiding shows the unit moving: a span holding one is not still (a vehicle cruising
        straight at a constant speed looks still to its IMU).

    Returns
    -------
    (start_s, end_s) : tuple of float

    Raises
    ------
    ValueError
        If no still span of ``min_s`` exists.
    """
    sp = find_still_spans(record, thermal_bias, max_rate_dev_dps, max_accel_dev_mps2, min_s)
    n_imu = sp.shape[0]
    if moving_s is not None and np.size(moving_s) and sp.shape[0]:
        m = np.sort(np.asarray(moving_s, dtype=float))
        # a span (a, b] holding a moving time
        hit = np.searchsorted(m, sp[:, 1], side="right") > np.searchsorted(m, sp[:, 0], side="right")
        sp = sp[~hit]
    if sp.shape[0] == 0:
        moving = (f"; {n_imu} still to the IMU, but the aiding shows the unit moving in each" if n_imu else "")
        raise ValueError(f"{record.name}: no still window of {min_s:g} s or more (1 s means within "
                         f"{max_rate_dev_dps:g} deg/s and {max_accel_dev_mps2:g} m/s²{moving}); give --init-rpy "
                         "or --align START:END")
    length = sp[:, 1] - sp[:, 0]
    i = int(np.flatnonzero(length >= 0.5 * length.max())[0])
    return float(sp[i, 0]), float(sp[i, 1])


def window_rows(record, align_s=300.0, window_s=None):
    """The alignment window's rows ``i0:i1`` of a record, the time its first interval starts and its description
    (for messages): the first ``align_s`` seconds, or the span ``window_s`` = (start, end] in time stamps.

    Returns
    -------
    i0, i1 : int
    t_start_s : float
    what : str

    Raises
    ------
    ValueError
        If ``align_s`` is not positive, or ``window_s`` is not an interval inside the record.
    """
    t = record.t_s
    if window_s is None:
        if not is_positive_number(align_s):
            raise ValueError(f"`align_s` must be positive, got {align_s!r}")
        # a sample stamped at align_s belongs to the window to the rounding of written time stamps (a CSV's
        # 59.99999999999999 and 60.000000000000014 are both the 60 s sample)
        i1 = int(np.searchsorted(t - record.t0_s, align_s + _STAMP_TOL_S, side="right"))
        return 0, i1, record.t0_s, f"first {align_s:g} s, `align_s` (--align-s)"
    a, b = (float(x) for x in window_s)
    if not (np.isfinite(a) and np.isfinite(b) and b > a):
        raise ValueError(f"`window_s` must be (start, end) with end > start, got {window_s!r}")
    if a < record.t0_s - 1e-9 or b > t[-1] + 1e-9:
        raise ValueError(f"{record.name}: the alignment window {a:g}–{b:g} s is outside the record "
                         f"({record.t0_s:g}–{float(t[-1]):g} s)")
    i0 = int(np.searchsorted(t, a, side="right"))
    i1 = int(np.searchsorted(t, b, side="right"))
    return i0, i1, record.t0_s if i0 == 0 else float(t[i0 - 1]), f"{a:g}–{b:g} s, `window_s` (--align)"


def coarse_alignment(record, lat, h=0.0, align_s=300.0, thermal_bias=None, max_rate_dev_dps=0.1,
                     max_accel_dev_mps2=0.1, window_s=None, heading=None, accel_bias_sigma_mps2=0.0):
    """Static coarse alignment over the first ``align_s`` seconds of a navigation record (or ``window_s``).

    Parameters
    ----------
    record : insthermal.records.NavRecord
    lat : float
        Latitude, rad.
    h : float
        Height, m (for normal gravity).
    align_s : float
        Window length, s (> 0; at least 10 samples).
    thermal_bias : ndarray, shape (N, 3), optional
        Deterministic gyro bias to remove first (the RBF prediction), rad/s.
    max_rate_dev_dps, max_accel_dev_mps2 : float
        Static test: no 1 s average of the gyro (deg/s) or accelerometer (m/s²) may deviate from
        the window mean by more than this.
    window_s : (float, float), optional
        The window as record time stamps (start, end]: a still span anywhere in the record (instead of the first
        ``align_s`` seconds); :func:`find_still_window` finds one.
    heading : float, optional
        A known heading, rad (a unit whose gyros cannot see the earth rate): levelling only.
    accel_bias_sigma_mps2 : float
        The accelerometers' bias σ (the largest axis), m/s²: the mean specific force may differ from g by 5σ of
        it (at least 5 % of g). A consumer unit's 40 mg σ reads 1 g ± 4 % at 1σ, and a fixed 5 % refused a
        quarter of such units; a wrong unit (g for m/s², ft/s²) is off by a factor of 3 or more.

    Returns
    -------
    Alignment

    Raises
    ------
    ValueError
        If the window is too short, or the unit moves in it (names the time and the size of the
        motion), or the specific force is not about 1 g.
    """
    t = record.t_s
    i0, i1, t_start, what = window_rows(record, align_s, window_s)
    n = i1 - i0
    if n < 10:
        raise ValueError(f"{record.name}: the alignment window ({what}) holds {n} IMU samples; at least 10 are "
                         "needed")
    dth = record.dtheta[i0:i1]
    if thermal_bias is not None:
        dth = dth - np.asarray(thermal_bias, dtype=float)[i0:i1] * record.intervals()[i0:i1, None]
    span = float(t[i1 - 1] - t_start)
    w = dth.sum(axis=0) / span
    f = record.dv[i0:i1].sum(axis=0) / span
    # 1 s means (or the samples themselves at ≤ 1 Hz) for the static test and the noise estimate
    k = max(1, int(round(1.0 / record.dt)))
    nb = n // k
    if nb < 2:
        raise ValueError(f"{record.name}: the alignment window ({what}) spans {span:.3g} s; the static test needs "
                         "at least 2 s")
    wb, fb, _ = _second_means(record, i0, i1, thermal_bias)
    dw = np.abs(wb - w).max(axis=1)
    df = np.abs(fb - f).max(axis=1)
    if dw.max() > math.radians(max_rate_dev_dps) or df.max() > max_accel_dev_mps2:
        i = int(np.argmax(dw > math.radians(max_rate_dev_dps)) if dw.max() > math.radians(max_rate_dev_dps)
                else np.argmax(df > max_accel_dev_mps2))
        raise ValueError(
            f"{record.name}: the unit is not static in the alignment window ({what}): at "
            f"t = {t_start + (i + 1) * k * record.dt:.2f} s the 1 s mean rate deviates by "
            f"{math.degrees(dw[i]):.3g} deg/s (limit {max_rate_dev_dps:g}) and the specific force by "
            f"{df[i]:.3g} m/s² (limit {max_accel_dev_mps2:g}); give --init-rpy or a static window "
            "(--align START:END, or --align auto to find one)")
    sw = wb.std(axis=0, ddof=1) / math.sqrt(nb)
    sf = fb.std(axis=0, ddof=1) / math.sqrt(nb)
    g = earth.gravity(float(lat), float(h))
    fn = float(np.linalg.norm(f))
    tol = max(0.05 * g, 5.0 * float(accel_bias_sigma_mps2))
    if abs(fn - g) > tol:
        raise ValueError(f"{record.name}: mean specific force in the alignment window is {fn:.4g} m/s², not about "
                         f"1 g ({g:.4g} m/s² ± {tol:.2g}, 5σ of the accelerometer bias or 5 %): check --accel-unit or "
                         "the accelerometer columns")
    roll = math.atan2(-f[1], -f[2])
    pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # ω_l = R_y(θ) R_x(φ) ω_b (body → levelled frame)
    wl_x = cp * w[0] + sp * sr * w[1] + sp * cr * w[2]
    wl_y = cr * w[1] - sr * w[2]
    yaw = math.atan2(-wl_y, wl_x) if heading is None else float(heading)
    om_h = earth.OMEGA_IE * math.cos(float(lat))
    got = math.hypot(wl_x, wl_y)
    if heading is None and (om_h < 0.2 * earth.OMEGA_IE or abs(got - om_h) > 0.5 * om_h):
        warnings.warn(f"{record.name}: gyrocompassing is unreliable here: the horizontal earth rate is "
                      f"{math.degrees(om_h) * 3600:.2f} deg/h and the gyros measure {math.degrees(got) * 3600:.2f} "
                      "deg/h; give --init-rpy for a trustworthy heading", AlignmentWarning, stacklevel=2)
    rpy = np.array([roll, pitch, yaw])
    return Alignment(rpy=rpy, C_nb=euler_to_dcm(rpy), span_s=(t_start, float(t[i1 - 1])), f_b=f, omega_b=w,
                     # per axis: the heading error is the east rate's noise over Ω cos L, each tilt one horizontal
                     # accelerometer's over g (the RMS of the two horizontal axes; their norm had been √2 too much)
                     heading_noise_rad=float(math.sqrt(0.5 * (sw[0] ** 2 + sw[1] ** 2)) / om_h),
                     tilt_noise_rad=float(math.sqrt(0.5 * (sf[0] ** 2 + sf[1] ** 2)) / g), rate_noise_rad_s=sw)


def initial_attitude_sigma(al, bias_sigma_rad, heading_given=False):
    """The initial attitude σ of a run that aligned itself.

    The bias part (b/g on the tilts, ε/(Ω cos L) on the heading: :func:`insthermal.tuning.alignment_sigmas_deg`)
    with the noise the alignment saw over its window added in quadrature. Over a short window the gyro noise
    outweighs the bias term (a navigation-grade FOG over 60 s: 0.078° against 0.05°), and a filter told the bias
    term alone starts over-confident in heading.

    Parameters
    ----------
    al : Alignment
    bias_sigma_rad : array_like, shape (3,)
        The configured roll, pitch, heading σ, rad.
    heading_given : bool
        The heading was given (``init_heading``), not gyrocompassed: its σ is the given one.

    Returns
    -------
    ndarray, shape (3,)
        rad, at most π.
    """
    hn = 0.0 if heading_given else al.heading_noise_rad
    noise = np.array([al.tilt_noise_rad, al.tilt_noise_rad, hn])
    return np.minimum(np.hypot(np.asarray(bias_sigma_rad, dtype=float), noise), math.pi)


def aligned_covariance(P, al, lat, i_instability=-1, heading_given=False, reprocessed=False, floor_rad=1e-7, h=0.0):
    """The filter's initial covariance after a static self-alignment: the attitude error correlated with the bias
    states that made it.

    The levelling zeroes the apparent horizontal acceleration, so the tilt error is the accelerometer bias itself,
    [f×]ψ = C_nb·δb_a on the horizontal rows (ψ_N = −(C_nb δb_a)_E/g, ψ_E = (C_nb δb_a)_N/g); the gyrocompass zeroes
    the east tilt's drift, so ψ_D = −((C_nb δb_g)_E + Ω sin L·ψ_N)/(Ω cos L), δb_g the residual gyro bias (both its
    parts where the instability has states). A filter that holds ψ and the biases independent is right about each
    alone and wrong about their sum: over a land vehicle's turns its tilts turned over-confident (mean (e/σ)² 1.3
    and 1.6 over 20 seeds).

    Parameters
    ----------
    P : ndarray, shape (n, n)
        The filter's initial covariance (states as :class:`insthermal.ekf.ResidualBiasEKF`): its attitude block
        holds the σ the attitude is told (the alignment's bias terms and its window noise), which stays the
        marginal where it exceeds the correlated part.
    al : Alignment
    lat : float
        Latitude, rad.
    i_instability : int
        First of the gyro instability states, or −1.
    heading_given : bool
        The heading was given, not gyrocompassed: it keeps its own, independent σ (as it does within 11.5° of a
        pole, where the gyrocompass has no horizontal earth rate to find north by).
    reprocessed : bool
        The filter will see the window's data again through its aiding (ZUPTs, velocity fixes or NHC in it): the
        window's noise part is then told three times wider, so that the filter, which gyrocompasses on the same
        data, does not count it twice (told as measured, a static unit's heading ended 1.4× over-confident in
        variance after its 60 s window; three times leaves 10 % of it).
    floor_rad : float
        Least independent σ per attitude axis (keeps P positive definite).
    h : float
        Height, m (for normal gravity).

    Returns
    -------
    ndarray, shape (n, n)

    Notes
    -----
    The tie divides by −g, the vertical specific force the still epochs' error dynamics take
    (:func:`insthermal.errordynamics.at_rest`), not by the window's measured one: with a consumer unit's vertical
    accelerometer bias (0.5 m/s², 5 % of g) the two differed by 5 %, and the ZUPTs read that 5 % of the horizontal
    bias the tie hides as information on it (12 parked seeds: tilt (e/σ)² 5.7 → 5.1 by this alone; the rest was the
    Jacobian's attitude, :func:`insthermal.errordynamics.at_rest`).
    """
    P = np.array(P, dtype=float)
    n = P.shape[0]
    C = np.asarray(al.C_nb, dtype=float)
    f_d = -earth.gravity(float(lat), float(h))
    J = np.zeros((3, n))
    J[0, 12:15] = C[1] / f_d
    J[1, 12:15] = -C[0] / f_d
    om_n, om_d = earth.OMEGA_IE * math.cos(lat), earth.OMEGA_IE * math.sin(lat)
    # near a pole the horizontal earth rate vanishes and the gyrocompass's relation with it: the heading keeps the σ
    # it is told there (coarse_alignment warns that gyrocompassing is unreliable below 0.2 Ω_ie)
    heading_given = heading_given or om_n < 0.2 * earth.OMEGA_IE
    if not heading_given:
        for i0 in (9, i_instability) if i_instability >= 0 else (9,):
            J[2, i0:i0 + 3] = -C[1] / om_n
        J[2] -= om_d / om_n * J[0]
    corr = J @ P @ J.T
    told = np.diag(P)[6:9].copy()
    noise = np.array([al.tilt_noise_rad, al.tilt_noise_rad, 0.0 if heading_given else al.heading_noise_rad])
    if reprocessed:
        noise = _REPROCESSED * noise
    rest = np.maximum(np.maximum(told - np.diag(corr), noise**2), floor_rad**2)
    if heading_given:
        rest[2] = told[2]
    cross = J @ P
    P[6:9, :] = cross
    P[:, 6:9] = cross.T
    P[6:9, 6:9] = corr + np.diag(rest)
    return P


def window_gyro_bias(P, al, lat, arw, i_instability=-1, instability_var=None, reprocessed=False):
    """What a still window tells a unit that cannot gyrocompass about its gyro bias, as a filter update.

    Still, the gyros measure the earth rate and their bias: with the heading given (the earth rate is in the noise
    of such a unit), the window's mean compensated rate less the earth rate at the aligned attitude is a
    measurement of the residual bias, z = ω̄_b − C_nbᵀ·ω_ie^n, whose error is the window's noise (the scatter of its
    1 s means over their number, at least ARW²/T: the noise and whatever the unit does) and the earth rate's share
    of the attitude's σ (Ω_ie·σ_ψ). A consumer unit's turn-on bias of degrees per second drops to hundredths, the
    vertical one among them, which no aiding of a still unit sees (its heading otherwise drifts by the turn-on σ
    per second). This is what a MEMS AHRS's "gyro offset at rest" does, with its σ.

    Parameters
    ----------
    P : ndarray, shape (n, n)
        The filter's initial covariance (states as :class:`insthermal.ekf.ResidualBiasEKF`).
    al : Alignment
    lat : float
        Latitude, rad.
    arw : float
        Angle random walk, rad/√s.
    i_instability : int
        First of the gyro instability states (the measured bias is their sum with the residual state), or −1.
    instability_var : array_like, shape (3,), optional
        Where the instability is not a state: its variance, which the measurement then carries, rad²/s².
    reprocessed : bool
        The filter sees the window's data again through its aiding (ZUPTs in it): the noise part is told three times
        wider, as :func:`aligned_covariance` tells the attitude's.

    Returns
    -------
    x : ndarray, shape (n,)
        The error-state estimate (to be fed back: its bias rows hold the window's bias), rad/s in the bias rows.
    P : ndarray, shape (n, n)
        The covariance after the update (the filter's Joseph-form update, :mod:`insthermal.kalman`).
    z, R : ndarray, shape (3,) and (3, 3)
        The measurement and its covariance, rad/s and rad²/s².
    """
    P = np.asarray(P, dtype=float)
    n = P.shape[0]
    C = np.asarray(al.C_nb, dtype=float)
    w_n = earth.OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    z = np.asarray(al.omega_b, dtype=float) - C.T @ w_n
    span = float(al.span_s[1] - al.span_s[0])
    sw = np.zeros(3) if al.rate_noise_rad_s is None else np.asarray(al.rate_noise_rad_s, dtype=float)
    noise = np.maximum(sw**2, arw**2 / span) * (_REPROCESSED**2 if reprocessed else 1.0)
    att = float(np.sqrt(np.max(np.diag(P)[6:9])))
    r = noise + (earth.OMEGA_IE * min(att, math.pi)) ** 2
    if instability_var is not None and i_instability < 0:
        r = r + np.asarray(instability_var, dtype=float)
    R = np.diag(r)
    H = np.zeros((3, n))
    H[:, 9:12] = np.eye(3)
    if i_instability >= 0:
        H[:, i_instability:i_instability + 3] = np.eye(3)
    x1, P1, _, _, _ = _kf_update(np.zeros(n), np.ascontiguousarray(P), z, H, R)  # the filter's own update
    return x1, P1, z, R


def start_at_window(record, aids, model, cfg, info):
    """The record from its alignment window on: the attitude a window finds is the unit's there, and a vehicle may
    have turned before it (``--align auto`` or ``START:END`` later than the record's start).

    ``'auto'`` is resolved to a window (:func:`find_still_window`, the aiding's motion excluded); a given window
    the aiding shows moving is refused. Returns the record (trimmed where the window starts later) and the
    configuration with the window resolved; ``info['solution_start_s']`` says where the solution starts.
    """
    import dataclasses
    import warnings

    from insthermal.aiding import moving_times
    from insthermal.diagnostics import NavigationWarning
    from insthermal.model import ExtrapolationWarning
    from insthermal.records import NavRecord, temperature_rate

    win = cfg.align_window_s
    if cfg.init_rpy is not None or win is None:
        return record, cfg
    if isinstance(win, str):  # 'auto'
        f = None
        if model is not None:
            rate = (temperature_rate(record.t_s, record.temp_c) if getattr(model, "uses_rate", False) else None)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ExtrapolationWarning)
                f = model.predict(record.temp_c, record.t_s, rate, lagged=True)  # navigate lagged the record
        win = find_still_window(record, f, cfg.align_max_rate_dps, cfg.align_max_accel_mps2,
                                moving_s=moving_times(aids))
        cfg = dataclasses.replace(cfg, align_window_s=win)
    else:
        moving = moving_times(aids)
        inside = [] if moving is None else moving[(moving > win[0]) & (moving <= win[1])]
        if len(inside):
            raise ValueError(f"{record.name}: the alignment window {win[0]:g}–{win[1]:g} s is not still: the aiding "
                             f"shows the unit moving at t = {inside[0]:.3f} s (a vehicle cruising straight looks "
                             "still to its IMU); give another --align window or --init-rpy")
    start = float(win[0])
    if start <= record.t0_s + 0.5 * record.dt:
        return record, cfg
    keep = record.t_s > start + 1e-9 * max(1.0, abs(start))
    if np.count_nonzero(keep) < 2:
        raise ValueError(f"{record.name}: the alignment window starts at {start:.3f} s, after the record's end "
                         f"({record.t_s[-1]:.3f} s)")
    warnings.warn(f"{record.name}: the alignment window is {start:.3f}–{float(win[1]):.3f} s: the solution starts "
                  f"at {start:.3f} s (the {start - record.t0_s:.1f} s before it are not navigated: the unit's "
                  "attitude there is not known)", NavigationWarning, stacklevel=3)
    sub = NavRecord(record.t_s[keep], record.dtheta[keep], record.dv[keep],
                    None if record.temp_c is None else record.temp_c[keep], dt=record.dt, name=record.name,
                    max_gap=record.max_gap)
    info["solution_start_s"] = info["t0_s"] = sub.t0_s
    return sub, cfg
