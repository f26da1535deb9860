"""How to navigate: :class:`NavConfig`, the filter's configuration (noise, priors, covering terms), the initial
state, the alignment and the epochs. :func:`insthermal.tuning.nav_config` builds one from the IMU specification,
the model file and the record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from insthermal.ekf import EKFConfig
from insthermal.ekfconfig import COVERING_TOPS, MIN_CORRELATION_S

WALK_TAU_S = (MIN_CORRELATION_S, 1e9)
"""A covering walk's correlation time, s: a millisecond to 31.7 years (beyond, its noise overflows or vanishes)."""

__all__ = ["NavConfig"]


@dataclass(frozen=True)
class NavConfig:
    """How to navigate (SI, radians).

    Attributes
    ----------
    ekf : EKFConfig
        Filter noise and initial uncertainty.
    init_llh : tuple of 3, optional
        Initial latitude, longitude (rad), height (m); default: the first position fix.
    init_v_n : tuple of 3, optional
        Initial NED velocity, m/s; default zero (a static start).
    init_rpy : tuple of 3, optional
        Initial roll, pitch, yaw (rad); default: static coarse alignment over ``align_s``.
    align_s : float
        Alignment window, s: the first ``align_s`` seconds.
    align_window_s : (float, float) or 'auto', optional
        The alignment window as record time stamps (start, end], or ``'auto'``: the longest still span
        (:func:`insthermal.alignment.find_still_window`); default the first ``align_s``.
    align_max_rate_dps, align_max_accel_mps2 : float
        The static test's limits on 1 s means (:func:`insthermal.alignment.static_thresholds`).
    init_heading : float, optional
        A known initial heading, rad: the alignment levels only (a unit that cannot gyrocompass).
    vertical : {'auto', 'free', 'hold'}
        'auto' holds the vertical channel when no filter runs.
    output_interval_s : float
        Epoch grid (filter propagation and output), s; aiding times are epochs too.
    covariance_substeps : int
        The transition matrix of an epoch is accumulated over this many sub-intervals.
    gyro_bias_psd : callable, optional
        ``f(t_s, temp_rate_cps, extrapolated) -> (3,)`` extra residual-bias PSD, rad²/s³
        (e.g. :func:`insthermal.ekf.rbf_process_noise`).
    use_filter : bool, optional
        Default: a filter runs when there is aiding.
    store_prior : bool
        Keep the state and covariance just before every update (for consistency tests).
    rest_first_estimate : bool
        At a still epoch (a ZUPT) the error dynamics take the still span's first attitude, without the filter's
        corrections since (:func:`insthermal.errordynamics.at_rest`): for a unit that finds north by
        gyrocompassing (:func:`insthermal.tuning.nav_config` sets it from the gyro bias σ).
    engine : {'compiled', 'filterpy'}
        Who runs the filter's predict and update: the compiled twin (default) or filterpy's
        ``ExtendedKalmanFilter``, the engine of record (:class:`insthermal.ekf.ResidualBiasEKF`).
    block_s : float
        Rows are compensated in blocks of this length (bounded memory on long logs).
    nis_window : int
        Epochs in a window of the NIS monitor.
    gyro_bias_temp_coeff, accel_bias_temp_coeff : tuple of 3, optional
        Temperature sensitivity of what the filter must track (rad/s/°C, m/s²/°C; a datasheet's
        bias temperature coefficient, or the part the thermal model leaves): the bias then moves at
        k·dT/dt, and the filter's random-walk PSD is raised by (k·abs(dT/dt))²·τ at every epoch
        (τ = ``temp_coeff_tau_s``), so that its σ grows at least as fast as the drift over τ.
        Needs a temperature column.
    temp_coeff_tau_s : float
        The time over which the temperature-driven drift must be covered, s.
    gyro_sf_misalignment : float, optional
        Unmodelled gyro scale-factor and misalignment error m (dimensionless, e.g. 20 µrad +
        5 ppm): a rotation by L rad turns the attitude by up to m·L. The filter's attitude PSD is
        raised at every epoch by m²·L²·τ/Δt² (L: the epoch's rotation path, Δt: its length,
        τ = ``rotation_tau_s``): a random walk that grows as fast as that systematic error over a
        turn lasting τ.
    accel_sf_misalignment : float, optional
        Unmodelled accelerometer scale-factor and misalignment error m_a (dimensionless): a turn by L rad
        across the specific force f changes its error by up to m_a·‖f‖·L, which the accelerometer bias state
        covers as a walk, (m_a·‖f‖·L⊥)²·τ/Δt² (L⊥ the epoch's rotation across f, τ = ``rotation_tau_s``). A
        consumer unit rolled 30° moves its 1.5 % scale factor's error by 7 mg, a 0.4° tilt.
    rotation_tau_s : float or 'auto'
        Duration of a typical turn or sweep, s. ``'auto'``: the longest rotation in the record — each run of
        samples turning faster than 0.5 °/s (``ROTATION_RATE_THRESHOLD``) counts with (∫|ω| dt)² / ∫|ω|² dt (its
        duration at a constant rate) — so that the walk covers m·L by the end of every turn (a fixed 10 s
        under-covered the 18–36 s turns of the land-vehicle cycle: tilt ANEES over its band on 28 % of epochs).
    gyro_bias_temp_coeff_extrapolated : tuple of 3, optional
        The same where the thermal model extrapolates (outside its calibrated range it is blind: a clamped
        model leaves the unit's whole thermal slope), rad/s/°C; default ``gyro_bias_temp_coeff``. Given,
        its walk's τ is at least the record's longest one-way temperature run (a ramp lasts as long as the
        temperature keeps moving; ``info['extrapolated_tau_s']``), and a run that starts d °C outside the
        range starts with (k·d)² more on the residual's variance.
    smooth : bool
        Keep the filter's transitions and covariances and run a Rauch–Tung–Striebel pass backward over
        them: :attr:`NavSolution.smoothed` (bias estimates and σ using the whole run).
    smoother_memory_gb : float
        Above this the smoother's stored matrices (3 × epochs × n² doubles: 5 GB for ten hours of 10 Hz fixes
        with 24 states) go to temporary files instead of memory, removed after the run (``TMPDIR`` chooses
        where; a run that would not fit on that disk either is refused before it starts).
    gyro_bias_rate_coeff : tuple of 3, optional
        Sensitivity of the bias to the temperature *rate* (rad/s per °C/s; the Shupe term a
        temperature-only model leaves): the bias then moves at k·d²T/dt², covered like the
        temperature coefficients, by (k·abs(d²T/dt²))²·τ.
    """

    ekf: EKFConfig = field(default_factory=EKFConfig)
    init_llh: tuple | None = None
    init_v_n: tuple | None = None
    init_rpy: tuple | None = None
    align_s: float = 300.0
    vertical: str = "auto"
    output_interval_s: float = 1.0
    covariance_substeps: int = 1
    gyro_bias_psd: Callable | None = None
    use_filter: bool | None = None
    store_prior: bool = False
    block_s: float = 600.0
    nis_window: int = 60
    gyro_bias_temp_coeff: tuple | None = None
    accel_bias_temp_coeff: tuple | None = None
    temp_coeff_tau_s: float = 600.0
    gyro_sf_misalignment: float | None = None
    accel_sf_misalignment: float | None = None
    rotation_tau_s: float | str = 10.0
    gyro_bias_rate_coeff: tuple | None = None
    smooth: bool = False
    gyro_bias_temp_coeff_extrapolated: tuple | None = None
    smoother_memory_gb: float = 2.0
    align_window_s: tuple | str | None = None
    align_max_rate_dps: float = 0.1
    align_max_accel_mps2: float = 0.1
    init_heading: float | None = None
    engine: str = "compiled"
    rest_first_estimate: bool = True

    def __post_init__(self):
        from insthermal.ekf import ENGINES
        from insthermal.screening import bound_text, is_positive_number

        if not isinstance(self.ekf, EKFConfig):
            raise TypeError(f"`ekf` must be an EKFConfig, got {type(self.ekf).__name__} {self.ekf!r:.60}")
        if not isinstance(self.rest_first_estimate, bool | np.bool_):
            raise TypeError(f"`rest_first_estimate` must be True or False, got {self.rest_first_estimate!r}")
        if self.engine not in ENGINES:
            raise ValueError(f"`engine` must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        for k in ("store_prior", "smooth") + (("use_filter",) if self.use_filter is not None else ()):
            if not isinstance(getattr(self, k), bool | np.bool_):  # 'abc' or nan read as True
                raise TypeError(f"`{k}` must be True or False, got {getattr(self, k)!r}")
        for k in ("covariance_substeps", "nis_window"):
            v = getattr(self, k)
            if not (isinstance(v, int | np.integer) and not isinstance(v, bool) and 1 <= v <= 1_000_000):
                raise ValueError(f"`{k}` must be a whole number 1 … 1e6, got {v!r}")
        tau = np.asarray(self.ekf.gyro_bias_tau_s, dtype=float)
        if isinstance(self.output_interval_s, int | float) and np.any(tau < self.output_interval_s):
            # the propagation steps by up to one output interval: a state that decorrelates within a step is not
            # one (its first-order noise would exceed its own stationary variance)
            raise ValueError(f"`gyro_bias_tau_s` (--gyro-bias-tau-s) = {float(tau.min()):g} s is shorter than the "
                             f"propagation interval ({self.output_interval_s:g} s, --output-interval-s): a bias that "
                             "decorrelates within an epoch is noise (--gyro-arw), not a state")
        if self.vertical not in ("auto", "free", "hold"):
            raise ValueError(f"`vertical` must be 'auto', 'free' or 'hold', got {self.vertical!r}")
        tau = self.rotation_tau_s
        number = isinstance(tau, int | float) and not isinstance(tau, bool) and math.isfinite(tau) and tau > 0
        if not (number or (isinstance(tau, str) and tau == "auto")):
            raise ValueError(f"`rotation_tau_s` must be a positive number of seconds or 'auto', got {tau!r}")
        w = self.align_window_s
        if w is not None and not (w == "auto" or (isinstance(w, tuple | list) and len(w) == 2 and all(
                isinstance(x, int | float) and math.isfinite(x) for x in w) and w[1] > w[0])):
            raise ValueError(f"`align_window_s` must be (start, end) with end > start, or 'auto', got {w!r}")
        if self.init_heading is not None and not (isinstance(self.init_heading, int | float)
                                                  and not isinstance(self.init_heading, bool)
                                                  and math.isfinite(self.init_heading)
                                                  and abs(self.init_heading) <= 2 * math.pi):
            raise ValueError(f"`init_heading` must be an angle in radians (|ψ| ≤ 2π), got {self.init_heading!r}")
        for k in ("align_s", "output_interval_s", "block_s", "temp_coeff_tau_s", "smoother_memory_gb",
                  "align_max_rate_dps", "align_max_accel_mps2"):
            v = getattr(self, k)
            if not is_positive_number(v):  # (True is not 1 s)
                raise ValueError(f"`{k}` must be a positive number, got {v!r}")
        if self.block_s > 1e9:
            raise ValueError(f"`block_s` = {self.block_s!r} s is beyond 1e9 s (31.7 years)")
        for k, (top, unit) in COVERING_TOPS.items():
            v = getattr(self, k)
            if v is not None:
                a = np.asarray(v, dtype=float)
                if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(np.abs(a) > top):
                    raise ValueError(f"`{k}` must be 3 finite numbers of magnitude ≤ {top:g} {unit}, got {v!r}")
        for k in ("gyro_sf_misalignment", "accel_sf_misalignment"):
            m = getattr(self, k)
            if m is not None and not (isinstance(m, int | float) and not isinstance(m, bool) and math.isfinite(m)
                                      and 0 <= m <= 1.0):
                raise ValueError(f"`{k}` must be a number in [0, 1] (a fraction, not ppm), got {m!r}")
        for k in ("temp_coeff_tau_s", "rotation_tau_s"):
            v = getattr(self, k)
            if isinstance(v, int | float) and not WALK_TAU_S[0] <= v <= WALK_TAU_S[1]:
                raise ValueError(f"`{k}` = {v!r} s is outside {bound_text(WALK_TAU_S[0])} … "
                                 f"{bound_text(WALK_TAU_S[1])} s (a millisecond to 31.7 years)")
        for k, n in (("init_llh", 3), ("init_v_n", 3), ("init_rpy", 3)):
            v = getattr(self, k)
            if v is not None:
                a = np.asarray(v, dtype=float)
                if a.shape != (n,) or not np.all(np.isfinite(a)):
                    raise ValueError(f"`{k}` must be {n} finite numbers, got {v!r}")
        if self.init_llh is not None and abs(self.init_llh[0]) >= math.pi / 2:
            raise ValueError(f"`init_llh` latitude must be within ±90° (radians inside), got {self.init_llh[0]!r}")
        from insthermal.screening import check_range

        # radians inside: a longitude of 116 "rad" is degrees given where radians are declared
        if self.init_llh is not None:
            check_range(self.init_llh[1], "longitude_rad", "`init_llh` longitude", deg=True)
            check_range(self.init_llh[2], "height_m", "`init_llh` height")
        if self.init_v_n is not None:
            check_range(float(np.linalg.norm(self.init_v_n)), "speed_mps", "`init_v_n`")
        if self.init_rpy is not None:
            for k, (what, x) in enumerate(zip(("roll_rad", "pitch_rad", "yaw_rad"), self.init_rpy, strict=True)):
                check_range(x, what, f"`init_rpy`[{k}]", deg=True)
