"""How much the "fraction of epochs with the 20-seed ANEES under its bound" criterion moves between seed batches
(issue #20), for a filter that is exactly consistent and for the navigator.

The criterion of #20 counts the epochs at which the ANEES of 20 seeds (3 degrees of freedom each) lies under the
upper 97.5 % point of χ²(60)/20 (one-sided) or inside the two-sided 95 % band, and asks for ≥ 95 % (one-sided) or
> 90 % (two-sided) of the epochs. A consistent filter's NEES is χ²(3) at each epoch, so each epoch passes with
probability 97.5 % (95 %); but the epochs are not independent. The error of a bias, a heading or a tilt decorrelates
over minutes to hours, so within one run the same few seeds stay unlucky for a long stretch, and the fraction of a
run's epochs that pass is a strongly variable number.

Part 1, exact: the normalised error of a steady-state Kalman filter whose model is the truth is a unit-variance
first-order autoregression with the coefficient ρ = (1 − K)·a (state transition a, gain K): simulated here for
batches of 20 seeds × 3 independent axes, with the error's correlation time τ_e = −Δt/ln ρ a given fraction of the
run. Part 2: the navigator on shipped cases (``spec_consistency.CASES``), over consecutive batches of 20 seeds, with
the same fractions and the ANEES of all the batches' seeds pooled (a far tighter band).

Run: ``python benchmarks/criterion_sampling.py [--batches 2000] [--cases land-thermal-off-ekf,...]
[--nav-batches 10] [--set ekf.initial_attitude=aligned]``.
"""

import argparse
import time
import warnings

import numpy as np
from scipy.stats import chi2


def fractions(nees, lo, hi):
    """Per batch (axis 0): the fraction of epochs with the batch's ANEES under ``hi`` and inside (``lo``, ``hi``).

    Parameters
    ----------
    nees : ndarray, shape (B, R, K)
        NEES per batch, seed and epoch.
    lo, hi : float
        The band of the ANEES of R seeds.

    Returns
    -------
    under, band : ndarray, shape (B,)
    """
    a = nees.mean(axis=1)
    return (a < hi).mean(axis=1), ((a > lo) & (a < hi)).mean(axis=1)


def pooled_bins_over(nees, dof=3, bins=12):
    """Per group (axis 0): whether the ANEES of all its seeds, averaged over each of ``bins`` equal stretches of the
    run, is above the upper 97.5 % point of χ²(dof·R)/R in any stretch.

    Parameters
    ----------
    nees : ndarray, shape (G, R, K)

    Returns
    -------
    ndarray of bool, shape (G,)
    """
    R, K = nees.shape[1], nees.shape[2]
    hi = chi2.ppf(0.975, dof * R) / R
    a = nees.mean(axis=1)
    means = np.array([a[:, b * K // bins:(b + 1) * K // bins].mean(axis=1) for b in range(bins)])
    return (means > hi).any(axis=0)


def correlation_time(nees):
    """The 1/e time of the autocorrelation of the seeds' NEES series, as a fraction of the run.

    Parameters
    ----------
    nees : ndarray, shape (R, K)

    Returns
    -------
    float
    """
    x = nees - nees.mean(axis=1, keepdims=True)
    K = x.shape[1]
    v = np.mean(x * x)
    for lag in range(1, K // 2):
        if np.mean(x[:, :-lag] * x[:, lag:]) / v < np.exp(-1.0):
            return lag / K
    return 0.5


def reference_means(tau_frac, n_batches, groups=200, seeds=20, dof=3, seed=1):
    """The mean over ``n_batches`` batches of the one-sided and two-sided fractions, for ``groups`` groups of batches
    of an exactly consistent filter whose NEES decorrelates in ``tau_frac`` of the run: (groups,) each."""
    lo, hi = chi2.ppf([0.025, 0.975], dof * seeds) / seeds
    u, b = fractions(consistent_batches(groups * n_batches, tau_frac, seeds=seeds, dof=dof, seed=seed), lo, hi)
    return u.reshape(groups, n_batches).mean(axis=1), b.reshape(groups, n_batches).mean(axis=1)


def consistent_batches(batches, tau_frac, epochs=720, seeds=20, dof=3, seed=0):
    """NEES (B, R, K) of an exactly consistent filter: each of ``dof`` axes a unit-variance AR(1) normalised error
    whose correlation time is ``tau_frac`` × the run (``epochs`` epochs), started in its stationary distribution."""
    rng = np.random.default_rng(seed)
    rho = np.exp(-1.0 / (tau_frac * epochs))
    e = rng.standard_normal((batches, seeds, dof))
    out = np.empty((batches, seeds, epochs))
    s = np.sqrt(1.0 - rho * rho)
    for k in range(epochs):
        if k:
            e = rho * e + s * rng.standard_normal(e.shape)
        out[:, :, k] = (e * e).sum(axis=2)
    return out


def part_exact(batches, seeds=20, dof=3):
    lo, hi = chi2.ppf([0.025, 0.975], dof * seeds) / seeds
    print(f"Part 1: an exactly consistent filter, {batches} batches of {seeds} seeds × {dof} axes, 720 epochs a run")
    print("P(…) is how often the criterion fails this filter; 'mean of 10': the same for the mean fraction over "
          "10 batches (200 seeds); '200 pooled, 12 bins': how often the ANEES of 200 seeds averaged over a twelfth "
          "of the run is above the upper 97.5 % point of χ²(600)/200 in any of the twelve")
    print(f"{'τ_e / run':>10} | {'one-sided: mean':>15} {'10th pct':>8} {'P(<95 %)':>9} {'mean of 10':>10} | "
          f"{'two-sided: mean':>15} {'10th pct':>8} {'P(≤90 %)':>9} {'mean of 10':>10} | {'200 pooled, 12 bins':>13}")
    g = batches // 10 * 10
    for tf in (0.001, 0.01, 0.05, 0.1, 0.3, 1.0):
        nees = consistent_batches(batches, tf, seeds=seeds, dof=dof, seed=int(tf * 1e6))
        u, b = fractions(nees, lo, hi)
        u10, b10 = u[:g].reshape(-1, 10).mean(axis=1), b[:g].reshape(-1, 10).mean(axis=1)
        over = pooled_bins_over(nees[:g].reshape(-1, 10 * seeds, nees.shape[2]), dof)
        print(f"{tf:>10g} | {u.mean():>15.1%} {np.percentile(u, 10):>8.0%} {np.mean(u < 0.95):>9.1%} "
              f"{np.mean(u10 < 0.95):>10.1%} | {b.mean():>15.1%} {np.percentile(b, 10):>8.0%} "
              f"{np.mean(b <= 0.90):>9.1%} {np.mean(b10 <= 0.90):>10.1%} | {np.mean(over):>13.1%}")


def part_navigator(cases, nav_batches, first_seed, seeds=20, extra=()):
    from spec_consistency import CASES

    from sim.campaign import nees_campaign

    lo, hi = chi2.ppf([0.025, 0.975], 3 * seeds) / seeds
    print(f"\nPart 2: the navigator (ekf.tuning = specification), {nav_batches} batches of {seeds} seeds from "
          f"{first_seed}; per batch the one-sided / two-sided fractions of epochs, then all seeds pooled")
    for case in cases:
        name, variant, dur, rate, cal, over = CASES[case]
        t0 = time.perf_counter()
        got = {"attitude": [], "gyro_bias": []}
        for b in range(nav_batches):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = nees_campaign(name, variant, dur, rate, cal,
                                  over=tuple(over) + ("ekf.tuning=specification",) + tuple(extra), runs=seeds,
                                  first_seed=first_seed + b * seeds)
            for k in got:
                got[k].append(r[f"nees_{k}"])
        n_all = nav_batches * seeds
        plo, phi = chi2.ppf([0.025, 0.975], 3 * n_all) / n_all
        for k, lab in (("attitude", "att"), ("gyro_bias", "bias")):
            nees = np.array(got[k])
            u, bd = fractions(nees, lo, hi)
            pooled = nees.reshape(n_all, -1).mean(axis=0)
            K = pooled.size
            bin_means = [pooled[b * K // 12:(b + 1) * K // 12].mean() for b in range(12)]
            tau = correlation_time(nees.reshape(n_all, -1))
            ref_u, ref_b = reference_means(tau, nav_batches)
            print(f"{case:<21} {lab:<4} under " + " ".join(f"{x:4.0%}" for x in u) + f" (mean {u.mean():4.1%})"
                  + " | band " + " ".join(f"{x:4.0%}" for x in bd) + f" (mean {bd.mean():4.1%})", flush=True)
            print(f"{'':<26} NEES correlation time {tau:.2f} of the run; an exactly consistent filter's mean of "
                  f"{nav_batches} batches: under ≥ {np.percentile(ref_u, 5):.1%} and band ≥ "
                  f"{np.percentile(ref_b, 5):.1%} in 95 % of groups; this case's p-values "
                  f"{np.mean(ref_u <= u.mean()):.3f} (under), {np.mean(ref_b <= bd.mean()):.3f} (band)", flush=True)
            print(f"{'':<26} {n_all} seeds pooled: under {np.mean(pooled < phi):4.0%} band "
                  f"{np.mean((pooled > plo) & (pooled < phi)):4.0%} mean {pooled.mean():.2f}, per twelfth "
                  + " ".join(f"{x:.2f}" for x in bin_means) + f" (band {plo:.2f}–{phi:.2f})", flush=True)
        print(f"{'':<21} ({time.perf_counter() - t0:.0f} s)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, default=2000, help="batches of the exact part")
    ap.add_argument("--cases", default="land-thermal-off-ekf,land-thermal-off,chamber-tactical",
                    help="spec_consistency cases of the navigator part ('' for none)")
    ap.add_argument("--nav-batches", type=int, default=10)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every case of part 2 (ekf.initial_attitude=aligned)")
    a = ap.parse_args()
    part_exact(a.batches)
    if a.cases:
        part_navigator(a.cases.split(","), a.nav_batches, a.first_seed, extra=a.set)


if __name__ == "__main__":
    main()
