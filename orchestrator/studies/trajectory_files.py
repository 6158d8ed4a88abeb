"""Trajectory files: CTS trajectories and measured (flight-test) releases, read and written.

Frames and units: everything is in frame A of core/frames.py (X rearward, Y right,
Z up, origin at the store CG in carriage), metres and seconds; attitude as the 3-2-1
Euler angles in degrees (roll positive right wing down, pitch positive nose up, yaw
positive nose right).

CTS trajectory file (CSV, one row per CTS step, times strictly increasing):

    time_s, X_m, Y_m, Z_m, roll_deg, pitch_deg, yaw_deg      required
    warning                                                   optional, 0/1: the CTS collision warning
    CX, CY, CZ, Cl, Cm, Cn                                    optional, the CTS-measured coefficients
                                                              along the trajectory (paper signs)
    d_min_in                                                  optional, the CTS system's own minimal distance, in

Lines starting with ``#`` are comments; a line ``# condition: mach=0.95,
altitude_ft=8000, configuration=tank, span=S1`` records the release condition the
file was made at (any Condition fields of case/schema.py).  A measured release file
(studies/tuning.py) has the same required columns and optional ``sigma_<channel>``
columns.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from ..case.loader import Case
from ..case.schema import Condition
from ..core.errors import InputError
from ..core.files import atomic_write_text, read_text_file
from ..core.units import INCH
from ..physics.aero_data import CARRIAGE_COLUMNS, COEFFICIENTS

# Trajectory channels: file column -> ReleaseResult.history column.
TRAJECTORY_CHANNELS: dict[str, str] = {
    "X_m": "X", "Y_m": "Y", "Z_m": "Z",
    "roll_deg": "roll_deg", "pitch_deg": "pitch_deg", "yaw_deg": "yaw_deg",
}
ANGLE_CHANNELS = ("roll_deg", "pitch_deg", "yaw_deg")
CTS_REQUIRED = ("time_s", *TRAJECTORY_CHANNELS)
CTS_OPTIONAL = ("warning", *COEFFICIENTS, "d_min_in")

# Paper, "CTS Test Results": "at distances of less than 1 in., collisions can
# occur due to vibrations or during a movement from one calculated point to
# another" -- below this a CTS warning is credible.
DEFAULT_COLLISION_THRESHOLD_IN = 1.0


class TrajectoryError(InputError):
    """A bad trajectory file; the message names the file, the column (or line) and what is allowed."""


def history_on_grid(history, times, columns=tuple(TRAJECTORY_CHANNELS.values())) -> dict[str, np.ndarray]:
    """Sample history columns at ``times`` (s) by linear interpolation (numpy.interp).

    The simulation's time grid is not uniform (fine during the ejector stroke),
    so every comparison is made on the measured grid.  Angles (``*_deg``) are
    unwrapped before interpolating, so a roll through +-180 deg is not smeared.
    """
    t = history["t"].to_numpy(dtype=float)
    out = {}
    for c in columns:
        y = history[c].to_numpy(dtype=float)
        if c.endswith("_deg"):
            y = np.unwrap(y, period=360.0)
        out[c] = np.interp(times, t, y)
    return out


def channel_difference(channel: str, a, b) -> np.ndarray:
    """a - b for a trajectory channel; angle differences wrapped to [-180, 180) deg."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    if channel in ANGLE_CHANNELS or channel.endswith("_deg"):
        d = (d + 180.0) % 360.0 - 180.0
    return d


def read_trajectory_csv(path, required=CTS_REQUIRED, optional=(), what: str = "trajectory"):
    """Read a measured-trajectory CSV (CTS or flight test): DataFrame + header condition.

    Checks: every ``required`` column present, no column outside required and
    optional; every value a finite number; time_s
    starting at >= 0 and strictly increasing.  Errors name the file, the column
    and the line.  Returns (DataFrame, {condition field: value} from a
    ``# condition: k=v, ...`` comment line).
    """
    path = Path(path)
    if not path.is_file():
        raise TrajectoryError(f"{path}: {what} file not found")
    try:
        text = read_text_file(path, f"{what} file")
    except InputError as err:
        raise TrajectoryError(str(err)) from None
    condition: dict = {}
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#") and s[1:].strip().startswith("condition:"):
            body = s[1:].strip()[len("condition:"):]
            for item in filter(None, (p.strip() for p in body.split(","))):
                if "=" not in item:
                    raise TrajectoryError(f"{path}: header 'condition': {item!r} is not key=value")
                k, v = (x.strip() for x in item.split("=", 1))
                if k not in Condition.model_fields or k == "aero_deltas":
                    allowed = [f for f in Condition.model_fields if f != "aero_deltas"]
                    raise TrajectoryError(f"{path}: header 'condition': unknown field {k!r}; allowed {allowed}")
                try:
                    condition[k] = float(v)
                except ValueError:
                    condition[k] = v
    try:
        df = pd.read_csv(io.StringIO(text), comment="#", skipinitialspace=True)
    except Exception as exc:
        raise TrajectoryError(f"{path}: not a readable CSV ({exc})") from None
    cols = [str(c).strip() for c in df.columns]
    df.columns = cols
    missing = [c for c in required if c not in cols]
    if missing:
        raise TrajectoryError(f"{path}: missing column(s) {missing}; required columns: {list(required)}"
                       + (f", optional: {list(optional)}" if optional else ""))
    allowed = set(required) | set(optional)
    unknown = [c for c in cols if c not in allowed]
    if unknown:
        raise TrajectoryError(f"{path}: unknown column(s) {unknown}; allowed: {list(required) + list(optional)}")
    if len(df) < 2:
        raise TrajectoryError(f"{path}: needs at least 2 data rows, found {len(df)}")
    for c in cols:
        vals = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(vals))
        if bad.size:
            raise TrajectoryError(f"{path}: data row {bad[0] + 1}, column '{c}': {df[c].iloc[bad[0]]!r} is not a finite number")
        df[c] = vals
    t = df["time_s"].to_numpy()
    if t[0] < 0:
        raise TrajectoryError(f"{path}: column 'time_s' starts at {t[0]} s; times are from release (t = 0) on, >= 0")
    dt = np.diff(t)
    if (dt <= 0).any():
        r = int(np.flatnonzero(dt <= 0)[0])
        raise TrajectoryError(f"{path}: data row {r + 2}, column 'time_s': {t[r + 1]} after {t[r]}; "
                       "times must be strictly increasing")
    if t[-1] > 10.0:
        raise TrajectoryError(f"{path}: column 'time_s' ends at {t[-1]} s; the simulation covers at most 10 s")
    return df, condition


# ---------------------------------------------------------------------------
# CTS files
# ---------------------------------------------------------------------------


@dataclass
class CTSTrajectory:
    """A CTS trajectory: ``data`` (DataFrame, columns of the file), the header condition."""

    path: Path
    data: object
    condition: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.data["time_s"].to_numpy(dtype=float)

    @property
    def warning_times(self) -> np.ndarray:
        if "warning" not in self.data:
            return np.array([])
        return self.t[self.data["warning"].to_numpy() > 0.5]

    @property
    def coefficients(self) -> list[str]:
        return [c for c in COEFFICIENTS if c in self.data]


def read_cts_trajectory(path) -> CTSTrajectory:
    """Read and check a CTS trajectory file (format in the module docstring)."""
    path = Path(path)
    df, cond = read_trajectory_csv(path, CTS_REQUIRED, CTS_OPTIONAL, what="CTS trajectory")
    if "warning" in df:
        w = df["warning"].to_numpy()
        bad = np.flatnonzero((w != 0) & (w != 1))
        if bad.size:
            raise TrajectoryError(f"{path}: data row {bad[0] + 1}, column 'warning': {w[bad[0]]:g}; allowed 0 or 1")
    return CTSTrajectory(path=path, data=df, condition=cond)


def sample_trajectory(history, step_s: float = 0.01, t_end_s: float | None = None,
                      noise: Mapping[str, float] | None = None, bias: Mapping[str, float] | None = None,
                      seed: int = 0, extra_columns=()):
    """A simulated history sampled on a uniform measurement grid, as a trajectory-file DataFrame.

    history        ReleaseResult.history (frame A, SI; angles in deg)
    step_s         sampling step, s; t_end_s the last time (default: the history's last sample)
    noise          {file column: standard deviation} Gaussian noise added (numpy default_rng(seed))
    bias           {file column: offset} added (file columns: TRAJECTORY_CHANNELS, m and deg)
    extra_columns  history columns also sampled, under their own names (e.g. CX..Cn)
    Angles are wrapped to [-180, 180) deg.
    """
    for k in list(noise or {}) + list(bias or {}):
        if k not in TRAJECTORY_CHANNELS:
            raise TrajectoryError(f"noise/bias column {k!r}: allowed {list(TRAJECTORY_CHANNELS)}")
    if not step_s > 0:
        raise TrajectoryError(f"sampling step {step_s!r} s: must be > 0")
    t_last = float(history["t"].iloc[-1]) if t_end_s is None else float(t_end_s)
    n = int(math.floor(t_last / step_s + 1e-9)) + 1
    times = np.round(np.arange(n) * step_s, 12)
    g = history_on_grid(history, times, list(TRAJECTORY_CHANNELS.values()) + list(extra_columns))
    out = {"time_s": times}
    rng = np.random.default_rng(seed)
    for fc, hc in TRAJECTORY_CHANNELS.items():
        y = g[hc].copy()
        if noise and fc in noise:
            y = y + rng.normal(0.0, float(noise[fc]), n)
        if bias and fc in bias:
            y = y + float(bias[fc])
        if fc in ANGLE_CHANNELS:
            y = (y + 180.0) % 360.0 - 180.0
        out[fc] = y
    for c in extra_columns:
        out[c] = g[c]
    return pd.DataFrame(out)


def write_trajectory_csv(path, df, condition: Mapping | None = None, comment: str = "") -> Path:
    """Write a trajectory DataFrame as CSV with '#' comment lines and a '# condition:' line."""
    head = [f"# {line}" for line in comment.splitlines()] if comment else []
    if condition:
        head.append("# condition: " + ", ".join(f"{k}={v}" for k, v in condition.items()))
    text = "\n".join(head + [df.to_csv(index=False, float_format="%.9g").rstrip("\n")]) + "\n"
    atomic_write_text(path, text)
    return Path(path)


def write_cts_trajectory(path, history, step_s: float = 0.01, t_end_s: float | None = None,
                         warning_times=(), noise: Mapping[str, float] | None = None,
                         bias: Mapping[str, float] | None = None, seed: int = 0,
                         condition: Mapping | None = None, coefficients: bool = True, distance: bool = True,
                         comment: str = "") -> Path:
    """Write a CTS-format file from a simulated history (synthetic CTS data).

    history        ReleaseResult.history (frame A, SI; angles in deg)
    step_s         CTS step, s (the CTS moves in small steps: paper, "CTS Tests")
    t_end_s        last time (default: the history's last sample)
    warning_times  times (s) at which to raise the CTS collision warning; each goes
                   to the nearest CTS step
    noise, bias, seed  perturbations of the trajectory channels (sample_trajectory)
    condition      Condition fields recorded in the '# condition:' header line
    coefficients   also write the coefficients along the trajectory (CX..Cn, unperturbed)
    distance       also write d_min_in (the history's criterion-part distance, in)
    """
    df = sample_trajectory(history, step_s, t_end_s, noise, bias, seed,
                           extra_columns=COEFFICIENTS if coefficients else ())
    times = df["time_s"].to_numpy()
    if warning_times is not None and len(warning_times):
        flags = np.zeros(len(df), dtype=int)
        for tw in warning_times:
            flags[int(np.argmin(np.abs(times - tw)))] = 1
        df.insert(7, "warning", flags)
    if distance:
        df["d_min_in"] = np.interp(times, history["t"].to_numpy(), history["d_min"].to_numpy()) / INCH
    return write_trajectory_csv(path, df, condition, comment)


DeltaSpec = Mapping[str, float | Callable[[float, float], float]]


def write_cts_carriage(path, case: Case, cond: Condition, deltas: DeltaSpec) -> Path:
    """Write CTS carriage coefficients: the case's carriage table for ``cond`` plus ``deltas``.

    deltas  {coefficient: constant or f(mach, alpha_A_deg)} added to the
            wind-tunnel carriage coefficients at Z = 0 (paper Fig. 6: the CTS
            coefficients differ "mainly in C_l, C_Z and C_n").
    Same grid and format as the case's carriage CSV (physics/aero_data.py).
    """
    bad = [k for k in deltas if k not in COEFFICIENTS]
    if bad:
        raise TrajectoryError(f"CTS carriage deltas: unknown coefficient(s) {bad}; allowed {list(COEFFICIENTS)}")
    carr, _ = case.aero_files(cond)
    df = pd.read_csv(carr)
    for c, d in deltas.items():
        add = [d(m, a) for m, a in zip(df["mach"], df["alpha_A_deg"])] if callable(d) else float(d)
        df[c] = df[c] + add
    text = df[list(CARRIAGE_COLUMNS)].to_csv(index=False, float_format="%.6f")

    atomic_write_text(path, text)
    return Path(path)
