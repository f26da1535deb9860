"""Regenerate the README's figures (docs/img/*.png) from seeded runs: ``make figures``.

- ``bias_temperature.png``: the paper unit's bias against temperature with the fitted network;
- ``attitude_errors.png``: the land vehicle with GNSS, four variants, ±3σ of the filter;
- ``drift.png``: the second warm-up's drift before and after compensation (60 s averages).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from insthermal import plots  # noqa: E402
from insthermal.units import DPH_TO_RPS  # noqa: E402
from sim.paper import reproduce_paper  # noqa: E402
from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario  # noqa: E402


def main(out=ROOT / "docs" / "img"):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    res = reproduce_paper(seed=1)
    plots.bias_temperature_map(res["model"], [res["train"].record], out / "bias_temperature.png",
                               title="paper unit: bias against temperature, 1 s averages, fitted RBF network")
    te = res["test"].record
    plots.drift_before_after(te.t_s, te.gyro / DPH_TO_RPS, res["compensated"] / DPH_TO_RPS, 60.0, out / "drift.png",
                             title="second warm-up (19 °C): 60 s averages before and after W = ω − f(T)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sr = run_scenario(load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml"))
    filt = {k: v.solution for k, v in sr.variants.items() if v.solution is not None and v.solution.info["filter"]}
    plots.attitude_errors({k: (v.t_s, v.att_err_deg) for k, v in sr.variants.items()}, out / "attitude_errors.png",
                          title="land vehicle, GNSS position + velocity, navigation grade, seed 3 (bands ±3σ)",
                          sigma={k: np.degrees(s.sigma_rpy()) for k, s in filt.items()})
    print(f"wrote {out}/bias_temperature.png, drift.png, attitude_errors.png")


if __name__ == "__main__":
    main()
