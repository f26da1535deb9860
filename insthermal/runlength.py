"""Run lengths of a record: how long it turns, and how long its temperature runs one way.

They set the correlation times of the covering noises (the scale-factor and misalignment walk over a turn, the
thermal walks over a ramp): a walk whose τ is the run's length adds up, by the run's end, to the coefficient
times what the run moved.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ROTATION_RATE_THRESHOLD", "TEMPERATURE_RATE_THRESHOLD"]

ROTATION_RATE_THRESHOLD = math.radians(0.5)  # rad/s: what counts as turning (a vehicle's turn, a sweep)


def _longest_run_s(mag, w, label):
    """Longest run of samples with one non-zero ``label``, s: over each, (∫mag dt)² / ∫mag² dt — its duration
    if ``mag`` is constant, shorter if it peaks or decays. 1 s if no sample is labelled.

    mag, w, label : ndarray, shape (N,) — the magnitude (≥ 0), each sample's interval (s), its run label."""
    if not label.any():
        return 1.0
    edges = np.flatnonzero(np.diff(np.r_[0.0, label, 0.0]))
    c1, c2 = np.r_[0.0, np.cumsum(mag * w)], np.r_[0.0, np.cumsum(mag * mag * w)]
    s, e = edges[:-1], edges[1:]
    keep = label[s] != 0
    a1, a2 = (c1[e] - c1[s])[keep], (c2[e] - c2[s])[keep]
    return float(max(1.0, np.max(a1 * a1 / np.maximum(a2, 1e-300))))


def _longest_rotation_s(record, threshold=ROTATION_RATE_THRESHOLD):
    """Longest rotation in a record, s: the longest run of samples with |ω| > ``threshold`` by
    :func:`_longest_run_s`."""
    w = record.intervals()
    rate = np.sqrt(np.einsum("ij,ij->i", record.dtheta, record.dtheta)) / w
    return _longest_run_s(rate, w, (rate > threshold).astype(float))


TEMPERATURE_RATE_THRESHOLD = 0.01 / 60.0  # °C/s (0.01 °C/min): slower is not a ramp


def _longest_temperature_run_s(t_s, rate, threshold=TEMPERATURE_RATE_THRESHOLD):
    """Longest one-way temperature run, s: the rate's sign (where faster than ``threshold``) carried across
    slower samples, and the longest run of one sign by :func:`_longest_run_s` — its duration at a constant
    rate, shorter for a decaying warm-up. 1 s if the temperature does not move."""
    w = np.diff(np.r_[t_s[0] - (t_s[1] - t_s[0]), t_s])
    sg = np.where(np.abs(rate) > threshold, np.sign(rate), 0.0)
    # each slow sample takes the sign of the last fast one (0 before the first)
    filled = sg[np.maximum.accumulate(np.where(sg != 0, np.arange(sg.size), 0))]
    return _longest_run_s(np.abs(rate), w, filled)


def _epoch_means(rows, counts):
    """Means of consecutive runs of rows: ``rows`` (R, d) split into epochs of ``counts`` (E,) rows → (E, d)."""
    idx = np.repeat(np.arange(counts.size), counts)
    return np.column_stack([np.bincount(idx, weights=rows[:, i], minlength=counts.size) for i in
                            range(rows.shape[1])]) / counts[:, None]
