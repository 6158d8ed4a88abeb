"""The geometry file (TOML): store and aircraft parts as parametric shapes, validated.

A geometry file describes the store (a body of revolution with its lifting
surfaces, in stations aft of the nose, and the variant axes such as span S0/S1/S2)
and the aircraft parts near the station (panels, boxes, carriers such as a
missile or a tank, STL files), in frame A.  ``build_geometry`` turns it into the
convex pieces of ``shapes.py``.  Every error names the file, the field and what is
allowed.  Lengths in metres; angles in degrees in the file (fields ``*_deg``).
"""

from __future__ import annotations

import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Mapping, Sequence, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator


from ..core.bounds import bound_message, field_constraints
from ..core.errors import InputError
from ..core.files import read_text_file
from .shapes import (DEFAULT_MAX_SURFACE_ERROR, ConvexPiece, GeometryError, Part, body_of_revolution, box_piece, carrier_surface_panels,
                     cone_profile, cylinder_profile, join_profiles, lifting_surface_panel, tangent_ogive_profile)

# --------------------------------------------------------------------------------------
# Geometry description (TOML) -> validated model
# --------------------------------------------------------------------------------------

MIN_SURFACE_ERROR = 1e-5  # m, the smallest max_surface_error (GeometrySpec)
PositiveLength = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeLength = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Vector3 = tuple[Finite, Finite, Finite]
Identifier = Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$")]
Angle_deg = Annotated[float, Field(gt=-85, lt=85)]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TangentOgiveNose(_Spec):
    """Nose ogive from ``tip_radius`` (0 = sharp) up to ``radius`` over ``length``."""

    kind: Literal["tangent_ogive_nose"]
    length: PositiveLength
    radius: PositiveLength
    tip_radius: NonNegativeLength = 0.0

    @model_validator(mode="after")
    def _tip_below_radius(self):
        if self.tip_radius >= self.radius:
            raise ValueError(f"tip_radius ({self.tip_radius}) must be < radius ({self.radius})")
        return self


class TangentOgiveTail(_Spec):
    """Tail ogive (tangent to the preceding cylinder) down to ``end_radius``."""

    kind: Literal["tangent_ogive_tail"]
    length: PositiveLength
    end_radius: NonNegativeLength
    radius: PositiveLength | None = None  # start radius; default: where the previous segment ends


class CylinderSegment(_Spec):
    kind: Literal["cylinder"]
    length: PositiveLength
    radius: PositiveLength | None = None  # default: where the previous segment ends


class ConeSegment(_Spec):
    """Conical frustum (cone, boat-tail) from the current radius to ``end_radius``."""

    kind: Literal["cone"]
    length: PositiveLength
    end_radius: NonNegativeLength
    radius: NonNegativeLength | None = None  # start radius; default: where the previous segment ends


class PointsSegment(_Spec):
    """Free polyline: ``stations`` (m aft of the segment start) and ``radii``."""

    kind: Literal["points"]
    stations: list[NonNegativeLength] = Field(min_length=2)
    radii: list[NonNegativeLength] = Field(min_length=2)

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.stations) != len(self.radii):
            raise ValueError(f"stations ({len(self.stations)}) and radii ({len(self.radii)}) differ in length")
        if any(b < a for a, b in zip(self.stations, self.stations[1:])):
            raise ValueError("stations must not decrease")
        return self


ProfileSegment = Annotated[
    Union[TangentOgiveNose, TangentOgiveTail, CylinderSegment, ConeSegment, PointsSegment], Field(discriminator="kind")
]


class BodySpec(_Spec):
    """Body of revolution: profile segments laid end to end from the nose (station 0)."""

    segments: list[ProfileSegment] = Field(min_length=1)
    n_facets: Annotated[int, Field(ge=8, le=512)] | None = None
    # One convex piece per segment instead of one for the whole (concave) profile:
    # faster clearance for long bodies such as tanks (see body_of_revolution).
    split_at_segment_joins: bool = False


class SurfaceSpec(_Spec):
    """One set of identical panels around a body (canards, wings or fins)."""

    name: Identifier
    le_station: NonNegativeLength  # root leading edge, m aft of the nose
    root_chord: PositiveLength
    tip_chord: NonNegativeLength
    semispan: PositiveLength  # exposed, root to tip
    le_sweep_deg: Angle_deg
    thickness: PositiveLength
    tip_thickness: PositiveLength | None = None
    roll_angles_deg: list[Finite] = Field(min_length=1)
    root_radius: NonNegativeLength | None = None  # default: smallest body radius under the root chord
    tip_trim_chord: NonNegativeLength = 0.0
    tip_trim_span: NonNegativeLength = 0.0
    shift_forward: Finite = 0.0

    @model_validator(mode="after")
    def _trim_fits(self):
        if (self.tip_trim_chord > 0) != (self.tip_trim_span > 0):
            raise ValueError("tip_trim_chord and tip_trim_span must both be > 0 (trimmed) or both 0")
        if self.tip_trim_chord > self.tip_chord or self.tip_trim_span >= self.semispan:
            raise ValueError(
                f"the trim must fit the tip: tip_trim_chord <= tip_chord ({self.tip_chord}), "
                f"tip_trim_span < semispan ({self.semispan})"
            )
        return self


class VariantAxis(_Spec):
    """Alternatives along one axis (e.g. span S0/S1/S2): option -> surface -> field overrides."""

    default: str
    options: dict[str, dict[Identifier, dict[str, Any]]] = Field(min_length=1)

    @model_validator(mode="after")
    def _default_exists(self):
        if self.default not in self.options:
            raise ValueError(f"default {self.default!r} is not one of the options {sorted(self.options)}")
        return self


class StoreSpec(_Spec):
    """The released store, built in frame b (origin at ``cg_station`` aft of the nose, inside the body:
    0 < cg_station < the body length, checked by ``load_geometry``)."""

    name: Identifier
    cg_station: PositiveLength
    body: BodySpec
    surfaces: list[SurfaceSpec] = []
    variants: dict[Literal["span", "canards", "wing_variant"], VariantAxis] = {}


class PanelShape(_Spec):
    """A lifting surface / slab / plate given directly in frame A (see ``lifting_surface_panel``)."""

    kind: Literal["panel"]
    name: Identifier
    root_le: Vector3
    chord_direction: Vector3 = (1.0, 0.0, 0.0)  # A: X is rearward = downstream
    span_direction: Vector3
    root_chord: PositiveLength
    tip_chord: NonNegativeLength
    semispan: PositiveLength
    le_sweep_deg: Angle_deg
    thickness: PositiveLength
    tip_thickness: PositiveLength | None = None
    tip_trim_chord: NonNegativeLength = 0.0
    tip_trim_span: NonNegativeLength = 0.0


class BoxShape(_Spec):
    """An axis-aligned box in frame A."""

    kind: Literal["box"]
    name: Identifier
    center: Vector3
    size: tuple[PositiveLength, PositiveLength, PositiveLength]


class CarrierShape(_Spec):
    """A body of revolution with surfaces (missile, tank) placed in frame A by its nose."""

    kind: Literal["carrier"]
    name: Identifier
    nose: Vector3  # frame A, m
    axis: Vector3 = (1.0, 0.0, 0.0)  # nose -> tail in A (rearward)
    right: Vector3 = (0.0, 1.0, 0.0)  # the carrier's roll-0 side in A
    body: BodySpec
    surfaces: list[SurfaceSpec] = []


class StlShape(_Spec):
    """Convex hulls of the connected components of an STL file (path relative to the TOML file)."""

    kind: Literal["stl"]
    name: Identifier
    path: str
    scale: PositiveLength = 1.0
    translation: Vector3 = (0.0, 0.0, 0.0)


Shape = Annotated[Union[PanelShape, BoxShape, CarrierShape, StlShape], Field(discriminator="kind")]


class PartSpec(_Spec):
    name: Identifier
    group: Identifier | None = None  # e.g. "tank": removed by build_geometry(with_tank=False)
    shapes: list[Shape] = Field(min_length=1)


class AircraftSpec(_Spec):
    parts: list[PartSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique_names(self):
        names = [p.name for p in self.parts]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"part names must be unique, repeated: {dup}")
        return self


class GeometrySpec(_Spec):
    """A whole geometry file: the store (frame b) and the aircraft parts (frame A)."""

    title: str = ""
    # >= 1e-5 m (0.0004 in, below the 0.001 in distances are given to): a body's facets and profile
    # points grow as 1/sqrt of it, its hull as 1/it (1e-5 m: 448 facets on the 0.395 m tank, 5 s for a
    # 0.3 s release; 1e-12 m took 24 GB)
    max_surface_error: Annotated[float, Field(ge=MIN_SURFACE_ERROR, le=1e-3)] = DEFAULT_MAX_SURFACE_ERROR
    store: StoreSpec
    aircraft: AircraftSpec


# ---- error messages that name the file, the field and what is allowed -------------


def _unwrap(tp: Any) -> Any:
    while typing.get_origin(tp) is Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _step_into(tp: Any, item: Any) -> Any:
    """The type found one location step below ``tp`` (field name, list index or union tag)."""
    tp = _unwrap(tp)
    origin = typing.get_origin(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return tp.model_fields[item].annotation if item in tp.model_fields else None
    if origin in (Union, types.UnionType):
        members = [_unwrap(a) for a in typing.get_args(tp) if a is not type(None)]
        for m in members:
            if isinstance(m, type) and issubclass(m, BaseModel) and "kind" in m.model_fields:
                if typing.get_args(m.model_fields["kind"].annotation) == (item,):
                    return m  # the tag pydantic inserts for a discriminated union
        if len(members) == 1:
            return _step_into(members[0], item)
        return None
    if origin in (list, tuple):
        return typing.get_args(tp)[0]
    if origin is dict:
        return typing.get_args(tp)[1]
    return None


def _type_at(loc: tuple, root: type[BaseModel] = GeometrySpec) -> Any:
    tp: Any = root
    for item in loc:
        if tp is None:
            return None
        tp = _step_into(tp, item)
    tp = _unwrap(tp) if tp is not None else None
    if typing.get_origin(tp) in (Union, types.UnionType):
        members = [_unwrap(a) for a in typing.get_args(tp) if a is not type(None)]
        if len(members) == 1:
            tp = members[0]
    return tp


def _model_at(loc: tuple) -> type[BaseModel] | None:
    """The pydantic model that owns the last field of ``loc`` (for 'allowed fields' hints)."""
    tp = _type_at(loc[:-1])
    return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None


def _allowed_kinds(loc: tuple) -> list[str]:
    """The 'kind' tags allowed at ``loc`` (a discriminated-union position)."""
    tp = _type_at(loc)
    kinds = []
    for m in typing.get_args(tp) if typing.get_origin(tp) in (Union, types.UnionType) else ():
        m = _unwrap(m)
        if isinstance(m, type) and issubclass(m, BaseModel) and "kind" in m.model_fields:
            kinds += list(typing.get_args(m.model_fields["kind"].annotation))
    return kinds


def _format_loc(loc: tuple, raw: Any) -> str:
    """'aircraft.parts[2](tank600).shapes[0].body' from a pydantic location."""
    out = ""
    node = raw
    for item in loc:
        if isinstance(item, int):
            out += f"[{item}]"
            node = node[item] if isinstance(node, list) and item < len(node) else None
            if isinstance(node, Mapping) and isinstance(node.get("name"), str):
                out += f"({node['name']})"
        else:
            if isinstance(node, Mapping) and item not in node and node.get("kind") == item:
                continue  # the discriminated-union tag pydantic inserts; the kind is in the field text anyway
            out += f".{item}" if out else str(item)
            node = node.get(item) if isinstance(node, Mapping) else None
    return out or "(top level)"


def _validation_error(exc: ValidationError, raw: Mapping, source: str) -> GeometryError:
    lines = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        where = _format_loc(loc, raw)
        msg = err["msg"]
        better = bound_message(err, field_constraints(GeometrySpec, loc))  # the whole range (core/bounds.py)
        if better is not None:
            msg = better
        elif err["type"] == "extra_forbidden":
            owner = _model_at(loc)
            allowed = ", ".join(owner.model_fields) if owner else "see the schema"
            msg = f"unknown field; allowed here: {allowed}"
        elif err["type"] == "missing":
            msg = "missing item" if isinstance(loc[-1], int) else "required field is missing"
        elif err["type"] == "union_tag_not_found":
            kinds = _allowed_kinds(loc)
            msg = "needs a 'kind'" + (f"; allowed: {', '.join(repr(k) for k in kinds)}" if kinds else "")
        if err["type"] not in ("missing", "extra_forbidden") and "input" in err:
            shown = repr(err["input"])
            msg += f" (got {shown if len(shown) < 60 else shown[:57] + '...'})"
        lines.append(f"  - field '{where}': {msg}")
    return GeometryError(f"{source}: invalid geometry description:\n" + "\n".join(lines))


def _read_source(source: str | Path | Mapping, source_name: str | None) -> tuple[dict, str, Path | None]:
    if isinstance(source, Mapping):
        return dict(source), source_name or "<geometry dict>", None
    path = Path(source)
    try:
        raw = tomllib.loads(read_text_file(path, "geometry file"))
    except InputError as exc:
        raise GeometryError(str(exc)) from None
    except tomllib.TOMLDecodeError as exc:
        raise GeometryError(f"{path}: not valid TOML: {exc}") from None
    return raw, source_name or str(path), path.parent


def _apply_overrides(raw: dict, axis: str, option: str, source: str) -> dict:
    """A deep-enough copy of ``raw`` with the store surfaces overridden by one variant option."""
    overrides = raw["store"]["variants"][axis]["options"][option]
    surfaces = [dict(s) for s in raw["store"].get("surfaces", [])]
    by_name = {s.get("name"): s for s in surfaces}
    for sname, fields in overrides.items():
        if sname not in by_name:
            raise GeometryError(
                f"{source}: field 'store.variants.{axis}.options.{option}.{sname}': no store surface of that name; "
                f"surfaces are: {', '.join(str(n) for n in by_name)}"
            )
        by_name[sname].update(fields)
    store = dict(raw["store"])
    store["surfaces"] = surfaces
    return {**raw, "store": store}


def load_geometry(source: str | Path | Mapping, source_name: str | None = None) -> tuple[GeometrySpec, dict, str, Path | None]:
    """Read and validate a geometry description (TOML path or dict already loaded).

    Every variant option is validated too, so a bad S2 or "modified" entry is
    reported even when another variant is built.  Returns (spec, raw dict,
    source name used in messages, directory for relative STL paths).
    """
    raw, name, base = _read_source(source, source_name)
    try:
        spec = GeometrySpec.model_validate(raw)
    except ValidationError as exc:
        raise _validation_error(exc, raw, name) from None
    length = body_length(spec.store.body)
    if not spec.store.cg_station < length:  # the origin of frame b, and the store's mass centre
        raise GeometryError(f"{name}: field 'store.cg_station': {spec.store.cg_station:g}: allowed > 0 and < "
                            f"{length:g} m, inside the store body (its length: the segments of store.body)")
    for axis, va in spec.store.variants.items():
        for option in va.options:
            variant_raw = _apply_overrides(raw, axis, option, name)
            try:
                GeometrySpec.model_validate(variant_raw)
            except ValidationError as exc:
                err = _validation_error(exc, variant_raw, name)
                raise GeometryError(f"{err} [with store.variants.{axis} = {option!r}]") from None
    return spec, raw, name, base


def body_length(body: BodySpec) -> float:
    """The length (m) of a body of revolution, nose to tail: its segments laid end to end."""
    return float(sum(seg.stations[-1] if isinstance(seg, PointsSegment) else seg.length for seg in body.segments))


def _profile(body: BodySpec, max_error: float) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Station (m aft of the nose) and radius arrays of a body spec, and the segment joins."""
    parts = []
    x0 = 0.0
    r_now: float | None = None
    joins = []
    for seg in body.segments:
        if isinstance(seg, TangentOgiveNose):
            x, r = tangent_ogive_profile(seg.length, seg.radius, seg.tip_radius, x0, reverse=False, max_error=max_error)
        elif isinstance(seg, PointsSegment):
            x, r = x0 + np.array(seg.stations), np.array(seg.radii)
        else:
            start = seg.radius if seg.radius is not None else r_now
            if start is None:
                raise GeometryError(f"a {seg.kind} segment that starts the body needs 'radius'")
            if isinstance(seg, CylinderSegment):
                x, r = cylinder_profile(seg.length, start, x0)
            elif isinstance(seg, ConeSegment):
                x, r = cone_profile(seg.length, start, seg.end_radius, x0)
            else:
                if not seg.end_radius < start:
                    raise GeometryError(f"tangent_ogive_tail: end_radius ({seg.end_radius}) must be < start radius ({start})")
                x, r = tangent_ogive_profile(seg.length, start, seg.end_radius, x0, reverse=True, max_error=max_error)
        parts.append((x, r))
        x0, r_now = float(x[-1]), float(r[-1])
        joins.append(x0)
    x, r = join_profiles(*parts)
    return x, r, joins[:-1]


def _carrier_pieces(
    body: BodySpec,
    surfaces: Sequence[SurfaceSpec],
    *,
    nose: np.ndarray,
    axis: np.ndarray,
    right: np.ndarray,
    body_name: str,
    prefix: str,
    max_error: float,
    where: str,
) -> list[ConvexPiece]:
    try:
        x, r, joins = _profile(body, max_error)
        pieces = body_of_revolution(
            body_name,
            x,
            r,
            origin=nose,
            axis=axis,
            n_facets=body.n_facets,
            max_surface_error=max_error,
            right=right,
            split_stations=joins if body.split_at_segment_joins else (),
        )
        for sf in surfaces:
            if sf.root_radius is not None:
                root_radius = sf.root_radius
            else:
                # Smallest radius under the root chord, so the root never floats off the body.
                s0 = sf.le_station - sf.shift_forward
                s1 = s0 + sf.root_chord
                under = np.interp(np.linspace(s0, s1, 21), x, r)
                root_radius = float(under.min())
            pieces += carrier_surface_panels(
                f"{prefix}{sf.name}",
                nose=nose,
                axis=axis,
                right=right,
                le_station=sf.le_station,
                root_radius=root_radius,
                roll_angles=[math.radians(a) for a in sf.roll_angles_deg],
                root_chord=sf.root_chord,
                tip_chord=sf.tip_chord,
                semispan=sf.semispan,
                le_sweep=math.radians(sf.le_sweep_deg),
                thickness=sf.thickness,
                tip_thickness=sf.tip_thickness,
                tip_trim_chord=sf.tip_trim_chord,
                tip_trim_span=sf.tip_trim_span,
                shift_forward=sf.shift_forward,
            )
    except GeometryError as exc:
        raise GeometryError(f"{where}: {exc}") from None
    return pieces


def _shape_pieces(sh, err: float, where: str, base: Path | None) -> list[ConvexPiece]:
    """The convex pieces of one aircraft-part shape (frame A)."""
    if isinstance(sh, PanelShape):
        return [lifting_surface_panel(
            sh.name,
            root_le=sh.root_le,
            chord_direction=sh.chord_direction,
            span_direction=sh.span_direction,
            root_chord=sh.root_chord,
            tip_chord=sh.tip_chord,
            semispan=sh.semispan,
            le_sweep=math.radians(sh.le_sweep_deg),
            thickness=sh.thickness,
            tip_thickness=sh.tip_thickness,
            tip_trim_chord=sh.tip_trim_chord,
            tip_trim_span=sh.tip_trim_span,
        )]
    if isinstance(sh, BoxShape):
        return [box_piece(sh.name, sh.center, sh.size)]
    if isinstance(sh, CarrierShape):
        return _carrier_pieces(
            sh.body,
            sh.surfaces,
            nose=np.array(sh.nose),
            axis=np.array(sh.axis) / np.linalg.norm(sh.axis),
            right=np.array(sh.right),
            body_name=f"{sh.name}_body",
            prefix=f"{sh.name}_",
            max_error=err,
            where=where,
        )
    from .stl import load_stl_part  # here: it brings trimesh, which only STL shapes need

    stl_path = Path(sh.path)  # StlShape
    if not stl_path.is_absolute() and base is not None:
        stl_path = base / stl_path
    return list(load_stl_part(stl_path, sh.name, sh.scale, sh.translation).pieces)


def build_geometry(
    source: str | Path | Mapping,
    span: str | None = None,
    canards: str | None = None,
    wing_variant: str | None = None,
    with_tank: bool = True,
    source_name: str | None = None,
) -> tuple[list[ConvexPiece], list[Part]]:
    """Store pieces (frame b) and aircraft parts (frame A) from a geometry description.

    ``source``: path of a geometry TOML file, or the dict already loaded from
    one (then ``source_name`` names it in error messages).  ``span``,
    ``canards``, ``wing_variant`` pick options of the store's variant axes (e.g.
    "S0"/"S1"/"S2", "X4"/"H2", "baseline"/"modified"); None takes the file's
    default.  ``with_tank=False`` drops every part whose group is "tank".

    Raises ``GeometryError`` naming the file and the field for any bad input.
    """
    spec, raw, name, base = load_geometry(source, source_name)
    selections = {"span": span, "canards": canards, "wing_variant": wing_variant}
    for axis, option in selections.items():
        va = spec.store.variants.get(axis)
        if va is None:
            if option is not None:
                raise GeometryError(f"{name}: the store has no '{axis}' variants (store.variants.{axis}); pass {axis}=None")
            continue
        chosen = va.default if option is None else option
        if chosen not in va.options:
            raise GeometryError(
                f"{name}: {axis}={chosen!r} is not defined in store.variants.{axis}.options; allowed: {', '.join(va.options)}"
            )
        raw = _apply_overrides(raw, axis, chosen, name)
    spec = GeometrySpec.model_validate(raw)  # validated above; rebuilt with the chosen overrides
    err = spec.max_surface_error

    st = spec.store
    store_pieces = _carrier_pieces(
        st.body,
        st.surfaces,
        nose=np.array([st.cg_station, 0.0, 0.0]),  # frame b: nose is cg_station ahead of the CG
        axis=np.array([-1.0, 0.0, 0.0]),  # nose -> tail is -x_b
        right=np.array([0.0, 1.0, 0.0]),
        body_name="body",
        prefix="",
        max_error=err,
        where=f"{name}: store",
    )

    parts = []
    for i, ps in enumerate(spec.aircraft.parts):
        if not with_tank and ps.group == "tank":
            continue
        pieces: list[ConvexPiece] = []
        for j, sh in enumerate(ps.shapes):
            where = f"{name}: field 'aircraft.parts[{i}]({ps.name}).shapes[{j}]({sh.name})'"
            try:
                pieces += _shape_pieces(sh, err, where, base)
            except GeometryError as exc:
                msg = str(exc)
                raise GeometryError(msg if msg.startswith(where) else f"{where}: {msg}") from None
        parts.append(Part(ps.name, tuple(pieces)))
    return store_pieces, parts
