"""FOG + accelerometer error model with a thermal truth law that is not an RBF.

Gyro (per axis, rad/s)::

    ω̃ = (I + S(T) + M) ω + b_turn-on + b_thermal + b_GM + b_RRW + b_added + ARW noise
    b_thermal = k1·ΔT + k2·ΔT² + k_r·dT/dt + k_g·∇T            (IEEE Std 952 terms)

with ΔT = T_coil − T_ref, dT/dt the coil temperature rate (°C/min in the
coefficients), ∇T = T_housing − T_coil. The rate and gradient (Shupe) terms make
the bias depend on the *history* of the temperature, so a temperature-only model
fitted on one run leaves a residual on another. Accelerometers: turn-on bias,
thermal coefficient, Gauss–Markov instability, VRW, scale factor.

Reference values (navigation grade: HG9900 class; tactical: HG1700 / KVH class; the accelerometer VRW of
navigation grade as gnss-ins-sim's 'high' unit): navigation grade — gyro BI 0.005 °/h, ARW
0.002 °/√h, SF 5 ppm, accel bias 25 µg, VRW 2.5e-5 m/s/√h; tactical — BI 0.5 °/h,
ARW 0.0667 °/√h, SF 500 ppm, accel 1 mg, VRW 0.02 m/s/√h. The thermal
coefficients, scale-factor temperature coefficients and correlation times are
ASSUMPTIONS, chosen so that a warm-up drifts by tens of times the bias instability.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy.signal import lfilter

from insthermal.units import ARW_DPSH_TO_RPSS, DPH_TO_RPS, UG_TO_MPS2, VRW_MPSSH_TO_MPSS

__all__ = ["ImuSpec", "PRESETS", "CONSUMER", "get_preset", "ImuErrorModel", "ImuErrorTruth", "datasheet"]

_V3 = lambda *a: tuple(float(x) for x in a)


@dataclass(frozen=True)
class ImuSpec:
    """IMU error specification (1σ values for random constants).

    All ``*_dph``, ``*_ug``, ``*_ppm`` fields are edge units converted on use.
    """

    name: str
    gyro_turn_on_dph: float
    gyro_bi_dph: float
    gyro_bi_tau_s: float
    gyro_arw_dpsh: float
    gyro_rrw_dphsh: float
    gyro_sf_ppm: float
    gyro_sf_tc_ppm_per_c: float
    gyro_misalign_urad: float
    gyro_k1_dph_per_c: tuple
    gyro_k2_dph_per_c2: tuple
    gyro_kr_dph_per_cpm: tuple
    gyro_kg_dph_per_c: tuple
    accel_turn_on_ug: float
    accel_bi_ug: float
    accel_bi_tau_s: float
    accel_vrw_mpsph: float
    accel_sf_ppm: float
    accel_tc_ug_per_c: tuple
    t_ref_c: float = 25.0


PRESETS = {
    "navigation": ImuSpec(
        name="navigation", gyro_turn_on_dph=0.01, gyro_bi_dph=0.005, gyro_bi_tau_s=600.0,
        gyro_arw_dpsh=0.002, gyro_rrw_dphsh=0.0, gyro_sf_ppm=5.0, gyro_sf_tc_ppm_per_c=0.2,
        gyro_misalign_urad=20.0,
        # ASSUMPTION: 0.3–0.8 °/h peak-to-peak over an 18 °C warm-up, i.e. 60–160× the bias instability
        # (an uncompensated unit: the drift a thermal model is there to remove)
        gyro_k1_dph_per_c=_V3(0.032, -0.028, 0.040), gyro_k2_dph_per_c2=_V3(-6e-4, -3e-4, 4e-4),
        gyro_kr_dph_per_cpm=_V3(0.10, -0.07, 0.08), gyro_kg_dph_per_c=_V3(0.016, 0.012, -0.02),
        accel_turn_on_ug=25.0, accel_bi_ug=5.0, accel_bi_tau_s=600.0, accel_vrw_mpsph=2.5e-5,
        accel_sf_ppm=10.0, accel_tc_ug_per_c=_V3(1.0, -1.0, 1.5),
    ),
    "tactical": ImuSpec(
        name="tactical", gyro_turn_on_dph=1.0, gyro_bi_dph=0.5, gyro_bi_tau_s=300.0,
        gyro_arw_dpsh=0.0667, gyro_rrw_dphsh=0.0, gyro_sf_ppm=500.0, gyro_sf_tc_ppm_per_c=5.0,
        gyro_misalign_urad=200.0,
        # ASSUMPTION: ~9 °/h over the warm-up, ~18× the bias instability
        gyro_k1_dph_per_c=_V3(0.5, -0.4, 0.6), gyro_k2_dph_per_c2=_V3(-0.01, 0.012, 0.006),
        gyro_kr_dph_per_cpm=_V3(1.8, -1.2, 1.5), gyro_kg_dph_per_c=_V3(0.25, 0.2, -0.3),
        accel_turn_on_ug=1000.0, accel_bi_ug=50.0, accel_bi_tau_s=300.0, accel_vrw_mpsph=0.02,
        accel_sf_ppm=300.0, accel_tc_ug_per_c=_V3(30.0, -25.0, 40.0),
    ),
    # ASSUMPTION: a "paper-class" FOG whose warm-up drift dominates everything else, as in the data of
    # Yang, Xu & Xu (2010): ~7 °/h of thermal drift (≈140× its bias instability) with low white noise.
    # The paper's normalised training MSE < 1e-3 at 1 s averaging needs drift ≫ the 1 s noise.
    "paper": ImuSpec(
        name="paper", gyro_turn_on_dph=0.5, gyro_bi_dph=0.03, gyro_bi_tau_s=600.0,
        gyro_arw_dpsh=0.001, gyro_rrw_dphsh=0.0, gyro_sf_ppm=50.0, gyro_sf_tc_ppm_per_c=1.0,
        gyro_misalign_urad=50.0,
        gyro_k1_dph_per_c=_V3(0.40, -0.30, 0.50), gyro_k2_dph_per_c2=_V3(-0.008, 0.006, 0.005),
        gyro_kr_dph_per_cpm=_V3(0.3, -0.2, 0.25), gyro_kg_dph_per_c=_V3(0.05, 0.04, -0.06),
        accel_turn_on_ug=100.0, accel_bi_ug=10.0, accel_bi_tau_s=600.0, accel_vrw_mpsph=0.002,
        accel_sf_ppm=50.0, accel_tc_ug_per_c=_V3(5.0, -5.0, 8.0),
    ),
}

CONSUMER = ImuSpec(
    name="consumer", gyro_turn_on_dph=36000.0, gyro_bi_dph=15.0, gyro_bi_tau_s=100.0, gyro_arw_dpsh=0.3,
    gyro_rrw_dphsh=0.0, gyro_sf_ppm=15000.0, gyro_sf_tc_ppm_per_c=0.0, gyro_misalign_urad=10000.0,
    gyro_k1_dph_per_c=_V3(0.0, 0.0, 0.0), gyro_k2_dph_per_c2=_V3(0.0, 0.0, 0.0), gyro_kr_dph_per_cpm=_V3(0.0, 0.0, 0.0),
    gyro_kg_dph_per_c=_V3(0.0, 0.0, 0.0), accel_turn_on_ug=40000.0, accel_bi_ug=100.0, accel_bi_tau_s=100.0,
    accel_vrw_mpsph=0.235, accel_sf_ppm=15000.0, accel_tc_ug_per_c=_V3(0.0, 0.0, 0.0),
)
"""A consumer-class MEMS unit with the shipped ``consumer-mems`` datasheet's noise, biases, scale factors and
gyro misalignment (the accelerometer misalignment is not simulated) and no thermal law: the world of the real-log
tests and ``benchmarks/mems_consistency.py``. Not a scenario grade (its datasheet would refuse a thermal fit)."""


def get_preset(name: str) -> ImuSpec:
    """Preset by name ('navigation' or 'tactical')."""
    if name not in PRESETS:
        raise ValueError(f"unknown IMU grade {name!r}; expected one of {', '.join(PRESETS)}")
    return PRESETS[name]


# the temperature excursion from t_ref over which a datasheet bounds the bias temperature sensitivity
DATASHEET_EXCURSION_C = 40.0


def datasheet(spec: ImuSpec, name=None, description=None, noise=True, thermal=True):
    """What a datasheet of this simulated unit says: its specification without the truth-only terms.

    The noise, instability, turn-on bias, scale factor and misalignment carry over; the thermal law (k1, k2, the
    Shupe and gradient terms, per axis) becomes one bound of the bias temperature sensitivity, max over the axes of
    abs(k1) + 2·abs(k2)·40 °C (the slope at 40 °C from t_ref), and the accelerometer's coefficients their largest
    magnitude. The shipped ``navigation-fog`` and ``tactical-fog`` are the datasheets of the ``navigation`` and
    ``tactical`` presets (a test checks it). A world without noise (``noise=False``) or without a thermal law
    (``thermal=False``) has a datasheet that says so (noise at a token floor, no temperature sensitivity).

    Returns
    -------
    insthermal.imuspec.ImuSpecification
    """
    from insthermal.imuspec import ImuSpecification

    k1 = np.abs(np.asarray(spec.gyro_k1_dph_per_c, dtype=float))
    k2 = np.abs(np.asarray(spec.gyro_k2_dph_per_c2, dtype=float))
    n = 1.0 if noise else 0.0
    th = 1.0 if thermal else 0.0
    return ImuSpecification(
        name=name or f"{spec.name}-datasheet",
        description=description or f"the datasheet of the simulated '{spec.name}' unit",
        gyro_arw_dpsh=max(n * spec.gyro_arw_dpsh, 1e-5), gyro_bias_instability_dph=n * spec.gyro_bi_dph,
        gyro_bias_instability_tau_s=spec.gyro_bi_tau_s, gyro_turn_on_bias_dph=n * spec.gyro_turn_on_dph,
        gyro_rrw_dphsh=n * spec.gyro_rrw_dphsh, gyro_scale_factor_ppm=n * spec.gyro_sf_ppm,
        gyro_misalignment_urad=n * spec.gyro_misalign_urad,
        gyro_bias_temp_coeff_dph_per_c=th * float(np.round(np.max(k1 + 2 * k2 * DATASHEET_EXCURSION_C), 9)),
        accel_vrw_mpsph=max(n * spec.accel_vrw_mpsph, 1e-5), accel_bias_instability_ug=n * spec.accel_bi_ug,
        accel_bias_instability_tau_s=spec.accel_bi_tau_s, accel_turn_on_bias_ug=n * spec.accel_turn_on_ug,
        accel_scale_factor_ppm=n * spec.accel_sf_ppm,
        accel_bias_temp_coeff_ug_per_c=th * float(np.max(np.abs(spec.accel_tc_ug_per_c))),
        source=f"sim.imu.datasheet({spec.name!r})")


@dataclass(frozen=True)
class ImuErrorTruth:
    """Truth of the error terms over one chunk (SI).

    Attributes
    ----------
    gyro_bias : ndarray, shape (N, 3)
        Total additive gyro bias (turn-on + thermal + GM + RRW + added), rad/s.
    gyro_thermal : ndarray, shape (N, 3)
        Thermal part alone, rad/s.
    accel_bias : ndarray, shape (N, 3)
        Total additive accelerometer bias, m/s².
    gyro_instability : ndarray, shape (N, 3)
        Gauss–Markov bias instability plus rate random walk, rad/s.
    gyro_scale_factor : ndarray, shape (N, 3)
        Scale-factor error (constant + thermal), dimensionless. The turn-on biases,
        misalignment and accelerometer scale factor are constants: :attr:`ImuErrorModel.constants`.
    accel_thermal : ndarray, shape (N, 3)
        Thermal part of the accelerometer bias, m/s².
    """

    gyro_bias: np.ndarray
    gyro_thermal: np.ndarray
    accel_bias: np.ndarray
    gyro_instability: np.ndarray = None
    gyro_scale_factor: np.ndarray = None
    accel_thermal: np.ndarray = None

    def __post_init__(self):
        for k in ("gyro_bias", "gyro_thermal", "accel_bias", "gyro_instability", "gyro_scale_factor",
                  "accel_thermal"):
            if getattr(self, k) is None:
                continue
            a = getattr(self, k)
            if a.shape != self.gyro_bias.shape or a.ndim != 2 or a.shape[1] != 3:
                raise ValueError(f"`{k}` must have shape (N, 3), got {a.shape}")


@dataclass
class ImuErrorModel:
    """Stateful error generator: call :meth:`corrupt` on consecutive chunks.

    Parameters
    ----------
    spec : ImuSpec
    seed : int
        Fixes every random draw (constants and noise streams are independent children).
    noise : bool
        All random errors (turn-on biases, scale factors, misalignment, GM, ARW, RRW, VRW).
    thermal : bool
        Thermal bias and scale-factor terms.
    gyro_bias_dph, accel_bias_ug : sequence of 3 floats
        Added deterministic constants.
    gyro_sf_ppm : sequence of 3 floats
        Added deterministic gyro scale-factor errors, ppm.
    """

    spec: ImuSpec
    seed: int = 0
    noise: bool = True
    thermal: bool = True
    gyro_bias_dph: tuple = (0.0, 0.0, 0.0)
    accel_bias_ug: tuple = (0.0, 0.0, 0.0)
    gyro_sf_ppm: tuple = (0.0, 0.0, 0.0)
    _state: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        for k in ("gyro_bias_dph", "accel_bias_ug", "gyro_sf_ppm"):
            v = np.asarray(getattr(self, k), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"`{k}` must be 3 finite numbers, got {getattr(self, k)!r}")
        ss = np.random.SeedSequence(int(self.seed))
        const_rng, *streams = [np.random.default_rng(s) for s in ss.spawn(7)]
        s = self.spec
        on = 1.0 if self.noise else 0.0
        st = self._state
        st["rng"] = dict(zip(("g_gm", "g_arw", "g_rrw", "a_gm", "a_vrw", "spare"), streams, strict=True))
        st["g_turn_on"] = on * s.gyro_turn_on_dph * DPH_TO_RPS * const_rng.standard_normal(3)
        st["g_sf"] = on * s.gyro_sf_ppm * 1e-6 * const_rng.standard_normal(3) + 1e-6 * np.asarray(self.gyro_sf_ppm)
        mis = on * s.gyro_misalign_urad * 1e-6 * const_rng.standard_normal(6)
        st["g_M"] = np.array([[0, mis[0], mis[1]], [mis[2], 0, mis[3]], [mis[4], mis[5], 0]])
        st["a_turn_on"] = on * s.accel_turn_on_ug * UG_TO_MPS2 * const_rng.standard_normal(3)
        st["a_sf"] = on * s.accel_sf_ppm * 1e-6 * const_rng.standard_normal(3)
        st["g_gm_zi"] = on * s.gyro_bi_dph * DPH_TO_RPS * const_rng.standard_normal(3)
        st["a_gm_zi"] = on * s.accel_bi_ug * UG_TO_MPS2 * const_rng.standard_normal(3)
        st["g_rrw"] = np.zeros(3)

    def with_options(self, **kw):
        """A fresh model (same seed) with some options changed."""
        return replace(self, _state={}, **kw)

    @property
    def constants(self):
        """Random constants drawn at construction (SI): turn-on biases, scale factors, misalignment."""
        st = self._state
        return {k: st[k].copy() for k in ("g_turn_on", "g_sf", "g_M", "a_turn_on", "a_sf")}

    def thermal_gyro_bias(self, coil_c, coil_rate_cps, gradient_c):
        """Thermal gyro bias truth law (rad/s), shape (N, 3), for (N,) thermal inputs."""
        s = self.spec
        dT = (np.asarray(coil_c) - s.t_ref_c)[:, None]
        rate_cpm = 60.0 * np.asarray(coil_rate_cps)[:, None]
        grad = np.asarray(gradient_c)[:, None]
        b_dph = (np.asarray(s.gyro_k1_dph_per_c) * dT + np.asarray(s.gyro_k2_dph_per_c2) * dT**2
                 + np.asarray(s.gyro_kr_dph_per_cpm) * rate_cpm + np.asarray(s.gyro_kg_dph_per_c) * grad)
        return b_dph * DPH_TO_RPS

    def _gm(self, key_rng, key_zi, sigma, tau, dt, n):
        if sigma == 0 or not self.noise:
            return np.zeros((n, 3))
        a = np.exp(-dt / tau)
        w = self._state["rng"][key_rng].standard_normal((n, 3)) * sigma * np.sqrt(1 - a * a)
        zi = self._state[key_zi]
        # b_k = a b_{k-1} + w_k with the chunk's start state carried in zi
        out, zf = lfilter([1.0], [1.0, -a], w, axis=0, zi=(a * zi)[None, :])
        self._state[key_zi] = out[-1]
        return out

    def corrupt(self, dtheta, dv, dt, thermal_inputs=None):
        """Measured increments from ideal ones over one chunk.

        Parameters
        ----------
        dtheta, dv : ndarray, shape (N, 3)
            Ideal angle (rad) and velocity (m/s) increments over each IMU interval.
        dt : float
            IMU interval, s.
        thermal_inputs : dict of (N,) arrays, optional
            ``coil_c``, ``coil_rate_cps``, ``gradient_c`` at the IMU samples
            (:meth:`sim.thermal.ThermalSolution.at`). Required when ``thermal``.

        Returns
        -------
        dtheta_meas, dv_meas : ndarray, shape (N, 3)
        truth : ImuErrorTruth
        """
        dtheta = np.asarray(dtheta, dtype=float)
        dv = np.asarray(dv, dtype=float)
        n = dtheta.shape[0]
        if dtheta.shape != (n, 3) or dv.shape != (n, 3):
            raise ValueError(f"`dtheta` and `dv` must have shape (N, 3), got {dtheta.shape} and {dv.shape}")
        if not (np.all(np.isfinite(dtheta)) and np.all(np.isfinite(dv))):
            raise ValueError("`dtheta`/`dv` contain non-finite values")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"`dt` must be positive, got {dt!r}")
        s, st = self.spec, self._state
        sf_g = np.broadcast_to(st["g_sf"], (n, 3)).copy()
        g_th = np.zeros((n, 3))
        a_th = np.zeros((n, 3))
        if self.thermal:
            if thermal_inputs is None:
                raise ValueError("`thermal_inputs` are required when thermal errors are on")
            ti = thermal_inputs
            # a replayed record brings its own measured thermal bias instead of the truth law
            g_th = (np.asarray(ti["gyro_thermal_rps"], dtype=float) if "gyro_thermal_rps" in ti
                    else self.thermal_gyro_bias(ti["coil_c"], ti["coil_rate_cps"], ti["gradient_c"]))
            dT = (np.asarray(ti["coil_c"]) - s.t_ref_c)[:, None]
            sf_g += s.gyro_sf_tc_ppm_per_c * 1e-6 * dT
            a_th = np.asarray(s.accel_tc_ug_per_c) * UG_TO_MPS2 * dT
        gm_g = self._gm("g_gm", "g_gm_zi", s.gyro_bi_dph * DPH_TO_RPS, s.gyro_bi_tau_s, dt, n)
        gm_a = self._gm("a_gm", "a_gm_zi", s.accel_bi_ug * UG_TO_MPS2, s.accel_bi_tau_s, dt, n)
        rrw = np.zeros((n, 3))
        if self.noise and s.gyro_rrw_dphsh > 0:
            k = s.gyro_rrw_dphsh * DPH_TO_RPS / 60.0 * np.sqrt(dt)
            rrw = st["g_rrw"] + np.cumsum(k * st["rng"]["g_rrw"].standard_normal((n, 3)), axis=0)
            st["g_rrw"] = rrw[-1]
        b_g = st["g_turn_on"] + g_th + gm_g + rrw + np.asarray(self.gyro_bias_dph) * DPH_TO_RPS
        b_a = st["a_turn_on"] + a_th + gm_a + np.asarray(self.accel_bias_ug) * UG_TO_MPS2
        dth = dtheta * (1.0 + sf_g) + dtheta @ st["g_M"].T + b_g * dt
        dvm = dv * (1.0 + st["a_sf"]) + b_a * dt
        if self.noise:
            dth += s.gyro_arw_dpsh * ARW_DPSH_TO_RPSS * np.sqrt(dt) * st["rng"]["g_arw"].standard_normal((n, 3))
            dvm += s.accel_vrw_mpsph * VRW_MPSSH_TO_MPSS * np.sqrt(dt) * st["rng"]["a_vrw"].standard_normal((n, 3))
        return dth, dvm, ImuErrorTruth(gyro_bias=b_g, gyro_thermal=g_th, accel_bias=b_a, gyro_instability=gm_g + rrw,
                                       gyro_scale_factor=sf_g, accel_thermal=a_th)
