"""Write the notebooks in notebooks/ (no outputs stored). Run: python tools/make_notebooks.py"""

from pathlib import Path

import nbformat as nbf

HERE = Path(__file__).resolve().parent.parent / "notebooks"

FAST = '''import os
# make test runs the notebooks with INSTHERMAL_FAST=1: shorter runs, same steps and checks
FAST = os.environ.get("INSTHERMAL_FAST") == "1"
import numpy as np
import matplotlib
import matplotlib.pyplot as plt
%matplotlib inline
'''

NB1 = [
    ("md", """# 01 — The RBF temperature model: Yang, Xu & Xu (2010) reproduced

A fibre-optic gyro warms up after power-on and its bias follows the temperature. The paper fits, per axis,
a Gaussian RBF network from the (1 s averaged) temperature to the (1 s averaged) gyro output: 1 input,
4 centres evenly spread, normalised input and target; it reports a normalised training MSE below 1e-3 and a
drift reduced more than 10× on a second run. We reproduce that on synthetic warm-ups of a *paper-class* FOG
(`sim.imu.PRESETS['paper']`, an assumption: thermal drift dominating noise, as in the paper's data) whose
thermal truth law is **not** an RBF (IEEE 952 level, rate and gradient terms)."""),
    ("code", FAST + '''
from insthermal import ThermalBiasModel
from insthermal.metrics import allan_deviation, drift_stats, window_average
from insthermal.units import DPH_TO_RPS
from sim.lab import synthetic_record

rate = 20.0 if FAST else 100.0
train = synthetic_record("warmup", 20.0, 7200.0, rate, grade="paper", seed=1)
test = synthetic_record("warmup", 19.0, 7200.0, rate, grade="paper", seed=1001)
model = ThermalBiasModel().fit(train.record)  # paper defaults: uniform, 4 centres, temperature, 1 s
model.train_nmse_'''),
    ("md", "## Normalised input and target (paper Fig. 2) and the training fit (Fig. 3)"),
    ("code", '''X, g, t = model.training_data(train.record)
xn = 2 * (X[:, 0] - model.x_lo_[0]) / (model.x_hi_[0] - model.x_lo_[0]) - 1
pred = model.predict(X[:, 0])
g = g - (g - pred).mean(axis=0)  # the run's own level (turn-on bias) is not the model's business
lo, hi = g.min(axis=0), g.max(axis=0)
yn = 2 * (g - lo) / (hi - lo) - 1  # each axis to [−1, 1], as the paper normalises its targets
pn = 2 * (pred - lo) / (hi - lo) - 1
fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
ax[0].plot(t / 60, xn, "k", label="temperature (normalised)")
for i in range(3):
    ax[0].plot(t / 60, yn[:, i], lw=0.5, label=f"gyro {'xyz'[i]} (normalised)")
ax[0].set_xlabel("time [min]"); ax[0].set_ylim(-1.1, 1.1); ax[0].legend(fontsize=7)
k = 60  # a minute's moving mean of the squared error: the raw 1 s values are a noise band
for i in range(3):
    se = np.convolve((yn[:, i] - pn[:, i]) ** 2, np.ones(k) / k, mode="valid")
    ax[1].plot(t[k - 1:] / 60, se, lw=1.0, label="xyz"[i])
ax[1].set_yscale("log"); ax[1].set_xlabel("time [min]"); ax[1].set_ylabel("squared error, 60 s mean (normalised)")
ax[1].set_title(f"train NMSE {np.round(model.train_nmse_, 5)}"); ax[1].legend();'''),
    ("md", "## Before and after compensation: training run (Fig. 4) and second run at another ambient (Fig. 5)"),
    ("code", '''def before_after(lab, title):
    r = lab.record
    comp = model.compensate(r.gyro, r.temp_c)
    w0 = window_average(r.t_s, r.gyro, 60.0) / DPH_TO_RPS
    w1 = window_average(r.t_s, comp, 60.0) / DPH_TO_RPS
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.2))
    for i in range(3):
        ax[i].plot(w0[:, i] - w0[:, i].mean(), label="before"); ax[i].plot(w1[:, i] - w1[:, i].mean(), label="after")
        ax[i].set_title(f"{title}: gyro {'xyz'[i]}"); ax[i].set_xlabel("minute"); ax[i].set_ylabel("deg/h")
    ax[0].legend()
    b, a = drift_stats(r.t_s, r.gyro, 60.0), drift_stats(r.t_s, comp, 60.0)
    return b["std"] / a["std"]

import warnings
from insthermal import ExtrapolationWarning
with warnings.catch_warnings():
    warnings.simplefilter("ignore", ExtrapolationWarning)
    red_train = before_after(train, "run 1 (fit)")
    red_test = before_after(test, "run 2 (19 °C ambient)")
red_train, red_test'''),
    ("md", """## Orthogonal least squares centre selection (Chen, Cowan & Grant 1991)

Every averaged temperature (thinned to 150 candidates) is a candidate centre; forward selection by the error
reduction ratio stops when 1 − Σ err < ρ. The constant is a forced first regressor."""),
    ("code", '''ols = ThermalBiasModel(method="ols", rho=1e-3).fit(train.record)
for i, net in enumerate(ols.nets_):
    print("xyz"[i], "centres (normalised):", np.round(np.sort(net.centers_[:, 0]), 3), " err:", np.round(net.err_, 4))
with warnings.catch_warnings():
    warnings.simplefilter("ignore", ExtrapolationWarning)
    c = ols.compensate(test.record.gyro, test.record.temp_c)
red_ols = drift_stats(test.record.t_s, test.record.gyro, 60)["std"] / drift_stats(test.record.t_s, c, 60)["std"]
red_ols'''),
    ("md", "## Allan deviation before and after (second run)"),
    ("code", '''r = test.record
with warnings.catch_warnings():
    warnings.simplefilter("ignore", ExtrapolationWarning)
    comp = model.compensate(r.gyro, r.temp_c)
raw_1s, comp_1s = window_average(r.t_s, r.gyro, 1.0), window_average(r.t_s, comp, 1.0)
fig, ax = plt.subplots(figsize=(6, 4))
for i in range(3):
    tau, ad_before = allan_deviation(raw_1s[:, i] / DPH_TO_RPS, 1.0)
    tau, ad_after = allan_deviation(comp_1s[:, i] / DPH_TO_RPS, 1.0)
    ax.loglog(tau, ad_before, "--", color=f"C{i}", label=f"{'xyz'[i]} before")
    ax.loglog(tau, ad_after, color=f"C{i}", label=f"{'xyz'[i]} after")
ax.set_xlabel("τ [s]"); ax.set_ylabel("Allan deviation [deg/h]"); ax.legend(fontsize=7); ax.grid(alpha=0.3);'''),
    ("md", "The paper's claims, asserted:"),
    ("code", '''assert np.all(model.train_nmse_ < 1e-3), model.train_nmse_
assert np.all(red_test >= 10.0), red_test
assert np.all(red_ols >= 10.0) and max(n.centers_.shape[0] for n in ols.nets_) <= 12
print("train NMSE", model.train_nmse_, "second-run reduction", red_test.round(1))'''),
]

NB2 = [
    ("md", """# 02 — The residual-bias EKF: what a filter can and cannot see

A closed-loop 15-state error-state EKF (position, velocity, attitude, residual gyro bias, accelerometer
bias) corrects a strapdown INS. With the vehicle parked, zero-velocity updates make the tilts and the
**north** and (slowly) **vertical** gyro biases observable; an **east** gyro bias is indistinguishable from a
heading error: the heading settles at ε_E / (Ω_ie cos L) — 2.98′ for 0.01 °/h at 40°. Turns and
accelerations with position fixes make heading and all three biases observable. That is why the RBF prior
matters: on a stationary vehicle, no filter can remove an east-axis thermal drift."""),
    ("code", FAST + '''
from insthermal.ekf import EKFConfig
from insthermal.units import ARCMIN, DPH_TO_RPS, UG_TO_MPS2
from sim import trajectory as tj
from sim.closedloop import run_closed_loop
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal

dur = 3600.0 if FAST else 7200.0
tr = tj.static(dur, 10 if FAST else 20, 40.0)
sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
imu = ImuErrorModel(get_preset("navigation"), seed=0, noise=False, thermal=False, gyro_bias_dph=(0.01,) * 3)
cfg = EKFConfig(gyro_arw=1e-8, accel_vrw=1e-6, gyro_bias_sigma=(0.02 * DPH_TO_RPS,) * 3,
                gyro_bias_tau_s=(np.inf,) * 3, gyro_bias_rw=(1e-20,) * 3,
                accel_bias_sigma=(50 * UG_TO_MPS2,) * 3, att_sigma_rad=(1e-4, 1e-4, 1e-2))
st = run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "zupt", 1.0, 0.001)
fig, ax = plt.subplots(1, 2, figsize=(12, 3.8))
for i in range(3):
    ax[0].plot(st.t_s / 60, st.gyro_bias_err[:, i] / DPH_TO_RPS, label=f"{'xyz'[i]} ({'NED'[i]}), band ±1σ")
    ax[0].fill_between(st.t_s / 60, -st.sigma[:, 9 + i] / DPH_TO_RPS, st.sigma[:, 9 + i] / DPH_TO_RPS, alpha=0.15)
ax[0].set_ylabel("bias error [deg/h]"); ax[0].set_xlabel("time [min]"); ax[0].legend()
ax[0].set_title("parked, ZUPT: gyro bias error per axis (body = N, E, D here)", fontsize=10)
ax[1].set_title("heading error: it settles at ε_E / (Ω cos L) (dashed)", fontsize=10)
ax[1].plot(st.t_s / 60, st.att_err[:, 2] / ARCMIN); ax[1].axhline(-0.01 / 11.52 * 180 / np.pi * 60, ls="--", c="k")
ax[1].set_ylabel("heading error [arcmin]"); ax[1].set_xlabel("time [min]");'''),
    ("md", "## Manoeuvring with position fixes: everything converges"),
    ("code", '''dur2 = 1800.0 if FAST else 3600.0
trm = tj.manoeuvre(tj.LAND_VEHICLE, dur2, 20, 40.0, heading_deg=30)
sol2 = simulate_thermal(ThermalProfile("constant", 20.0), dur2)
imu2 = ImuErrorModel(get_preset("tactical"), seed=0, noise=False, thermal=False, gyro_bias_dph=(1.0, -1.0, 1.0),
                     accel_bias_ug=(200, -200, 300))
cfg2 = EKFConfig(gyro_arw=1e-6, accel_vrw=1e-5, gyro_bias_sigma=(2 * DPH_TO_RPS,) * 3, gyro_bias_tau_s=(np.inf,) * 3,
                 gyro_bias_rw=(1e-22,) * 3, accel_bias_sigma=(500 * UG_TO_MPS2,) * 3,
                 att_sigma_rad=(1e-3, 1e-3, 2e-2), vel_sigma_mps=0.1)
mv = run_closed_loop(trm, imu2, sol2, sensor_reading(sol2), None, cfg2, "position", 1.0, 0.5,
                     init_att_err_rad=(0.0, 0.0, 0.01))
fig, ax = plt.subplots(1, 2, figsize=(12, 3.8))
for i in range(3):
    ax[0].semilogy(mv.t_s / 60, np.abs(mv.gyro_bias_err[:, i]) / DPH_TO_RPS, label="xyz"[i])
ax[0].set_ylabel("|bias error| [deg/h]"); ax[0].legend(); ax[0].set_xlabel("time [min]")
ax[1].semilogy(mv.t_s / 60, np.abs(mv.att_err[:, 2]) / ARCMIN); ax[1].set_ylabel("|heading error| [arcmin]")
ax[1].set_xlabel("time [min]");'''),
    ("code", '''eps = 0.01 * DPH_TO_RPS
assert abs(st.gyro_bias_err[-1, 0]) < 0.05 * eps        # north: observable
assert abs(st.gyro_bias_err[-1, 1]) > 0.9 * eps         # east: not observable
assert abs(abs(st.att_err[-1, 2]) / ARCMIN - 2.98) < 0.3  # heading at ε_E / (Ω cos L)
assert np.all(np.abs(mv.gyro_bias_err[-1]) < 0.05 * DPH_TO_RPS)
assert abs(mv.att_err[-1, 2]) < 2 * ARCMIN
print("stationary: heading", st.att_err[-1, 2] / ARCMIN, "arcmin; manoeuvre: bias errors",
      mv.gyro_bias_err[-1] / DPH_TO_RPS, "deg/h")'''),
]

NB3 = [
    ("md", """# 03 — End to end: strapdown INS through a warm-up, four ways

The default scenario of `insthermal demo` (`sim/scenarios/static_warmup_zupt.toml`): a navigation-grade FOG
INS powered up on a parked vehicle, ZUPT-aided; the RBF model was fitted on a bench warm-up of the same
unit at 20 °C, the run is at 21 °C. Variants on the same sensor record: `none`, `rbf`, `ekf`, `rbf+ekf`."""),
    ("code", FAST + '''
from insthermal import plots
from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario

scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml")
if FAST:
    scn = scn.shortened(imu_rate_hz=20)
res = run_scenario(scn)
s = res.summary()
for v in s["variants"]:
    a = s[v]["attitude_error_deg"]
    print(f"{v:<10}", "  ".join(f"{k} rms {60 * a[k]['rms']:.3f}′" for k in ("roll", "pitch", "yaw")))
print("RBF drift reduction:", {k: round(x, 1) for k, x in s["rbf"]["drift_reduction"].items()})'''),
    ("code", '''# plots return matplotlib Figures (no pyplot state): a cell shows the Figure it ends with
filt = {k: v.solution for k, v in res.variants.items() if v.solution is not None and v.solution.info["filter"]}
plots.attitude_errors({k: (v.t_s, v.att_err_deg) for k, v in res.variants.items()},
                      sigma={k: np.degrees(sol.sigma_rpy()) for k, sol in filt.items()})'''),
    ("code", '''v0 = res.variants["rbf+ekf"]
plots.bias_tracking(v0.t_s, v0.gyro_bias_true_dph, {k: v.gyro_bias_est_dph for k, v in res.variants.items()
                                                     if k != "none"})'''),
    ("md", """The same run as the navigator sees it: the `rbf+ekf` solution with its ±3σ bands and the NIS of
every ZUPT against its 95 % χ² band (`insthermal navigate` writes this figure for any record)."""),
    ("code", '''plots.navigation_solution(res.variants["rbf+ekf"].solution)'''),
    ("md", """**Why `ekf` alone loses on yaw.** With the vehicle parked, the east gyro drift looks exactly like a
heading error (the filter's heading settles where ε_E is balanced by the earth-rate projection) and the
vertical bias is only slowly observable; the filter cannot remove the thermal drift of either. The RBF
prediction removes it deterministically, and the filter takes only what is left. Free inertial with a
perfect initial heading (`none`, `rbf`) does not gyrocompass at all: over short runs its heading error grows
only with ε_D·t (and an east bias only tilts it, Schuler), so with a good thermal model `rbf` alone is
already close to `rbf+ekf` in yaw — the filter's gain is in roll and pitch, and in runs long enough for the
free inertial errors to grow."""),
    ("md", """## A thermal-chamber cycle: the coil's lag, and the temperature-rate input

Through ramps and soaks the sensor on the housing leads the fibre coil by minutes. The scenario's fit measures that
lag on held-out data (`fit --temp-lag-s auto`) and the networks take the lagged temperature; what is then left is
the rate (Shupe) and gradient terms, which the temperature-rate input takes where they do not cancel (here on x)."""),
    ("code", '''ch = load_scenario(SCENARIO_DIR / "thermal_chamber.toml")
if FAST:
    ch = ch.shortened(duration_s=7200.0, calibration_s=14400.0, imu_rate_hz=10)
rc = run_scenario(ch)
sc = rc.summary()
print("the fit's lag of the input temperature:", round(rc.rbf["model"].temp_lag_s, 1), "s")
print("temperature only:", {k: round(x, 1) for k, x in sc["rbf"]["drift_reduction"].items()})
print("temperature + rate:", {k: round(x, 1) for k, x in sc["rbf"]["rate_input"]["drift_reduction"].items()})
th = rc.thermal
plots.temperature_profile(th["t_s"], {"ambient": th["ambient_c"], "coil": th["coil_c"], "sensor": th["sensor_c"]})'''),
    ("code", '''yaw = {v: s[v]["attitude_error_deg"]["yaw"]["rms"] for v in s["variants"]}
assert min(s["rbf"]["drift_reduction"].values()) >= 10.0
assert yaw["rbf"] < yaw["none"] and 2 * yaw["rbf+ekf"] <= yaw["ekf"]
rate_red, temp_red = sc["rbf"]["rate_input"]["drift_reduction"], sc["rbf"]["drift_reduction"]
assert 200.0 < rc.rbf["model"].temp_lag_s < 600.0  # the coil's 400 s behind the housing, less the sensor's 40 s
assert temp_red["y"] >= 10.0 and temp_red["z"] >= 10.0 and rate_red["x"] > 3 * temp_red["x"]
print("yaw RMS [arcmin]:", {k: round(60 * x, 2) for k, x in yaw.items()})'''),
]


NB4 = [
    ("md", """# 04 — Beyond the bench: the filter recalibrates the thermal model

The bench model was fitted on a warm-up at 20 °C. The vehicle runs at 25 °C: the map from sensor temperature
to bias has moved (housing-mounted sensor, coil lag, rate term), and the bench model removes only a third of
the drift. A field run with GNSS position and velocity makes the residual biases observable; smoothed
backward in time (Rauch–Tung–Striebel over the closed-loop filter's own transitions) they become calibration
samples weighted by their σ, and the bench model is their prior. An axis the run did not observe keeps the
bench model. Then the test run (another seed, the same ambient) is compensated with the recalibrated model."""),
    ("code", FAST + '''
import warnings
warnings.simplefilter("ignore")
from insthermal import plots
from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario, with_overrides

base = load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml").shortened(imu_rate_hz=10 if FAST else 20)
if FAST:
    # the field run's hour at 10 Hz (half an hour learnt x 1.9× the bench's reduction, short of the 2× checked)
    base = base.shortened(calibration_s=3600.0)
bench_run = run_scenario(with_overrides(base, ["thermal.ambient_c=25.0"]))
field_run = run_scenario(with_overrides(base, ["thermal.ambient_c=25.0", "calibration.field_runs=1"]))
sb, sf = bench_run.summary(), field_run.summary()
for label, sm in (("bench model", sb), ("after one field run", sf)):
    print(f"thermal drift reduction on the test run, {label:<20}",
          {k: round(v, 1) for k, v in sm["rbf"]["drift_reduction"].items()})
for v in ("rbf", "rbf+ekf"):
    a, b = sb[v]["attitude_error_deg"], sf[v]["attitude_error_deg"]
    print(f"{v:<8} attitude RMS [arcmin] bench", [round(60 * a[x]["rms"], 3) for x in ("roll", "pitch", "yaw")],
          "recalibrated", [round(60 * b[x]["rms"], 3) for x in ("roll", "pitch", "yaw")])'''),
    ("md", "## The bias–temperature map before and after\n\nThe same calibration samples (the 20 °C bench run); "
           "the recalibrated curve has moved towards what the field run at 25 °C saw."),
    ("code", '''bench = field_run.rbf["bench_model"]
recal = field_run.rbf["model"]
for ax, r in recal.report["axes"].items():
    print(ax, "updated" if r["recalibrated"] else "kept", "—", r["why"])
plots.bias_temperature_map(recal, [bench_run.records["calibration"].record], compare=bench,
                           compare_label="before: the bench model (20 °C)",
                           title="before and after: recalibrated on one field run at 25 °C (samples: the 20 °C "
                                 "bench run)")'''),
    ("md", "## What it buys in navigation\n\nThe `rbf+ekf` attitude errors on the test run at 25 °C with the bench "
           "model and with the recalibrated one, each with the filter's ±3σ bands."),
    ("code", '''vb, vf = bench_run.variants["rbf+ekf"], field_run.variants["rbf+ekf"]
plots.attitude_errors({"bench model": (vb.t_s, vb.att_err_deg), "recalibrated": (vf.t_s, vf.att_err_deg)},
                      sigma={"bench model": np.degrees(vb.solution.sigma_rpy()),
                             "recalibrated": np.degrees(vf.solution.sigma_rpy())},
                      title="rbf+ekf attitude errors at 25 °C: bench model against recalibrated (bands ±3σ)")'''),
    ("code", '''red_b = np.array(list(sb["rbf"]["drift_reduction"].values()))
red_f = np.array(list(sf["rbf"]["drift_reduction"].values()))
assert np.all(red_f >= 0.95 * red_b) and np.all(red_f[:2] >= 2 * red_b[:2])
print("provenance:", recal.report["recalibration"]["field_runs"][0])'''),
]


def build(cells, name):
    nb = nbf.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = [nbf.v4.new_markdown_cell(src) if kind == "md" else nbf.v4.new_code_cell(src) for kind, src in cells]
    HERE.mkdir(exist_ok=True)
    nbf.write(nb, HERE / name)


if __name__ == "__main__":
    build(NB1, "01_rbf_temperature_model.ipynb")
    build(NB2, "02_residual_bias_ekf.ipynb")
    build(NB3, "03_end_to_end_strapdown.ipynb")
    build(NB4, "04_field_recalibration.ipynb")
