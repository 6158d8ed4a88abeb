"""SSP on the command line: ``export-ssp``, and what ``run --ssv`` / ``run --system`` add to a release."""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from ..cosim.simulator import ReleaseSimulator
from ..cosim.ssp import COMPONENTS, Component, SSPError, open_system, read_parameter_set, write_ssp
from .common import case_and_condition, check_t_end


def condition_label(case, cond) -> str:
    return (f"{case.name} {cond.configuration}/{cond.span}/{cond.canards} M {cond.mach:g} {cond.altitude_ft:g} ft "
            f"N {cond.load_factor:g}")


def cmd_export_ssp(args) -> int:
    """The release of a condition as an SSP 1.0 archive: both FMUs, their connections, its parameters."""
    check_t_end(args.t_end)
    case, cond = case_and_condition(args)
    if args.t_end is not None:
        case = case.with_simulation(t_end_s=args.t_end)
    sim = ReleaseSimulator(case, store_fmu=args.store_fmu, ejector_fmu=args.ejector_fmu)
    try:
        setup = sim.prepare(cond)
        comps = [Component("store", sim.store_path, setup.store_parameters),
                 Component("ejector", sim.ejector_path, setup.ejector_parameters)]
        label = condition_label(case, cond)
        desc = (f"storesep release of {label}, alpha_A {setup.alpha_A_deg:.4f} deg, ejection efficiency "
                f"{setup.ejection_efficiency}; aerodynamic loads are computed by storesep's master and are not "
                f"part of this system (the store's aero inputs stay 0)")
        out = write_ssp(args.out, comps, label, desc, setup.steps.t_end_s, setup.steps.stroke_s)
    finally:
        sim.close()
    print(f"{label}: {out} ({len(setup.store_parameters)} store and {len(setup.ejector_parameters)} ejector "
          f"parameters, step {setup.steps.stroke_s:g} s, stop {setup.steps.t_end_s:g} s)")
    return 0


@dataclass
class SSPInputs:
    """What --ssv and --system bring to a release: FMUs, parameters set last, and their record."""

    store_fmu: str | None = None
    ejector_fmu: str | None = None
    system: str | None = None
    parameter_sets: list = field(default_factory=list)  # [{file, name, values: {"store.m": value}}]
    overrides: dict = field(default_factory=lambda: {c: {} for c in COMPONENTS})

    def sources(self) -> dict:
        """{component: {variable: the parameter set file(s) that set it}} (cosim/parameters.py names them)."""
        out: dict = {c: {} for c in COMPONENTS}
        for p in self.parameter_sets:
            for name in p["values"]:
                c, _, k = name.partition(".")
                out[c][k] = p["file"] if k not in out[c] else f"{out[c][k]}, {p['file']}"
        return out

    def record(self, summary) -> None:
        summary.inputs.parameter_sets = list(self.parameter_sets)
        summary.inputs.system = self.system


def _ssv_arg(item: str) -> tuple[str | None, str]:
    """--ssv FILE (hierarchical names) or --ssv COMPONENT=FILE (bare names)."""
    comp, sep, file = item.partition("=")
    return (comp, file) if sep and not Path(item).exists() else (None, item)


def ssp_inputs(args, stack: ExitStack) -> SSPInputs:
    """Read --system and --ssv (named errors); an opened system is closed with ``stack``."""
    out = SSPInputs(store_fmu=args.store_fmu, ejector_fmu=args.ejector_fmu)
    if getattr(args, "system", None):
        if args.store_fmu or args.ejector_fmu:
            raise SSPError("--system gives the store and ejector FMUs: do not combine it with --store-fmu/--ejector-fmu")
        system = stack.enter_context(open_system(args.system))
        out.store_fmu, out.ejector_fmu = str(system.fmus["store"]), str(system.fmus["ejector"])
        out.system = str(args.system)
    for item in getattr(args, "ssv", None) or []:
        comp, file = _ssv_arg(item)
        name, values = read_parameter_set(file, comp)
        for c, vals in values.items():
            out.overrides[c].update(vals)
        out.parameter_sets.append({"file": str(file), "name": name,
                                   "values": {f"{c}.{k}": v for c, vals in values.items() for k, v in vals.items()}})
    return out


def check_overrides(inputs: SSPInputs, sim: ReleaseSimulator) -> None:
    """Every parameter of the sets must be a settable Real variable of its component's FMU."""
    for comp, inst in (("store", sim.store), ("ejector", sim.ejector)):
        by_name = {v.name: v for v in inst.md.modelVariables}
        for k in inputs.overrides[comp]:
            v = by_name.get(k)
            if v is None or v.type != "Real" or not (v.causality == "parameter" or v.initial in ("exact", "approx")):
                files = [p["file"] for p in inputs.parameter_sets if f"{comp}.{k}" in p["values"]]
                raise SSPError(f"{', '.join(files)}: parameter '{comp}.{k}': the {comp} FMU ({inst.path.name}) has no "
                               f"parameter or start value '{k}'")


def print_ssp_inputs(inputs: SSPInputs) -> None:
    for p in inputs.parameter_sets:
        print(f"  parameter set {p['file']} ({p['name']!r}): {len(p['values'])} values applied last")
    if inputs.system:
        print(f"  system {inputs.system}: its store and ejector FMUs")

