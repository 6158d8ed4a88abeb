"""A case: a folder of plain files (case.toml + CSV tables + geometry), loaded and validated.

Nothing runs on an invalid case: ``load_case`` raises ``CaseError`` whose
message names the file, the field (or the CSV row and column) and what is
allowed.  Units are in the field names (``mass_kg``, ``altitude_ft``...); the
loader converts to SI once (core/units.py).  The models of case.toml are in
``case/schema.py``.

Layout of case.toml (see cases/f16_spice/case.toml for a documented example):

    [case]        name, description
    [fmus]        store, ejector: FMU files ("project:Store6DOF" = fmus/Store6DOF.fmu)
    [store]       mass and inertia, piston points
    [ejector]     manufacturer's curve CSV, stroke, nominal efficiency, wing mode
    [aero]        carriage / freestream CSV templates, reference area and length, blend
    [aircraft]    weight, wing area, lift slope: the trim angle of attack at a condition
    [geometry]    the geometry file and the variants it offers
    [configurations.NAME]  aircraft configurations: label, parts left out
    [nominal]     the default release condition
    [simulation]  end time, communication steps, stop distance, substeps
    [criteria]    success criteria, in inches (paper: 3 in nominal, 1 in sensitivity)
    [envelope]    the release envelope swept by campaigns
"""

from __future__ import annotations

import csv
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from ..core.bounds import bound_message, field_constraints
from ..core.errors import InputError
from ..core.files import read_text_file
from ..core.units import metres_from_feet
from ..geometry.shapes import ConvexPiece, GeometryError, Part
from ..geometry.cached import build_geometry_cached
from ..geometry.spec import load_geometry
from ..physics.aero_data import AeroData, load_aero
from ..physics.atmosphere import atmosphere
from ..physics.ejection import TABLE_POINTS
from ..physics.trim import trimmed_alpha_deg
from . import schema
from .schema import CaseFile, Condition

ROOT = Path(__file__).resolve().parent.parent.parent  # the project folder (fmus/ holds the built FMUs)


class CaseError(InputError):
    """An invalid case; the message names the file, the field and what is allowed."""


@dataclass(frozen=True)
class EjectorCurve:
    abscissa: str  # "extension" (m) or "time" (s)
    x: tuple[float, ...]
    F_fwd: tuple[float, ...]
    F_aft: tuple[float, ...]


@dataclass
class Case:
    """A loaded, validated case.  ``spec`` holds the TOML as pydantic models."""

    folder: Path
    file: Path
    spec: CaseFile
    ejector_curve: EjectorCurve
    geometry_file: Path
    fmu_store: Path
    fmu_ejector: Path
    variant_axes: tuple = ()  # the store variant axes its geometry file defines ("span", "canards", ...)
    _aero_cache: dict = field(default_factory=dict, repr=False)
    _aero_by_fields: dict = field(default_factory=dict, repr=False)  # what names the files -> data (aero_data)
    _geometry_cache: dict = field(default_factory=dict, repr=False)

    @property
    def name(self) -> str:
        return self.spec.case.name

    def condition(self, flags: dict | None = None, origin: str | None = None, **changes) -> Condition:
        """The nominal condition with some fields changed, validated.

        ``flags``: {condition field: the command-line flag that set it}; an error about one
        of those fields names the flag, not case.toml.  ``origin``: where the changes came from
        (a CTS file's condition line), named instead of case.toml."""
        data = self.spec.nominal.model_dump()
        data.update(changes)
        return validate_condition(self, data, source="condition", flags=flags, origin=origin)

    def aero_files(self, cond: Condition) -> tuple[Path, Path]:
        keys = {"configuration": cond.configuration, "span": cond.span, "canards": cond.canards, "wing": cond.wing}
        return (self.folder / self.spec.aero.carriage.format(**keys), self.folder / self.spec.aero.freestream.format(**keys))

    def aero_data(self, cond: Condition) -> AeroData:
        # looked up by what names the files, the folder, the patterns and the condition's fields
        # (every release asks: building the two paths cost more than the rest of the lookup; a
        # copy of the case, dataclasses.replace, shares the dict), loaded once per pair of files
        a = self.spec.aero
        named = (str(self.folder), a.carriage, a.freestream, cond.configuration, cond.span, cond.canards, cond.wing)
        data = self._aero_by_fields.get(named)
        if data is None:
            carr, free = self.aero_files(cond)
            key = (carr, free)
            if key not in self._aero_cache:
                self._aero_cache[key] = load_aero(carr, free, a.ref_area_m2, a.ref_length_m)
            data = self._aero_by_fields[named] = self._aero_cache[key]
        return data

    def alpha_A_deg(self, cond: Condition) -> float:
        """Aircraft angle of attack at the condition: given, or trimmed.

        Trim: lift = N W normal to the flight path, C_L = N W g / (qbar S),
        alpha_A = alpha_0L + C_L / C_L_alpha.  A weight change (paper Table 2,
        +-3000 lb) enters here as its alpha_A change.
        """
        if cond.alpha_deg is not None:
            return cond.alpha_deg
        ac = self.spec.aircraft
        atm = atmosphere(metres_from_feet(cond.altitude_ft))
        V = cond.mach * atm.speed_of_sound
        qbar = 0.5 * atm.density * V * V
        return trimmed_alpha_deg(ac.weight_kg + cond.aircraft_weight_delta_kg, cond.load_factor, qbar,
                                 ac.wing_area_m2, ac.lift_slope_per_deg, ac.zero_lift_alpha_deg)

    def geometry(self, cond: Condition) -> tuple[list[ConvexPiece], list[Part]]:
        """(store pieces in b, aircraft parts in A) for the condition's configuration and store variant."""
        key = (cond.configuration, cond.span, cond.canards, cond.wing)
        if key not in self._geometry_cache:
            conf = self.spec.configurations[cond.configuration]
            try:
                pick = {"span": cond.span, "canards": cond.canards, "wing_variant": cond.wing}
                # only the variant axes the geometry file defines (the Eglin store has none)
                pick = {k: (v if k in self.variant_axes else None) for k, v in pick.items()}
                store_pieces, parts = build_geometry_cached(self.geometry_file, with_tank=True, **pick)
            except GeometryError as err:
                raise CaseError(str(err)) from None
            names = {p.name for p in parts}
            unknown = [n for n in conf.without_parts if n not in names]
            if unknown:
                raise CaseError(f"{self.file}: field 'configurations.{cond.configuration}.without_parts': "
                                f"unknown part(s) {unknown}; parts are {sorted(names)}")
            parts = [p for p in parts if p.name not in conf.without_parts]
            self._geometry_cache[key] = (store_pieces, parts)
        return self._geometry_cache[key]

    def with_simulation(self, **changes) -> "Case":
        """A copy of the case with some [simulation] settings changed (validated)."""
        data = {**self.spec.simulation.model_dump(), **changes}
        try:
            simulation = type(self.spec.simulation)(**data)
        except ValidationError as err:
            raise CaseError(_pydantic_message(self.file, err, "simulation")) from None
        return dataclasses.replace(self, spec=self.spec.model_copy(update={"simulation": simulation}))


def _fmt_loc(loc) -> str:
    return ".".join(str(p) for p in loc)


def _pydantic_message(file: Path | str, err: ValidationError, prefix: str = "", flags: dict | None = None) -> str:
    model = getattr(schema, err.title, None)  # the model that failed (CaseFile, Condition, Simulation)
    lines = []
    for e in err.errors():
        loc = _fmt_loc(e["loc"])
        got = e.get("input")
        field0 = str(e["loc"][0]) if e["loc"] else ""
        # a bound broken, or NaN/inf: the field's whole range (core/bounds.py)
        e = {**e, "msg": bound_message(e, field_constraints(model, e["loc"])) or e["msg"]}
        if flags and field0 in flags:
            lines.append(f"{flags[field0]} {got!r}: {e['msg']}")
            continue
        where = f"{prefix}.{loc}" if prefix and loc else (prefix or loc)
        got_s = "" if isinstance(got, dict) else f" (got {got!r})"
        lines.append(f"{file}: field '{where}': {e['msg']}{got_s}")
    return "\n".join(lines)


def resolve_fmu(spec: str, folder: Path) -> Path:
    if spec.startswith("project:"):
        return ROOT / "fmus" / f"{spec.split(':', 1)[1]}.fmu"
    p = Path(spec)
    return p if p.is_absolute() else (folder / p).resolve()


def read_ejector_curve(path: Path) -> EjectorCurve:
    """The manufacturer's stiff-wing, 1 g curve: extension_m or time_s, F_fwd_N, F_aft_N ('#' comments)."""
    try:
        text = read_text_file(path, "ejector curve file (field 'ejector.curve')")
    except InputError as err:
        raise CaseError(str(err)) from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise CaseError(f"{path}: the ejector curve is empty; it needs a header extension_m (or time_s), F_fwd_N, "
                        f"F_aft_N and 8 to {TABLE_POINTS} rows")
    rows = list(csv.reader([line for _, line in lines]))
    cols = [c.strip() for c in rows[0]]
    absc = "extension_m" if "extension_m" in cols else "time_s" if "time_s" in cols else None
    missing = [c for c in ("F_fwd_N", "F_aft_N") if c not in cols]
    if absc is None or missing:
        raise CaseError(f"{path}: columns must be extension_m (or time_s), F_fwd_N, F_aft_N; found {cols}")
    data = {c: [] for c in (absc, "F_fwd_N", "F_aft_N")}
    for (line_no, _), row in zip(lines[1:], rows[1:]):
        if len(row) != len(cols):
            raise CaseError(f"{path}: line {line_no}: {len(row)} fields, the header has {len(cols)} ({cols})")
        for c in data:
            cell = row[cols.index(c)].strip()
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise CaseError(f"{path}: line {line_no}, column '{c}': not a finite number ({cell!r})")
            if c != absc and v < 0:
                raise CaseError(f"{path}: line {line_no}, column '{c}': a piston pushes, a force must be >= 0")
            data[c].append(v)
    return _checked_curve(path, absc, data, [n for n, _ in lines[1:]])


def _checked_curve(path: Path, absc: str, data: dict, line_nos: list) -> EjectorCurve:
    n = len(data[absc])
    if not 8 <= n <= TABLE_POINTS:
        raise CaseError(f"{path}: the curve needs 8 to {TABLE_POINTS} points (the ejector FMU's table), found {n}")
    x = np.array(data[absc])
    d = np.diff(x)
    if (d <= 0).any():
        r = int(np.flatnonzero(d <= 0)[0]) + 1
        raise CaseError(f"{path}: line {line_nos[r]}, column '{absc}': must be strictly increasing")
    if x[0] != 0.0:
        raise CaseError(f"{path}: line {line_nos[0]}, column '{absc}': the curve must start at 0")
    if max(data["F_fwd_N"]) == 0.0 and max(data["F_aft_N"]) == 0.0:
        raise CaseError(f"{path}: both piston forces are zero at every point: an ejector that never pushes "
                        f"(the curve is the manufacturer's stiff-wing force, N)")
    return EjectorCurve("extension" if absc == "extension_m" else "time", tuple(x.tolist()),
                        tuple(data["F_fwd_N"]), tuple(data["F_aft_N"]))


def case_path(case_file: Path, value: str, field: str, allow_external: bool) -> Path:
    """A path a case gives (``field`` of case.toml), resolved against the case folder.

    Paths must stay inside the case folder, so that a case is a self-contained folder that
    can be copied, archived and fingerprinted; a path that leaves it (an absolute path
    elsewhere, or ``..`` escaping it) is refused unless the case sets
    ``[case] allow_external_paths = true``."""
    folder = case_file.parent.resolve()
    p = Path(value)
    resolved = (folder / p).resolve()
    if not allow_external and folder not in (resolved, *resolved.parents):
        raise CaseError(f"{case_file}: field '{field}': {value!r} points outside the case folder {folder}; paths in a "
                        f"case are relative to its folder and stay inside it (to allow this, set [case] "
                        f"allow_external_paths = true)")
    return resolved


def validate_condition(case: Case, data: dict, source: str = "condition", flags: dict | None = None,
                       origin: str | None = None) -> Condition:
    """A condition dict validated against the schema and the case's variants (``flags``,
    ``origin``: as in Case.condition)."""
    where = origin or case.file
    try:
        cond = Condition(**data)
    except ValidationError as err:
        raise CaseError(_pydantic_message(where, err, source, flags)) from None
    g = case.spec.geometry
    checks = [
        ("configuration", cond.configuration, list(case.spec.configurations)),
        ("span", cond.span, g.spans),
        ("canards", cond.canards, g.canards),
        ("wing", cond.wing, g.wing_variants),
    ]
    for fname, val, allowed in checks:
        if val not in allowed:
            if flags and fname in flags:
                raise CaseError(f"{flags[fname]} {val!r}: unknown; allowed {allowed} (case {case.file})")
            raise CaseError(f"{where}: field '{source}.{fname}': unknown value {val!r}; allowed {allowed}")
    return cond


def _read_case_file(folder: str | Path) -> tuple[Path, CaseFile]:
    folder = Path(folder)
    file = folder if folder.is_file() else folder / "case.toml"
    try:
        text = read_text_file(file, "case file")
    except InputError as err:
        raise CaseError(str(err)) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise CaseError(f"{file}: not valid TOML: {err}") from None
    try:
        return file, CaseFile(**raw)
    except ValidationError as err:
        raise CaseError(_pydantic_message(file, err)) from None


def _check_geometry(file: Path, spec: CaseFile, geometry_file: Path):
    """The geometry file loads, and every part and variant the case names is in it; returns its
    validated spec (geometry/spec.py GeometrySpec)."""
    try:
        gspec = load_geometry(geometry_file)[0]
    except GeometryError as err:
        raise CaseError(str(err)) from None
    for i, part in enumerate(gspec.aircraft.parts):
        for j, sh in enumerate(part.shapes):
            if getattr(sh, "kind", None) == "stl":
                case_path(geometry_file, sh.path, f"aircraft.parts[{i}].shapes[{j}].path' of {geometry_file.name} '",
                          spec.case.allow_external_paths)
    part_names = [p.name for p in gspec.aircraft.parts]
    unknown = [n for n in spec.criteria.monitored_only if n not in part_names]
    if unknown:
        raise CaseError(f"{file}: field 'criteria.monitored_only': unknown part(s) {unknown}; the geometry "
                        f"{geometry_file.name} has {part_names}")
    for cname, conf in spec.configurations.items():
        unknown = [n for n in conf.without_parts if n not in part_names]
        if unknown:
            raise CaseError(f"{file}: field 'configurations.{cname}.without_parts': unknown part(s) {unknown}; "
                            f"the geometry {geometry_file.name} has {part_names}")
    for axis, fname, values in (("span", "spans", spec.geometry.spans), ("canards", "canards", spec.geometry.canards),
                                ("wing_variant", "wing_variants", spec.geometry.wing_variants)):
        va = gspec.store.variants.get(axis)
        if va is not None:
            bad = [v for v in values if v not in va.options]
            if bad:
                raise CaseError(f"{file}: field 'geometry.{fname}': {bad} not defined in {geometry_file.name} "
                                f"store.variants.{axis} (options {list(va.options)})")
    return gspec


def _check_aero_tables(case: Case) -> None:
    """Every aero table a configuration/span/canard combination names exists, stays in the case
    folder and is valid; the nominal Mach and alpha_A lie inside it."""
    spec, file = case.spec, case.file
    for cname in spec.configurations:
        for span in spec.geometry.spans:
            for can in spec.geometry.canards:
                cond = replace_condition(spec.nominal, configuration=cname, span=span, canards=can)
                carr, free = case.aero_files(cond)
                for p, what in ((carr, "aero.carriage"), (free, "aero.freestream")):
                    case_path(file, str(p), what, spec.case.allow_external_paths)
                    if not p.is_file():
                        raise CaseError(f"{file}: field '{what}': {p} not found (configuration {cname}, span {span}, "
                                        f"canards {can})")
                try:
                    case.aero_data(cond)
                except ValueError as err:
                    raise CaseError(str(err)) from None
    check_condition_in_data(case, spec.nominal, "nominal")


def load_case(folder: str | Path) -> Case:
    """Load and validate a case folder (or its case.toml)."""
    file, spec = _read_case_file(folder)
    folder = file.parent
    allow = spec.case.allow_external_paths
    curve_file = case_path(file, spec.ejector.curve, "ejector.curve", allow)
    curve = read_ejector_curve(curve_file)
    if curve.abscissa == "extension" and curve.x[-1] < spec.ejector.stroke_m - 1e-12:
        raise CaseError(f"{curve_file}: the extension curve ends at {curve.x[-1]} m, "
                        f"before the stroke {spec.ejector.stroke_m} m (field 'ejector.stroke_m')")
    geometry_file = case_path(file, spec.geometry.file, "geometry.file", allow)
    if not geometry_file.is_file():
        raise CaseError(f"{file}: field 'geometry.file': {geometry_file} not found")
    gspec = _check_geometry(file, spec, geometry_file)
    fmus = {}
    for role in ("store", "ejector"):
        value = getattr(spec.fmus, role)
        fmus[role] = (resolve_fmu(value, folder) if value.startswith("project:")
                      else case_path(file, value, f"fmus.{role}", allow))
    case = Case(folder=folder, file=file, spec=spec, ejector_curve=curve, geometry_file=geometry_file,
                fmu_store=fmus["store"], fmu_ejector=fmus["ejector"],
                variant_axes=tuple(gspec.store.variants))
    validate_condition(case, spec.nominal.model_dump(), "nominal")
    if spec.envelope is not None:
        env = spec.envelope
        for c in env.configurations or []:
            if c not in spec.configurations:
                raise CaseError(f"{file}: field 'envelope.configurations': unknown {c!r}; allowed {list(spec.configurations)}")
        for s in env.spans or []:
            if s not in spec.geometry.spans:
                raise CaseError(f"{file}: field 'envelope.spans': unknown {s!r}; allowed {spec.geometry.spans}")
    _check_aero_tables(case)
    return case


def replace_condition(cond: Condition, **changes) -> Condition:
    data = cond.model_dump()
    data.update(changes)
    return Condition(**data)


TRIM_FIELDS = ("mach", "altitude_ft", "load_factor", "aircraft_weight_delta_kg")


def check_condition_in_data(case: Case, cond: Condition, source: str = "condition", flags: dict | None = None) -> None:
    """Mach and alpha_A inside the aerodynamic data (``flags``: as in Case.condition: an error about
    a value a flag set names the flag)."""
    flags = flags or {}
    data = case.aero_data(cond)
    lo, hi = data.mach_range
    if not lo <= cond.mach <= hi:
        tables = f"{Path(data.carriage_source).name}, {Path(data.freestream_source).name}"
        if "mach" in flags:
            raise CaseError(f"{flags['mach']} {cond.mach:g}: outside the aerodynamic data [{lo:g}, {hi:g}] ({tables})")
        raise CaseError(f"{case.file}: field '{source}.mach' = {cond.mach} is outside the aerodynamic data [{lo}, {hi}]")
    a = case.alpha_A_deg(cond)
    alo, ahi = (math.degrees(v) for v in data.alpha_range)
    if not alo - 1e-9 <= a <= ahi + 1e-9:
        if "alpha_deg" in flags:
            raise CaseError(f"{flags['alpha_deg']} {a:g}: outside the carriage data [{alo:g}, {ahi:g}] deg "
                            f"({Path(data.carriage_source).name})")
        given = [f"{flags[f]} {getattr(cond, f):g}" for f in TRIM_FIELDS if f in flags]
        if given:
            raise CaseError(f"the aircraft angle of attack trimmed for {', '.join(given)} is {a:.3f} deg, outside the "
                            f"carriage data [{alo:g}, {ahi:g}] deg ({Path(data.carriage_source).name}); give --alpha "
                            f"or change the condition")
        raise CaseError(f"{case.file}: field '{source}.alpha_deg': alpha_A = {a:.3f} deg is outside the carriage data "
                        f"[{alo:g}, {ahi:g}] deg")
