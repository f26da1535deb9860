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
from insthermal.rotation import euler_to_dcm

__all__ = ["Alignment", "coarse_alignment", "AlignmentWarning"]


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
        1σ of the heading from the gyro noise seen in the window (biases not included).
    tilt_noise_rad : float
        1σ of the tilts from the accelerometer noise seen in the window.
    """

    rpy: np.ndarray
    C_nb: np.ndarray
    span_s: tuple
    f_b: np.ndarray
    omega_b: np.ndarray
    heading_noise_rad: float
    tilt_noise_rad: float


def coarse_alignment(record, lat, h=0.0, align_s=300.0, thermal_bias=None, max_rate_dev_dps=0.1,
                     max_accel_dev_mps2=0.1):
    """Static coarse alignment over the first ``align_s`` seconds of a navigation record.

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

    Returns
    -------
    Alignment

    Raises
    ------
    ValueError
        If the window is too short, or the unit moves in it (names the time and the size of the
        motion), or the specific force is not about 1 g.
    """
    if not (np.isfinite(align_s) and align_s > 0):
        raise ValueError(f"`align_s` must be positive, got {align_s!r}")
    t = record.t_s
    rel = t - record.t0_s
    n = int(np.searchsorted(rel, align_s, side="right"))
    if n < 10:
        raise ValueError(f"{record.name}: the alignment window (align_s = {align_s:g} s) holds {n} IMU samples; "
                         "at least 10 are needed")
    dth = record.dtheta[:n]
    if thermal_bias is not None:
        dth = dth - np.asarray(thermal_bias, dtype=float)[:n] * record.intervals()[:n, None]
    span = float(t[n - 1] - record.t0_s)
    w = dth.sum(axis=0) / span
    f = record.dv[:n].sum(axis=0) / span
    # 1 s means (or the samples themselves at ≤ 1 Hz) for the static test and the noise estimate
    k = max(1, int(round(1.0 / record.dt)))
    nb = n // k
    if nb >= 2:
        wb = dth[:nb * k].reshape(nb, k, 3).sum(axis=1) / (k * record.dt)
        fb = record.dv[:nb * k].reshape(nb, k, 3).sum(axis=1) / (k * record.dt)
        dw = np.abs(wb - w).max(axis=1)
        df = np.abs(fb - f).max(axis=1)
        if dw.max() > math.radians(max_rate_dev_dps) or df.max() > max_accel_dev_mps2:
            i = int(np.argmax(dw > math.radians(max_rate_dev_dps)) if dw.max() > math.radians(max_rate_dev_dps)
                    else np.argmax(df > max_accel_dev_mps2))
            raise ValueError(
                f"{record.name}: the unit is not static in the alignment window (first {align_s:g} s): at "
                f"t = {record.t0_s + (i + 1) * k * record.dt:.2f} s the 1 s mean rate deviates by "
                f"{math.degrees(dw[i]):.3g} deg/s (limit {max_rate_dev_dps:g}) and the specific force by "
                f"{df[i]:.3g} m/s² (limit {max_accel_dev_mps2:g}); give --init-rpy or a static window")
        sw = wb.std(axis=0, ddof=1) / math.sqrt(nb)
        sf = fb.std(axis=0, ddof=1) / math.sqrt(nb)
    else:
        sw = sf = np.zeros(3)
    g = earth.gravity(float(lat), float(h))
    fn = float(np.linalg.norm(f))
    if abs(fn - g) > 0.05 * g:
        raise ValueError(f"{record.name}: mean specific force in the alignment window is {fn:.4g} m/s², not about "
                         f"1 g ({g:.4g} m/s²): check --accel-unit or the accelerometer columns")
    roll = math.atan2(-f[1], -f[2])
    pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    # ω_l = R_y(θ) R_x(φ) ω_b (body → levelled frame)
    wl_x = cp * w[0] + sp * sr * w[1] + sp * cr * w[2]
    wl_y = cr * w[1] - sr * w[2]
    yaw = math.atan2(-wl_y, wl_x)
    om_h = earth.OMEGA_IE * math.cos(float(lat))
    got = math.hypot(wl_x, wl_y)
    if om_h < 0.2 * earth.OMEGA_IE or abs(got - om_h) > 0.5 * om_h:
        warnings.warn(f"{record.name}: gyrocompassing is unreliable here: the horizontal earth rate is "
                      f"{math.degrees(om_h) * 3600:.2f} deg/h and the gyros measure {math.degrees(got) * 3600:.2f} "
                      "deg/h; give --init-rpy for a trustworthy heading", AlignmentWarning, stacklevel=2)
    rpy = np.array([roll, pitch, yaw])
    return Alignment(rpy=rpy, C_nb=euler_to_dcm(rpy), span_s=(record.t0_s, float(t[n - 1])), f_b=f, omega_b=w,
                     heading_noise_rad=float(math.hypot(sw[0], sw[1]) / om_h),
                     tilt_noise_rad=float(math.hypot(sf[0], sf[1]) / g))
