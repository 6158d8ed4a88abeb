"""What a value outside a field's bounds is told: the field's whole allowed range, and that NaN
or infinity is no number at all.

pydantic reports the one bound a value broke ("Input should be less than 3"), and NaN breaks
every bound, so ``mach = nan`` read "should be less than 3".  ``bound_message`` turns a pydantic
error on a field bounded on both sides into "Input should be less than 3; allowed > 0.05 and < 3",
and one on NaN or infinity into "must be a finite number, allowed ...", from the field's own
constraints (``field_constraints`` finds them under a model).  The case loader
(case/loader.py) and the geometry loader (geometry/spec.py) say it so.
"""

from __future__ import annotations

import math
import types
import typing

from annotated_types import Ge, Gt, Le, Lt

BOUND_ERRORS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "finite_number")


def range_text(constraints) -> str:
    """'> 0 and <= 20000' of annotated-types constraints ('' when there are no bounds)."""
    lo = hi = ""
    for c in constraints:
        if isinstance(c, Gt):
            lo = f"> {c.gt:g}"
        elif isinstance(c, Ge):
            lo = f">= {c.ge:g}"
        elif isinstance(c, Lt):
            hi = f"< {c.lt:g}"
        elif isinstance(c, Le):
            hi = f"<= {c.le:g}"
    return " and ".join(t for t in (lo, hi) if t)


def field_bounds(model, name: str) -> tuple[float | None, bool, float | None, bool]:
    """(low, low excluded, high, high excluded) of a pydantic model's numeric field ``name``, from
    its own constraints (None: no bound on that side): what a check made before a model is built
    (a flag, an FMU parameter) allows, the same as the model."""
    lo = hi = None
    lo_open = hi_open = False
    for c in model.model_fields[name].metadata:
        if isinstance(c, (Gt, Ge)):
            lo, lo_open = float(c.gt if isinstance(c, Gt) else c.ge), isinstance(c, Gt)
        elif isinstance(c, (Lt, Le)):
            hi, hi_open = float(c.lt if isinstance(c, Lt) else c.le), isinstance(c, Lt)
    return lo, lo_open, hi, hi_open


def _constraints_of(args) -> list:
    out = []
    for a in args:
        out += list(getattr(a, "metadata", None) or ([a] if isinstance(a, (Gt, Ge, Lt, Le)) else []))
    return out


def _members(tp) -> list:
    return [a for a in typing.get_args(tp) if a is not type(None)]


def field_constraints(model, loc) -> list:
    """The bounds (annotated-types constraints) of the field at a pydantic error location ``loc``
    below ``model`` ([] when the location is not found or has none)."""
    tp, found = model, []
    for item in loc:
        while True:  # unwrap Annotated (keep its bounds) and optional or tagged unions
            origin = typing.get_origin(tp)
            if origin is typing.Annotated:
                found, tp = found + _constraints_of(typing.get_args(tp)[1:]), typing.get_args(tp)[0]
            elif origin in (typing.Union, types.UnionType) and len(_members(tp)) == 1:
                tp = _members(tp)[0]
            else:
                break
        if isinstance(tp, type) and hasattr(tp, "model_fields"):
            info = tp.model_fields.get(item) if isinstance(item, str) else None
            if info is None:
                return []
            tp, found = info.annotation, list(info.metadata)
        elif typing.get_origin(tp) in (typing.Union, types.UnionType):  # a tagged union: the tag is the item
            tagged = [m for m in _members(tp) if getattr(m, "model_fields", {}).get("kind") is not None
                      and typing.get_args(m.model_fields["kind"].annotation) == (item,)]
            if not tagged:
                return []
            tp, found = tagged[0], []
        elif typing.get_origin(tp) in (list, tuple, dict):
            args = typing.get_args(tp)
            tp, found = (args[-1] if typing.get_origin(tp) is dict else args[0] if args else None), []
        else:
            return []
    while typing.get_origin(tp) is typing.Annotated:
        found, tp = found + _constraints_of(typing.get_args(tp)[1:]), typing.get_args(tp)[0]
    return found


def bound_message(error: dict, constraints) -> str | None:
    """What to say instead of pydantic's message for a value outside a bounded field (None: keep
    pydantic's): 'must be a finite number, allowed ...' for NaN and infinities, pydantic's and
    '; allowed ...' for a value outside a field bounded on both sides;
    and 'allowed true or false' for a strict bool given something else."""
    got = error.get("input")
    if error.get("type") == "bool_type":  # a strict bool (StrictBool) given "yes" or 1
        return "allowed true or false (a TOML boolean, unquoted)"
    rng = range_text(constraints)
    if isinstance(got, float) and not math.isfinite(got):
        return "must be a finite number" + (f", allowed {rng}" if rng else "")
    if error.get("type") in BOUND_ERRORS and " and " in rng:  # one bound: pydantic's message says it all
        return f"{error['msg']}; allowed {rng}"
    return None
