"""ISA / US Standard Atmosphere 1976, from the ``ambiance`` package.

docs/DESIGN.md ("Physics"): the release condition (Mach M, altitude H) is turned into
density and speed of sound with the standard atmosphere.  This module does not
re-implement the atmosphere: it validates the altitude, calls ``ambiance``
(ICAO 1993 standard atmosphere, identical to US 1976 below 32 km) and returns
plain floats in SI units.

Altitude
--------
All functions take the **geometric** altitude above mean sea level, in metres
(``ambiance``'s input), or in feet for the ``*_ft`` helpers (1 ft = 0.3048 m,
exact; ``core.units``).  The paper's altitudes (8000 ft, 40,000 ft) are read
as geometric altitudes, as in the US 1976 tables in English units.  Tables
keyed by *geopotential* altitude (the 11 km tropopause of the ICAO tables is
geopotential) are reached through :func:`geopotential_to_geometric`; the two
differ by 0.17 % at 11 km (19 m), which moves density by about 0.25 %.

Allowed range: ``ambiance``'s, geometric altitude from ``H_MIN_M`` = -5004 m to
``H_MAX_M`` = 81,020 m.  Anything outside, or not a finite number, raises
``ValueError`` naming that range.

Units: temperature K, pressure Pa, density kg/m^3, speed of sound m/s.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

from ..core.lazy import defer_numpy_unused

defer_numpy_unused()  # before ambiance imports scipy.optimize (core/lazy.py says why)

from ambiance import CONST, Atmosphere  # noqa: E402

from ..core.units import FOOT, metres_from_feet  # noqa: E402

H_MIN_M = float(CONST.h_min)  # m, lowest geometric altitude ambiance computes (-5004 m)
H_MAX_M = float(CONST.h_max)  # m, highest geometric altitude ambiance computes (81,020 m)
EARTH_RADIUS_M = float(CONST.r)  # m, nominal Earth radius used by the standard (6,356,766 m)


class AtmosphereState(NamedTuple):
    """Standard-atmosphere state at one geometric altitude (SI units)."""

    altitude_m: float  # geometric altitude, m
    temperature: float  # K
    pressure: float  # Pa
    density: float  # kg/m^3
    speed_of_sound: float  # m/s


def _check_altitude(h_m: float, what: str = "geometric altitude") -> float:
    try:
        h = float(h_m)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number in metres, got {h_m!r}") from None
    if not math.isfinite(h) or h < H_MIN_M or h > H_MAX_M:
        raise ValueError(
            f"{what} {h_m!r} m is outside the standard atmosphere's range: "
            f"allowed {H_MIN_M:.0f} m to {H_MAX_M:.0f} m "
            f"({H_MIN_M / FOOT:.0f} ft to {H_MAX_M / FOOT:.0f} ft)"
        )
    return h


@lru_cache(maxsize=1024)
def _state(h: float) -> AtmosphereState:
    # ambiance costs about 0.5 ms per call (array machinery); a campaign asks for
    # the same few envelope altitudes thousands of times, hence the cache.
    atm = Atmosphere(h)
    return AtmosphereState(
        altitude_m=h,
        temperature=float(atm.temperature[0]),
        pressure=float(atm.pressure[0]),
        density=float(atm.density[0]),
        speed_of_sound=float(atm.speed_of_sound[0]),
    )


def atmosphere(h_m: float) -> AtmosphereState:
    """Temperature, pressure, density and speed of sound at geometric altitude ``h_m`` (m)."""
    return _state(_check_altitude(h_m))


def atmosphere_ft(h_ft: float) -> AtmosphereState:
    """As :func:`atmosphere`, altitude in feet (geometric)."""
    return atmosphere(metres_from_feet(h_ft))


def density(h_m: float) -> float:
    """Air density, kg/m^3, at geometric altitude ``h_m`` (m)."""
    return atmosphere(h_m).density


def speed_of_sound(h_m: float) -> float:
    """Speed of sound, m/s, at geometric altitude ``h_m`` (m)."""
    return atmosphere(h_m).speed_of_sound


def pressure(h_m: float) -> float:
    """Static pressure, Pa, at geometric altitude ``h_m`` (m)."""
    return atmosphere(h_m).pressure


def temperature(h_m: float) -> float:
    """Static temperature, K, at geometric altitude ``h_m`` (m)."""
    return atmosphere(h_m).temperature


def geopotential_to_geometric(H_m: float) -> float:
    """Geometric altitude (m) for a geopotential altitude ``H_m`` (m): z = r H / (r - H)."""
    H = float(H_m)
    return EARTH_RADIUS_M * H / (EARTH_RADIUS_M - H)


def true_airspeed(mach: float, h_m: float) -> float:
    """True airspeed, m/s, of flight at Mach ``mach`` at geometric altitude ``h_m`` (m)."""
    return float(mach) * speed_of_sound(h_m)


def dynamic_pressure(mach: float, h_m: float) -> float:
    """Freestream dynamic pressure 0.5 rho V^2, Pa, at Mach ``mach`` and altitude ``h_m`` (m)."""
    st = atmosphere(h_m)
    v = float(mach) * st.speed_of_sound
    return 0.5 * st.density * v * v
