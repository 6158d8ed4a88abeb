"""What every command shares: the release-condition flags, the case they apply to, named errors."""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

from ..case.loader import Case, CaseError, check_condition_in_data, load_case
from ..case.schema import Condition
from ..core.errors import EXIT_FAIL, EXIT_INCONCLUSIVE, EXIT_PASS, EXIT_SIMULATION, InputError
from ..core.units import metres_from_inches
from .args import DEFAULT_CASE, ROOT, add_case_arg, add_condition_args, add_fmu_args  # noqa: F401 (re-exported)
from .log import to_stderr


def error(msg) -> int:
    """Print a named error (no traceback) and return the usage/bad-input exit code."""
    to_stderr(f"error: {msg}")
    return 2


def parse_deltas(items) -> dict:
    out = {}
    for it in items or []:
        if "=" not in it:
            raise CaseError(f"--delta expects COEF=VALUE (e.g. Cn=+0.25), got {it!r}")
        k, v = it.split("=", 1)
        try:
            out[k.strip()] = float(v)
        except ValueError:
            raise CaseError(f"--delta {it!r}: {v!r} is not a number") from None
    return out


_CONDITION_FLAGS = [("mach", "mach"), ("altitude_ft", "altitude_ft"), ("load_factor", "load_factor"),
                    ("alpha", "alpha_deg"), ("configuration", "configuration"), ("span", "span"),
                    ("canards", "canards"), ("wing", "wing"), ("efficiency", "ejection_efficiency"),
                    ("blend", "blend"), ("weight_delta_kg", "aircraft_weight_delta_kg")]


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def condition_changes(args) -> tuple[dict, dict]:
    """(the condition fields the command line sets, SI as case/schema.Condition holds them;
    {field: the flag that set it})."""
    changes, flags = {}, {}
    for name, field in _CONDITION_FLAGS:
        v = getattr(args, name, None)
        if v is not None:
            changes[field] = v
            flags[field] = _flag(name) if name != "weight_delta_kg" else "--weight-delta-kg"
    for name, field in (("piston_dx_in", "piston_dX_m"), ("piston_dy_in", "piston_dY_m")):
        if getattr(args, name, None) is not None:
            changes[field] = metres_from_inches(getattr(args, name))
            flags[field] = f"{_flag(name)} (in m)"
    for axis in ("xx", "yy", "zz"):
        v = getattr(args, f"inertia_scale_{axis}", None)
        if v is not None:
            changes[f"inertia_scale_{axis}"] = v
            flags[f"inertia_scale_{axis}"] = f"--inertia-scale-{axis}"
    deltas = parse_deltas(getattr(args, "delta", None))
    if deltas:
        changes["aero_deltas"] = deltas
        flags["aero_deltas"] = "--delta"
    return changes, flags


def condition_from_args(case: Case, args, base: dict | None = None, origin: str | None = None) -> Condition:
    """The case's nominal condition, then ``base`` (e.g. a CTS file's condition, named by
    ``origin``), then the flags; checked against the aerodynamic data, an out-of-range value
    blamed on its flag."""
    changes, flags = condition_changes(args)
    cond = case.condition(flags=flags, origin=origin, **{**(base or {}), **changes})
    check_condition_in_data(case, cond, "condition", flags)
    return cond


def case_and_condition(args) -> tuple[Case, Condition]:
    case = load_case(args.case)
    return case, condition_from_args(case, args)


VERDICT_EXIT = {"pass": EXIT_PASS, "fail": EXIT_FAIL, "inconclusive": EXIT_INCONCLUSIVE, "error": EXIT_SIMULATION}


def exit_code(summary) -> int:
    """The exit code of a single release's verdict (core/errors.py)."""
    return VERDICT_EXIT.get(summary.verdict, EXIT_SIMULATION)


def check_t_end(value) -> None:
    if value is not None and not (0.0 < value <= 10.0):
        raise InputError(f"--t-end {value:g}: the simulated time must be > 0 s and at most 10 s")


def check_out_folder(out: Path, flag: str = "--out") -> Path:
    """Refuse, before anything is simulated, an output folder that is an existing file or cannot be written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{flag} {out}: exists and is not a folder; give a folder (it is replaced as a whole)")
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {out}: cannot be written ({parent} is not a writable folder)")
    return out


def default_run_folder(case: Case, cond: Condition, root: Path = Path("runs")) -> Path:
    """runs/<case>-<configuration>-<span>-<canards>-M<mach>-<altitude>ft-N<load>-<condition hash>-<time>."""
    digest = hashlib.sha256(json.dumps(cond.model_dump(), sort_keys=True).encode()).hexdigest()[:8]
    now = time.time()
    stamp = time.strftime("%Y%m%dT%H%M%S", time.localtime(now)) + f".{int(now * 1000) % 1000:03d}"
    name = (f"{case.folder.name}-{cond.configuration}-{cond.span}-{cond.canards}-M{cond.mach:g}-"
            f"{cond.altitude_ft:g}ft-N{cond.load_factor:g}-{digest}-{stamp}")
    return root / name
