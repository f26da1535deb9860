"""The navigation solution: the state, σ and covariance blocks at every epoch, the update logs and the NIS monitor.

What :func:`insthermal.navigate.navigate` returns; ``to_columns`` is ``solution.csv``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from insthermal.rotation import quat_to_euler
from insthermal.units import DPH_TO_RPS

__all__ = ["NavSolution", "UpdateLog"]

# degrees of freedom of the shipped aiding kinds (another kind: its measurements' own)
_DOF = {"position": 3, "velocity": 3, "zupt": 3, "nhc": 3}


@dataclass(frozen=True)
class UpdateLog:
    """The updates of one aiding kind.

    Attributes
    ----------
    kind : str
    t_s : ndarray, shape (U,)
        Measurement times, s.
    epoch : ndarray of int, shape (U,)
        Solution row of each update.
    innovation : ndarray, shape (U, 3)
    nis : ndarray, shape (U,)
        NaN where skipped.
    skipped : ndarray of bool, shape (U,)
    dropped : int
        Measurements outside the record's span (not used).
    """

    kind: str
    t_s: np.ndarray
    epoch: np.ndarray
    innovation: np.ndarray
    nis: np.ndarray
    skipped: np.ndarray
    dropped: int = 0
    dofs: np.ndarray = None

    @property
    def dof(self):
        """Degrees of freedom of a typical update (the components measured)."""
        return int(np.median(self.dofs)) if self.dofs is not None and self.dofs.size else _DOF.get(self.kind, 3)

    def stats(self):
        """Used/skipped counts, mean NIS (per update and per degree of freedom) and the fraction of NIS inside
        its two-sided 95 % χ² band."""
        ok = ~self.skipped & np.isfinite(self.nis)
        d = np.full(self.nis.size, _DOF.get(self.kind, 3)) if self.dofs is None else self.dofs
        lo, hi = chi2.ppf(0.025, d[ok]), chi2.ppf(0.975, d[ok])
        nis = self.nis[ok]
        return {"used": int(ok.sum()), "skipped": int((~ok).sum()), "dropped_outside_record": int(self.dropped),
                "mean_nis": float(nis.mean()) if nis.size else float("nan"), "nis_dof": self.dof,
                "mean_nis_per_dof": float((nis / d[ok]).mean()) if nis.size else float("nan"),
                "nis_in_95": float(np.mean((nis > lo) & (nis < hi))) if nis.size else float("nan")}


_STATE_NAMES = ("north_m", "east_m", "down_m", "v_north_mps", "v_east_mps", "v_down_mps", "psi_n", "psi_e", "psi_d",
                "gyro_bias_x", "gyro_bias_y", "gyro_bias_z", "accel_bias_x", "accel_bias_y", "accel_bias_z",
                "gyro_sf_x", "gyro_sf_y", "gyro_sf_z")


@dataclass(frozen=True)
class NavSolution:
    """A navigation solution at the epochs (SI, radians).

    Attributes
    ----------
    t_s : ndarray, shape (K,)
        Epoch times (the IMU sample each epoch ends on), s.
    llh : ndarray, shape (K, 3)
        Latitude, longitude (rad), height (m).
    v_n : ndarray, shape (K, 3)
        NED velocity, m/s.
    q_nb : ndarray, shape (K, 4)
        Attitude, scalar first.
    gyro_bias : ndarray, shape (K, 3)
        Total gyro bias removed during each epoch: f(T) + b̂_g, rad/s.
    gyro_bias_thermal : ndarray, shape (K, 3)
        The RBF part f(T) (epoch mean), rad/s; zeros without a model.
    accel_bias : ndarray, shape (K, 3)
        Accelerometer bias estimate, m/s².
    gyro_sf : ndarray, shape (K, 3)
        Gyro scale-factor estimate (zeros without those states).
    gyro_misalignment : ndarray, shape (K, 6) or None
        Gyro misalignment estimate (m_xy, m_xz, m_yx, m_yz, m_zx, m_zy of δω = M·ω), rad; None without
        those states.
    sigma : ndarray, shape (K, n)
        Filter 1σ of every error state after the epoch (NaN without a filter); the names are
        :attr:`state_names`.
    P_att : ndarray, shape (K, 3, 3)
        Covariance of ψ (NaN without a filter), rad².
    P_gyro_bias : ndarray, shape (K, 3, 3)
        Covariance of the residual gyro bias (NaN without a filter), rad²/s².
    nis : ndarray, shape (K,)
        Sum of the NIS of the epoch's updates (NaN where none), with ``nis_dof`` degrees of freedom.
    nis_dof : ndarray of int, shape (K,)
    updates : dict of str → UpdateLog
    prior_state : ndarray, shape (K, 10) or None
        [lat, lon, h, v_n, q_nb] just before the epoch's updates (``store_prior``).
    prior_P : ndarray, shape (K, n, n) or None
    prior_gyro_bias : ndarray, shape (K, 3) or None
    info : dict
        Name, filter, vertical channel, alignment, extrapolated samples, warnings.
    smoothed : dict or None
        With ``smooth``: ``gyro_bias`` (K, 3) total bias f(T) + b̂ smoothed over the whole run, rad/s;
        ``sigma`` (K, n) smoothed 1σ; ``P_gyro_bias`` (K, 3, 3); ``temp_c`` and ``temp_rate_cps`` (K,)
        epoch means of the record's temperature (through the thermal model's lag where it has one: the
        temperature its prediction took) and its rate.
    """

    t_s: np.ndarray
    llh: np.ndarray
    v_n: np.ndarray
    q_nb: np.ndarray
    gyro_bias: np.ndarray
    gyro_bias_thermal: np.ndarray
    accel_bias: np.ndarray
    gyro_sf: np.ndarray
    sigma: np.ndarray
    P_att: np.ndarray
    P_gyro_bias: np.ndarray
    nis: np.ndarray
    nis_dof: np.ndarray
    updates: dict
    prior_state: np.ndarray | None = None
    prior_P: np.ndarray | None = None
    prior_gyro_bias: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    smoothed: dict | None = None
    gyro_misalignment: np.ndarray | None = None

    def __post_init__(self):
        k = self.t_s.shape[0]
        for name, tail in (("llh", (3,)), ("v_n", (3,)), ("q_nb", (4,)), ("gyro_bias", (3,)), ("accel_bias", (3,)),
                           ("P_att", (3, 3))):
            if getattr(self, name).shape != (k, *tail):
                raise ValueError(f"`{name}` must have shape {(k, *tail)}, got {getattr(self, name).shape}")

    def __len__(self):
        return self.t_s.size

    @property
    def state_names(self):
        """Names of the error states, in the order of :attr:`sigma`."""
        return tuple(self.info.get("state_names", _STATE_NAMES[: self.sigma.shape[1]]))

    @property
    def rpy(self):
        """Roll, pitch, yaw, (K, 3) rad."""
        return quat_to_euler(self.q_nb)

    @property
    def gyro_bias_residual(self):
        """The filter's part b̂_g, (K, 3) rad/s."""
        return self.gyro_bias - self.gyro_bias_thermal

    def sigma_rpy(self):
        """1σ of roll, pitch, yaw (K, 3) rad, from the ψ covariance: δ(r, p, y) = A⁻¹ ψ.

        A = [R_z R_y e₁, R_z e₂, e₃] maps Euler-angle increments to a rotation in n.
        """
        out = np.empty((len(self), 3))
        # a block of epochs at a time: whole, a day at 10 Hz held five (K, 3, 3) temporaries, 300 MB
        for k0 in range(0, len(self), 65536):
            k1 = min(len(self), k0 + 65536)
            r, p, y = self.rpy[k0:k1].T
            A = np.zeros((k1 - k0, 3, 3))
            A[:, 0, 0], A[:, 1, 0], A[:, 2, 0] = np.cos(y) * np.cos(p), np.sin(y) * np.cos(p), -np.sin(p)
            A[:, 0, 1], A[:, 1, 1] = -np.sin(y), np.cos(y)
            A[:, 2, 2] = 1.0
            with np.errstate(invalid="ignore"):
                Ai = np.linalg.inv(A)
                S = Ai @ self.P_att[k0:k1] @ np.swapaxes(Ai, 1, 2)
            out[k0:k1] = np.sqrt(np.clip(np.diagonal(S, axis1=1, axis2=2), 0, None))
        return out

    def nis_monitor(self, window=60, alpha=0.01):
        """Windows of epochs where the filter disagrees with its measurements.

        The epochs that carried updates are cut into consecutive windows of ``window``; in each
        the NIS sum is tested against χ²(Σ dof), two-sided, at level ``alpha / n_windows``
        (Bonferroni: a consistent filter raises a false alarm in at most ``alpha`` of its runs,
        however long).

        Returns
        -------
        flags : ndarray of bool, shape (K,)
            True at every epoch of a window outside its band.
        ratio : ndarray, shape (K,)
            The window's NIS sum / dof (≈ 1 when consistent), at each of its epochs.
        """
        ok = np.flatnonzero(np.isfinite(self.nis))
        flags = np.zeros(len(self), dtype=bool)
        ratio = np.full(len(self), np.nan)
        nw = ok.size // int(window)
        if nw == 0:
            return flags, ratio
        a = alpha / nw
        # every window at once: a 1-day log with an update at each 100 Hz sample has 144,000 of them
        e = ok[:nw * window].reshape(nw, window)
        S = self.nis[e].sum(axis=1)
        D = self.nis_dof[e].sum(axis=1)
        lo, hi = chi2.ppf(a / 2, D), chi2.ppf(1 - a / 2, D)
        # window w covers the epochs e[w, 0] … e[w, -1] (the epochs between two windows belong to neither)
        span = np.arange(e[0, 0], e[-1, -1] + 1)
        w = np.searchsorted(e[:, 0], span, side="right") - 1
        span, w = span[span <= e[w, -1]], w[span <= e[w, -1]]
        ratio[span] = (S / D)[w]
        flags[span] = ((S < lo) | (S > hi))[w]
        return flags, ratio

    def summary(self):
        """JSON-ready summary: span, final state, per aiding kind the update statistics."""
        rpy = np.degrees(self.rpy[-1])
        out = {
            "record": self.info.get("name"),
            "span_s": [float(self.info.get("t0_s", self.t_s[0])), float(self.t_s[-1])],
            "epochs": int(len(self)),
            "filter": bool(self.info.get("filter")),
            "vertical": self.info.get("vertical"),
            "final": {
                "latitude_deg": float(np.degrees(self.llh[-1, 0])), "longitude_deg": float(np.degrees(self.llh[-1, 1])),
                "height_m": float(self.llh[-1, 2]),
                "v_n_mps": [float(x) for x in self.v_n[-1]],
                "roll_deg": float(rpy[0]), "pitch_deg": float(rpy[1]), "yaw_deg": float(rpy[2]),
                "gyro_bias_dph": {a: float(x) for a, x in zip("xyz", self.gyro_bias[-1] / DPH_TO_RPS, strict=True)},
            },
            "aiding": {k: u.stats() for k, u in self.updates.items()},
        }
        if self.info.get("filter"):
            flags, ratio = self.nis_monitor(self.info.get("nis_window", 60))
            out["nis_monitor"] = {"window_epochs": self.info.get("nis_window", 60),
                                  "epochs_flagged": int(flags.sum()),
                                  "first_flagged_s": float(self.t_s[flags][0]) if flags.any() else None,
                                  "max_windowed_nis_per_dof": float(np.nanmax(ratio)) if np.isfinite(ratio).any()
                                  else None}
        for k in ("alignment", "extrapolated_samples", "thermal_model", "small_angle", "bias_departure", "run_nis"):
            if k in self.info:
                out[k] = self.info[k]
        return out

    def to_frame(self):
        """The ``solution.csv`` columns as a pandas DataFrame (pandas is optional)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_frame() needs pandas: pip install pandas") from None
        return pd.DataFrame(self.to_columns())

    def to_columns(self):
        """The ``solution.csv`` columns (edge units) as a dict of (K,) arrays."""
        rpy = np.degrees(self.rpy)
        cols = {"time_s": self.t_s, "latitude_deg": np.degrees(self.llh[:, 0]),
                "longitude_deg": np.degrees(self.llh[:, 1]), "height_m": self.llh[:, 2],
                "v_north_mps": self.v_n[:, 0], "v_east_mps": self.v_n[:, 1], "v_down_mps": self.v_n[:, 2],
                "roll_deg": rpy[:, 0], "pitch_deg": rpy[:, 1], "yaw_deg": rpy[:, 2]}
        for i, a in enumerate("xyz"):
            cols[f"gyro_bias_{a}_dph"] = self.gyro_bias[:, i] / DPH_TO_RPS
        for i, a in enumerate("xyz"):
            cols[f"gyro_bias_thermal_{a}_dph"] = self.gyro_bias_thermal[:, i] / DPH_TO_RPS
        s = self.sigma
        for i, a in enumerate(("north_m", "east_m", "down_m")):
            cols[f"sigma_{a}"] = s[:, i]
        for i, a in enumerate(("v_north_mps", "v_east_mps", "v_down_mps")):
            cols[f"sigma_{a}"] = s[:, 3 + i]
        srpy = np.degrees(self.sigma_rpy())
        for i, a in enumerate(("roll", "pitch", "yaw")):
            cols[f"sigma_{a}_deg"] = srpy[:, i]
        for i, a in enumerate("xyz"):
            cols[f"sigma_gyro_bias_{a}_dph"] = s[:, 9 + i] / DPH_TO_RPS
        for i, a in enumerate("xyz"):
            cols[f"accel_bias_{a}_ug"] = self.accel_bias[:, i] / 9.80665e-6
        for i, a in enumerate("xyz"):
            cols[f"sigma_accel_bias_{a}_ug"] = s[:, 12 + i] / 9.80665e-6
        cols["nis"] = self.nis
        return cols
