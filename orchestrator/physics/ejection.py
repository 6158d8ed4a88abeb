"""Ejection efficiency: choosing the elastic-wing parameters of the ejector FMU.

Paper, "Inertial Tolerances": the ejection force varies from a stiff wing
(100 %) to a flexible wing (70 %), nominal 90 % of the stiff wing.  Here the
efficiency of a wing is the impulse the ejector delivers to the store with that
wing, divided by the impulse it delivers with a rigid wing, for the same store
mass, load factor and manufacturer curves.

What "efficiency" means: it is a property of the ejector on its wing, measured
as a manufacturer's test stand would, on a store that translates only (both
piston forces act through its CG), falling under the apparent gravity N g.  A
real store also pitches and rolls under the two pistons, so the impulse it
receives with the same wing differs a little from that ratio (on the Eglin case
0.886 of the rigid-wing test-stand impulse at a nominal 0.90): the release
summary reports both the requested efficiency and the impulse ratio the release
actually received (``ejection_impulse_ratio``).

The coupling is the master's: the store's piston-point motion goes to the
ejector with its first derivative (linear extrapolation over the step), and the
store receives the mean piston force over the step (the difference of the
ejector's impulse outputs divided by the step).  The calibration runs at its
own fixed step ``CALIBRATION_STEP_S``, not at the release's communication step,
so changing the master's steps never re-tunes the wing.
"""

from __future__ import annotations

import math


from ..core.units import G0

# Points in each of the ejector FMU's force tables (modelica/EjectorElasticWing.mo).
TABLE_POINTS = 16

# Step of the calibration's own coupling (s).  Measured on the F-16/SPICE and Eglin
# ejectors at 90 %: the wing found at 2e-4 s delivers 0.90000 when re-measured at
# 2.5e-5 s (1e-3 s: 0.89993; 5e-5 s: 0.90000), in 0.25 s per calibration.
CALIBRATION_STEP_S = 2.0e-4


def curve_parameters(x, F_fwd, F_aft, abscissa: str = "extension") -> dict[str, float]:
    """Ejector FMU parameters for the manufacturer's stiff-wing, 1 g curves.

    x        abscissa: piston extension in m (abscissa="extension") or time
             since release in s (abscissa="time"), strictly increasing
    F_fwd, F_aft  piston forces in N at x
    Sets the ejector FMU's extension tables s_fwd, s_aft (m) or its time tables
    t_fwd, t_aft (s), each in its own unit, and curve_vs_time.  Tables shorter
    than TABLE_POINTS are padded beyond their last abscissa with the last force
    (a flat continuation that the stroke end or the curve's own end makes
    irrelevant), so the FMU's piecewise-linear table is unchanged.
    """
    x = [float(v) for v in x]
    F_fwd = [float(v) for v in F_fwd]
    F_aft = [float(v) for v in F_aft]
    n = len(x)
    if not (2 <= n <= TABLE_POINTS) or len(F_fwd) != n or len(F_aft) != n:
        raise ValueError(f"ejector curve: 2 to {TABLE_POINTS} points with one force per piston, got {n}")
    if any(b <= a for a, b in zip(x, x[1:])):
        raise ValueError("ejector curve: the abscissa must be strictly increasing")
    if abscissa not in ("extension", "time"):
        raise ValueError(f"ejector curve abscissa must be 'extension' or 'time', got {abscissa!r}")
    span = x[-1] - x[0]
    while len(x) < TABLE_POINTS:
        x.append(x[-1] + 0.01 * span)
        F_fwd.append(F_fwd[-1])
        F_aft.append(F_aft[-1])
    # each abscissa has its own table in its own unit: s_* in m (extension), t_* in s (time)
    table = "t" if abscissa == "time" else "s"
    out = {"curve_vs_time": 1.0 if abscissa == "time" else 0.0}
    for i in range(TABLE_POINTS):
        out[f"{table}_fwd[{i + 1}]"] = out[f"{table}_aft[{i + 1}]"] = x[i]
        out[f"F_fwd_curve[{i + 1}]"] = F_fwd[i]
        out[f"F_aft_curve[{i + 1}]"] = F_aft[i]
    return out


def delivered_impulse(
    ejector,
    params: dict[str, float],
    store_mass: float,
    N_load: float = 1.0,
    t_end: float = 0.25,
    h: float = CALIBRATION_STEP_S,
) -> float:
    """Total impulse (N s) the ejector FMU delivers to a translating store.

    ``ejector``: an instantiated ejector FMU (cosim.fmu.FMUInstance, or anything
    with its ``reset``/``setup``/``port``/``do_step`` and ``vr``): physics does not
    depend on the co-simulation layer, it is handed an instance.

    ``params`` are the ejector parameters for this evaluation (wing, curves...);
    the instance is reset before and after, so it can be reused.
    """
    ejector.reset()
    values = dict(params)
    values.update({"m_store": store_mass, "N_load": N_load})
    # only what this ejector FMU declares (another tool's FMU may have no wing or curves)
    ejector.setup({k: v for k, v in values.items() if k in ejector.vr})
    zin = ejector.port(["z_fwd", "z_aft"])
    iout = ejector.port(["impulse_fwd", "impulse_aft"])
    z = v = 0.0
    t = 0.0
    i_prev = 0.0
    g = N_load * G0
    n = int(round(t_end / h))
    # one call per step where the instance offers it (cosim/fmu.py FMUInstance.exchange)
    step = ejector.exchange(zin, iout).step if hasattr(ejector, "exchange") else None
    for _ in range(n):
        zin.values[0] = zin.values[1] = z
        zin.derivs[0] = zin.derivs[1] = v
        if step is not None:
            imp = step(t, h, 2)
        else:
            zin.set()
            zin.set_derivatives()
            ejector.do_step(t, h)
            imp = iout.get()
        i_now = imp[0] + imp[1]
        f_mean = (i_now - i_prev) / h
        i_prev = i_now
        a = -f_mean / store_mass - g  # pistons push down (-Z_A), gravity pulls down
        z += v * h + 0.5 * a * h * h
        v += a * h
        t += h
    ejector.reset()
    return i_prev


def wing_for_efficiency(
    ejector,
    efficiency: float,
    store_mass: float,
    N_load: float = 1.0,
    m_wing: float = 250.0,
    damping_ratio: float = 0.05,
    curves: dict[str, float] | None = None,
    k_bounds: tuple[float, float] = (1.0e4, 1.0e9),
    tol: float = 1.0e-3,
    h: float = CALIBRATION_STEP_S,
) -> dict[str, float]:
    """Wing parameters of the ejector FMU for a given ejection efficiency.

    Returns the ejector parameters {rigid_wing, m_wing, k_wing, c_wing} such
    that ``delivered_impulse`` is ``efficiency`` times the rigid-wing impulse
    (within ``tol``), with the impulse measured at the calibration step ``h``.
    efficiency = 1 gives the rigid wing.  The modal mass and
    damping ratio are held; the modal stiffness is found by Brent's method on
    log10(k).  Raises ValueError, naming the attainable range, when the
    efficiency cannot be reached with that modal mass.
    """
    if not 0.0 < efficiency <= 1.0:
        raise ValueError(f"ejection efficiency must be in (0, 1], got {efficiency}")
    base = dict(curves or {})
    rigid = delivered_impulse(ejector, {**base, "rigid_wing": 1.0}, store_mass, N_load, h=h)
    if efficiency >= 1.0 - 1e-12:
        return {"rigid_wing": 1.0, "m_wing": m_wing, "k_wing": k_bounds[1], "c_wing": 0.0, "efficiency": 1.0,
                "impulse_rigid": rigid, "impulse": rigid}

    def wing(logk):
        k = 10.0**logk
        return {"rigid_wing": 0.0, "m_wing": m_wing, "k_wing": k, "c_wing": 2.0 * damping_ratio * math.sqrt(k * m_wing)}

    def eff(logk):
        return delivered_impulse(ejector, {**base, **wing(logk)}, store_mass, N_load, h=h) / rigid

    lo, hi = math.log10(k_bounds[0]), math.log10(k_bounds[1])
    e_lo, e_hi = eff(lo), eff(hi)
    for logk_end, e_end in ((hi, e_hi), (lo, e_lo)):
        # just past an end of the range, within the tolerance: that end's wing reaches it (an
        # efficiency a hair below 1 is met by the stiffest wing, not refused)
        if abs(efficiency - e_end) <= tol and not e_lo <= efficiency <= e_hi:
            out = wing(logk_end)
            out.update({"efficiency": e_end, "impulse_rigid": rigid, "impulse": e_end * rigid})
            return out
    if not e_lo <= efficiency <= e_hi:
        raise ValueError(
            f"ejection efficiency {efficiency:.3f} is outside what a wing of modal mass {m_wing} kg reaches "
            f"for k in [{k_bounds[0]:.3g}, {k_bounds[1]:.3g}] N/m: [{e_lo:.3f}, {e_hi:.3f}]"
        )
    from scipy.optimize import brentq  # here: a campaign's parent imports this module, never calibrates

    logk = brentq(lambda x: eff(x) - efficiency, lo, hi, xtol=1e-6, rtol=1e-10)
    out = wing(logk)
    achieved = eff(logk)
    if abs(achieved - efficiency) > tol:
        raise ValueError(f"ejection efficiency {efficiency}: solver reached {achieved:.5f} only")
    out.update({"efficiency": achieved, "impulse_rigid": rigid, "impulse": achieved * rigid})
    return out
