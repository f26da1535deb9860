"""The command line's argument plumbing: the help formatter, negative option values, and missing input files
named with their option (before any work)."""

from __future__ import annotations

import argparse
import re

__all__ = ["HelpFormatter"]


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Help that stands alone: each default printed once (not where the help already says it, nor for a flag or an
    option without one), and the epilog's examples kept as laid out."""

    def _get_help_string(self, action):
        h = action.help or ""
        if ("default" in h.lower() or action.default in (None, False, argparse.SUPPRESS)
                or action.nargs == 0 or not action.option_strings):
            return h
        return h + " (default: %(default)s)"


def _join_negative_values(argv):
    """``--init-llh -35,20,100`` → ``--init-llh=-35,20,100``: argparse takes a leading minus for an option (and its
    own negative-number test misses ``-1e-5``, ``-inf``). Only after a long option: no option starts ``-<digit>``."""
    out, i = [], 0
    while i < len(argv):
        if (argv[i].startswith("--") and "=" not in argv[i] and i + 1 < len(argv)
                and re.match(r"^-(\d|\.\d|inf|nan)", argv[i + 1], flags=re.I)):
            out.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


# the input files of each command, by argparse dest → the option that names it
_INPUTS = {"fit": {"records": "RECORD.csv"}, "compensate": {"record": "RECORD.csv", "model": "-m/--model"},
           "evaluate": {"record": "RECORD.csv", "model": "-m/--model"},
           "navigate": {"record": "RECORD.csv", "model": "-m/--model", "position": "--position",
                        "velocity": "--velocity", "odometer": "--odometer", "zupt": "--zupt", "imu": "--imu",
                        "recalibrate_prior": None},
           "compare": {"solution": "SOLUTION.csv", "truth": "TRUTH.csv"}, "simulate": {"scenario": "SCENARIO"}}


def _empty_values(a, parser):
    """An option given an empty value (``--imu ""``, ``-m "$UNSET"``), named: it would otherwise read as the option
    not given at all — a run without its specification, model or recalibration, exit 0."""
    import argparse

    sub = next(x for x in parser._actions if isinstance(x, argparse._SubParsersAction)).choices[a.cmd]
    for act in sub._actions:
        v = getattr(a, act.dest, None) if act.option_strings else None
        for x in v if isinstance(v, list) else [v]:
            if isinstance(x, str) and not x.strip():
                raise ValueError(f"{'/'.join(act.option_strings)}: an empty value; give one, or leave the option out")


def _missing_inputs(a):
    """A missing input file, named with the option that gave it (before any work)."""
    import os

    for dest, opt in _INPUTS.get(a.cmd, {}).items():
        v = getattr(a, dest, None)
        if v is None or opt is None:
            continue
        for path in v if isinstance(v, list) else [v]:
            path = str(path)
            if dest == "zupt" and path in ("all", "auto"):
                continue
            # a shipped name (--imu navigation-fog, a scenario NAME) is not a path
            if dest in ("imu", "scenario") and not (path.endswith(".toml") or os.sep in path):
                continue
            if not os.path.exists(path):
                raise ValueError(f"{opt}: No such file or directory: {path}")
            if os.path.isdir(path):
                raise ValueError(f"{opt}: {path} is a directory, not a file")
