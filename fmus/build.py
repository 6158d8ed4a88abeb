"""Modelica -> FMI 2.0 co-simulation FMU, without OpenModelica (docs/DESIGN.md, "The FMU build").

    Modelica --pymoca--> CasADi DAE --BLT sort + linear block solve--> explicit
    xdot = ode(t, x, u, p), y = out(t, x, u, p) --CasADi CodeGenerator--> C
    + the project's generic FMI 2.0 CS shell (fmus/shell) + modelDescription.xml
    --gcc--> binaries/linux64/<model>.so --zip--> fmus/<model>.fmu

Usage:  python -m fmus.build [--force] [MODEL.mo ...]   (default: modelica/*.mo)

A model is rebuilt only when its source, this build, the shell or the
toolchain versions changed (a content hash kept beside the FMU).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import casadi
import casadi as ca
import fmpy
import numpy as np
import pymoca
import pymoca.backends.casadi.generator as gen
import pymoca.parser
from fmpy.validation import validate_fmu

from fmus.hoist import hoist
from fmus.model_description import UnitError, base_unit, model_description_xml
from orchestrator.core.files import atomic_write

ROOT = Path(__file__).resolve().parent.parent
MODELICA_DIR = ROOT / "modelica"
FMU_DIR = ROOT / "fmus"
SHELL_DIR = FMU_DIR / "shell"
BUILD_DIR = FMU_DIR / "build"

# Default internal RK4 substep per model (s); a parameter of every FMU.
DEFAULT_MAX_SUBSTEP = 1.0e-4
# What sources/ of an FMU holds: the shell (the one compilation unit: it includes the rest),
# the generated model, and the FMI 2.0 headers the shell includes, so it builds on its own.
SOURCE_FILES = ["fmi2_cs_shell.c"]
FMI2_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")


class ModelicaBuildError(Exception):
    """A model the build cannot turn into an FMU; the message names the model,
    the file and line, and the construct."""


# Constructs pymoca 0.12 cannot translate to CasADi (docs/DESIGN.md, "The FMU build").  Checked on
# the source text first so that the user gets a line number, not a traceback.
UNSUPPORTED = [
    (r"\bwhen\b", "when", "write events as smooth or if-expressions"),
    (r"\breinit\s*\(", "reinit()", "write end-stops as if-expressions"),
    (r"\bpre\s*\(", "pre()", "discrete memory is not supported"),
    (r"\binitial\s+equation\b", "initial equation", "give start values instead"),
    (r"\balgorithm\b", "algorithm section", "write equations"),
    (r"\bsmooth\s*\(", "smooth()", "write the expression itself"),
    (r"\bdelay\s*\(", "delay()", "not supported by the build"),
    (r"\bsample\s*\(", "sample()", "not supported by the build"),
    (r"\bedge\s*\(", "edge()", "not supported by the build"),
    (r"\bterminate\s*\(", "terminate()", "not supported by the build"),
    (r"\bassert\s*\(", "assert()", "not supported by the build"),
    (r"\b(Integer|Boolean|String)\s+\w", "non-Real variable", "use Real (0/1 for flags)"),
]


def _strip_comments_and_strings(src: str) -> str:
    """Blank out comments and string literals, keeping line structure."""
    out = []
    i, n = 0, len(src)
    while i < n:
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif src.startswith("/*", i):
            j = src.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in src[i:j]))
            i = j
        elif src[i] == '"':
            j = i + 1
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            j = min(j + 1, n)
            out.append("".join(ch if ch == "\n" else " " for ch in src[i:j]))
            i = j
        else:
            out.append(src[i])
            i += 1
    return "".join(out)


def _line_of(src: str, pos: int) -> int:
    return src.count("\n", 0, pos) + 1


def check_supported(src: str, path: Path, model: str) -> None:
    code = _strip_comments_and_strings(src)
    for pattern, name, hint in UNSUPPORTED:
        m = re.search(pattern, code)
        if m:
            line = _line_of(code, m.start())
            raise ModelicaBuildError(
                f"{path}:{line}: model {model}: '{name}' is not supported by the pymoca build ({hint})"
            )


def _patch_pymoca():
    """Teach pymoca's CasADi backend the elementary functions it lacks."""

    if not hasattr(ca.MX, "_storesep_noEvent"):
        ca.MX._storesep_noEvent = lambda self: self
    gen.OP_MAP.update(
        {
            "atan2": "__arctan2__",
            "asin": "arcsin",
            "acos": "arccos",
            "atan": "arctan",
            "noEvent": "_storesep_noEvent",
        }
    )
    return gen


@dataclass
class Var:
    name: str  # FMI name (arrays flattened as name[i], 1-based)
    kind: str  # parameter | input | state | output
    start: float = 0.0
    unit: str = ""
    description: str = ""
    is_output: bool = False


@dataclass
class Flat:
    model: str
    description: str
    params: list[Var] = field(default_factory=list)
    inputs: list[Var] = field(default_factory=list)
    states: list[Var] = field(default_factory=list)
    outputs: list[Var] = field(default_factory=list)  # derived (non-state) outputs
    ode: object = None  # casadi.Function (t, x, u, p) -> xdot
    out: object = None  # casadi.Function (t, x, u, p) -> y
    sym: tuple = ()  # the SX symbols (t, x, u, p)
    xdot_expr: object = None  # SX expressions of xdot and y
    y_expr: object = None


def _ast_metadata(tree, model):
    """unit and description of every declared symbol, from pymoca's AST."""
    cls = tree.classes[model]
    meta = {}
    for name, s in cls.symbols.items():
        unit = ""
        if s.class_modification is not None:
            for arg in s.class_modification.arguments:
                v = arg.value
                comp = getattr(v, "component", None)
                if comp is not None and getattr(comp, "name", None) == "unit":
                    mods = v.modifications
                    if mods:
                        unit = str(getattr(mods[0], "value", "") or "")
                if comp is None and hasattr(v, "arguments"):  # each unit = ...
                    for a2 in v.arguments:
                        c2 = getattr(a2.value, "component", None)
                        if c2 is not None and c2.name == "unit" and a2.value.modifications:
                            unit = str(a2.value.modifications[0].value)
        meta[name] = (unit, s.comment or "")
    return meta, (cls.comment or "")


def _flat_values(value, size):

    arr = np.atleast_1d(np.array(value, dtype=float)).ravel()
    if arr.size == 1 and size > 1:
        arr = np.full(size, arr[0])
    return [float(v) for v in arr]


def _pymoca_error(exc: Exception, src: str, path: Path, model: str) -> ModelicaBuildError:
    msg = str(exc).strip() or type(exc).__name__
    code = _strip_comments_and_strings(src)
    m = re.search(r"Unknown function (\w[\w.]*)", msg)
    line = None
    if m:
        hit = re.search(r"\b" + re.escape(m.group(1)) + r"\s*\(", code)
        if hit:
            line = _line_of(code, hit.start())
        construct = f"function '{m.group(1)}'"
    else:
        lm = re.search(r"line (\d+)", msg)
        line = int(lm.group(1)) if lm else None
        construct = msg.splitlines()[0][:200]
    where = f"{path}:{line}" if line else f"{path}"
    return ModelicaBuildError(f"{where}: model {model}: unsupported construct: {construct}")


def _parse(path: Path, model: str | None):
    """(pymoca CasADi model, {name: (unit, description)}, model description, model name)."""

    src = path.read_text()
    model = model or path.stem
    check_supported(src, path, model)
    gen = _patch_pymoca()
    try:
        tree = pymoca.parser.parse(src)
    except Exception as exc:  # pymoca/antlr syntax errors
        raise _pymoca_error(exc, src, path, model) from None
    if tree is None or model not in tree.classes:
        raise ModelicaBuildError(f"{path}: no model named '{model}' (classes: {sorted(tree.classes) if tree else []})")
    try:
        m = gen.generate(tree, model)
    except Exception as exc:
        raise _pymoca_error(exc, src, path, model) from None
    meta, model_doc = _ast_metadata(tree, model)
    return m, meta, model_doc, model


def _names(v, base):
    n = v.symbol.numel()
    return [base] if n == 1 else [f"{base}[{i + 1}]" for i in range(n)]


def _collect_variables(m, meta, flat: Flat, path: Path, model: str):
    """Parameters (Modelica bindings, arrays flattened), inputs and states into ``flat``;
    returns their CasADi symbols (p, u, x, der x)."""

    outputs = set(m.outputs)
    p_syms, u_syms, x_syms, xd_syms = [], [], [], []
    for v in m.parameters:
        base = v.symbol.name()
        unit, desc = meta.get(base, ("", ""))
        vals = _flat_values(v.value, v.symbol.numel())
        if any(not np.isfinite(x) for x in vals):
            raise ModelicaBuildError(f"{path}: model {model}: parameter '{base}' has no numeric binding")
        for nm, val in zip(_names(v, base), vals):
            flat.params.append(Var(nm, "parameter", val, unit, desc))
        p_syms.append(v.symbol)
    flat.params.append(
        Var("fmu_max_substep", "parameter", DEFAULT_MAX_SUBSTEP, "s", "largest internal RK4 substep of fmi2DoStep")
    )
    for v in m.inputs:
        base = v.symbol.name()
        unit, desc = meta.get(base, ("", ""))
        start = _flat_values(v.start if v.start is not None else 0.0, v.symbol.numel())
        for nm, val in zip(_names(v, base), start):
            flat.inputs.append(Var(nm, "input", val, unit, desc))
        u_syms.append(v.symbol)
    for v, dv in zip(m.states, m.der_states):
        base = v.symbol.name()
        unit, desc = meta.get(base, ("", ""))
        start = _flat_values(v.start if v.start is not None else 0.0, v.symbol.numel())
        for nm, val in zip(_names(v, base), start):
            flat.states.append(Var(nm, "state", val, unit, desc, is_output=base in outputs))
        x_syms.append(v.symbol)
        xd_syms.append(dv.symbol)
    return p_syms, u_syms, x_syms, xd_syms


def _explicit_ode(m, syms, flat: Flat, path: Path, model: str):
    """The DAE residual in scalar form, solved block by block: (t, x, u, p, xdot, algebraics)."""

    p_syms, u_syms, x_syms, xd_syms = syms
    z_syms = [v.symbol for v in m.alg_states]
    const_syms = [c.symbol for c in m.constants]
    const_vals = []
    for c in m.constants:
        const_vals.extend(_flat_values(c.value, c.symbol.numel()))
    vc = lambda lst: ca.vertcat(*lst) if lst else ca.MX(0, 1)  # noqa: E731
    res_mx = ca.vertcat(*[ca.vec(e) for e in m.equations])
    res_f = ca.Function(
        "res", [m.time, vc(x_syms), vc(xd_syms), vc(z_syms), vc(u_syms), vc(p_syms), vc(const_syms)], [res_mx]
    )
    try:
        res_f = res_f.expand()
    except Exception as exc:
        raise ModelicaBuildError(f"{path}: model {model}: cannot expand to scalar form: {exc}") from None
    nx = sum(s.numel() for s in x_syms)
    nz = sum(s.numel() for s in z_syms)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nx)
    xd = ca.SX.sym("xd", nx)
    z = ca.SX.sym("z", nz)
    u = ca.SX.sym("u", sum(s.numel() for s in u_syms))
    npar = sum(s.numel() for s in p_syms)
    p = ca.SX.sym("p", npar + 1)  # + fmu_max_substep (unused by the equations)
    res = res_f(t, x, xd, z, u, p[:npar], ca.DM(const_vals) if const_vals else ca.DM(0, 1))
    if res.numel() != nx + nz:
        raise ModelicaBuildError(
            f"{path}: model {model}: {res.numel()} equations for {nx + nz} unknowns (derivatives + algebraics):"
            " the model is not balanced"
        )
    w = ca.vertcat(xd, z)
    sol = solve_affine_blt(res, w, path, model, [f"der({v.name})" for v in flat.states] + _expand_names(m.alg_states))
    return t, x, u, p, sol[:nx], sol[nx:]


def flatten(path: Path, model: str | None = None) -> Flat:
    """Parse a Modelica model and return explicit ODE/output functions."""

    path = Path(path)
    m, meta, model_doc, model = _parse(path, model)
    flat = Flat(model=model, description=" ".join(model_doc.split()))
    syms = _collect_variables(m, meta, flat, path, model)
    t, x, u, p, xdot, zsol = _explicit_ode(m, syms, flat, path, model)

    # Derived outputs: algebraic variables declared 'output'.
    outputs = set(m.outputs)
    y_exprs = []
    z_index = {}
    k = 0
    for v in m.alg_states:
        n = v.symbol.numel()
        z_index[v.symbol.name()] = list(range(k, k + n))
        k += n
    for v in m.alg_states:
        base = v.symbol.name()
        if base in outputs:
            unit, desc = meta.get(base, ("", ""))
            for nm, i in zip(_names(v, base), z_index[base]):
                flat.outputs.append(Var(nm, "output", 0.0, unit, desc, is_output=True))
                y_exprs.append(zsol[i])
    missing = outputs - {v.symbol.name() for v in m.states} - {v.symbol.name() for v in m.alg_states}
    if missing:
        raise ModelicaBuildError(f"{path}: model {model}: outputs {sorted(missing)} are neither states nor algebraics")

    y = ca.vertcat(*y_exprs) if y_exprs else ca.SX(0, 1)
    flat.sym, flat.xdot_expr, flat.y_expr = (t, x, u, p), xdot, y
    flat.ode = ca.Function("ode", [t, x, u, p], [xdot], ["t", "x", "u", "p"], ["xdot"])
    flat.out = ca.Function("out", [t, x, u, p], [y], ["t", "x", "u", "p"], ["y"])
    return flat


def _expand_names(vs):
    out = []
    for v in vs:
        n = v.symbol.numel()
        base = v.symbol.name()
        out += [base] if n == 1 else [f"{base}[{i + 1}]" for i in range(n)]
    return out


def solve_affine_blt(res, w, path, model, w_names):
    """Solve res(w) = 0 for w, block by block in block-triangular order.

    The residual of these models is affine in the unknowns (derivatives and
    algebraics).  The Jacobian's sparsity gives the block-triangular form
    (CasADi's Dulmage-Mendelsohn btf); each block is then solved linearly with
    the values of the blocks before it substituted.
    """

    J = ca.jacobian(res, w)
    sp = J.sparsity()
    if ca.sprank(sp) < w.numel():
        raise ModelicaBuildError(f"{path}: model {model}: structurally singular system (sprank {ca.sprank(sp)} < {w.numel()})")
    nb, rowperm, colperm, rowblock, colblock, _, _ = sp.btf()
    solved = [None] * w.numel()
    known_syms, known_vals = [], []
    for b in range(nb):
        rows = [rowperm[i] for i in range(rowblock[b], rowblock[b + 1])]
        cols = [colperm[i] for i in range(colblock[b], colblock[b + 1])]
        rb = ca.vertcat(*[res[i] for i in rows])
        if known_syms:
            rb = ca.substitute([rb], [ca.vertcat(*known_syms)], [ca.vertcat(*known_vals)])[0]
        wb = ca.vertcat(*[w[j] for j in cols])
        A = ca.jacobian(rb, wb)
        if ca.depends_on(A, wb):
            raise ModelicaBuildError(
                f"{path}: model {model}: equations for {[w_names[j] for j in cols]} are nonlinear in them;"
                " the build solves linear blocks only"
            )
        b0 = ca.substitute(rb, wb, ca.SX.zeros(wb.shape))
        if len(cols) == 1:
            sol = -b0 / A
        else:
            sol = ca.solve(A, -b0)
        for j, k in zip(cols, range(len(cols))):
            solved[j] = sol[k]
            known_syms.append(w[j])
            known_vals.append(sol[k])
    out = ca.vertcat(*solved)
    out = ca.simplify(out) if hasattr(ca, "simplify") else out
    return out


# ---------------------------------------------------------------------------
# Code generation


def _c_array(vals):
    return "{" + ", ".join(repr(float(v)) if v == v else "0.0" for v in vals) + "}" if vals else "{0.0}"


def _c_str(s):
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_config(flat: Flat, guid: str, path: Path, n_hoisted: int):
    allv = flat.params + flat.inputs + flat.states + flat.outputs
    lines = [
        "/* generated by fmus/build.py: do not edit */",
        f"#define MODEL_IDENTIFIER {_c_str(flat.model)}",
        f"#define MODEL_GUID {_c_str(guid)}",
        f"#define NP {len(flat.params)}",
        f"#define NU {len(flat.inputs)}",
        f"#define NX {len(flat.states)}",
        f"#define NY {len(flat.outputs)}",
        f"#define NH {n_hoisted}",
        f"static const double P_START[] = {_c_array([v.start for v in flat.params])};",
        f"static const double U_START[] = {_c_array([v.start for v in flat.inputs])};",
        f"static const double X_START[] = {_c_array([v.start for v in flat.states])};",
        "static const char *VAR_NAMES[] = {" + ", ".join(_c_str(v.name) for v in allv) + "};",
    ]
    path.write_text("\n".join(lines) + "\n")


def write_model_description(flat: Flat, guid: str, path: Path, source_hash: str):
    """modelDescription.xml (fmus/model_description.py); a unit the build cannot express in SI
    base units is a named error."""
    tool = (f"storesep fmus/build.py (pymoca {pymoca.__version__}, casadi {casadi.__version__}); "
            f"source hash {source_hash[:16]}")
    for v in flat.params + flat.inputs + flat.states + flat.outputs:
        if v.unit:
            try:
                base_unit(v.unit)
            except UnitError as err:
                raise ModelicaBuildError(f"model {flat.model}: variable '{v.name}': {err}") from None
    path.write_text(model_description_xml(flat, guid, tool, SOURCE_FILES))


def validate_description(work: Path, model: str) -> None:
    """Refuse an FMU whose modelDescription.xml fails ``fmpy validate`` (schema, model
    structure, units, names), naming every problem."""
    problems = validate_fmu(str(work))
    if problems:
        raise ModelicaBuildError(f"model {model}: the generated modelDescription.xml fails fmpy validate: "
                                 + "; ".join(problems))


def fmi_headers_dir() -> Path:

    return Path(os.path.dirname(fmpy.__file__)) / "c-code"


def source_hash(mo_path: Path) -> str:

    h = hashlib.sha256()
    for f in [mo_path, *sorted(FMU_DIR.glob("*.py")), *sorted(SHELL_DIR.glob("*"))]:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    h.update(f"pymoca {pymoca.__version__} casadi {casadi.__version__}".encode())
    return h.hexdigest()


def built_from(fmu_path: Path, h: str) -> bool:
    """Was the FMU at ``fmu_path`` built from sources and toolchain of hash ``h``?  Its GUID is
    made from the hash, so the FMU itself says (a stamp file beside the build folder could not:
    it was one per model, whatever the output folder, and a build into another folder made a
    stale FMU in the first one look up to date)."""
    try:
        with zipfile.ZipFile(fmu_path) as zf:
            md = zf.read("modelDescription.xml").decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile):
        return False
    return f'guid="{{{uuid.UUID(h[:32])}}}"' in md


# casadi's fmax/fmin as it writes them (casadi 3.6), and what replaces the libm call: glibc's
# result to the bit for every pair of doubles but signalling NaNs (which no arithmetic makes).
# glibc's x86-64 fmax is "maxsd" after a quiet compare: the second argument when the two are
# equal, so fmax(+0, -0) is -0 and fmax(-0, +0) is +0, and the other argument when one is a NaN;
# fmin likewise; isgreater/isless are its quiet compares (no FE_INVALID on a NaN).  tests/fmus
# compares them bit for bit against libm called through a pointer (a direct call is a builtin
# gcc may fold or swap).  gcc inlines them without -ffast-math; the libm call it must keep.  The
# generated ODE of the ejector calls them about 140 times an evaluation (the clamped segments of
# its force curves): a whole release 0.83-0.85 of its time, measured, d_min to the bit.
CASADI_MIN_MAX = {
    "  return fmax(x, y);\n": "  return (isgreater(x, y) || isnan(y)) ? x : y;  /* fmax(x, y) to the bit, inlined */\n",
    "  return fmin(x, y);\n": "  return (isless(x, y) || isnan(y)) ? x : y;  /* fmin(x, y) to the bit, inlined */\n",
}


def inline_min_max(c_path: Path, mo_path: Path, model: str) -> None:
    """Replace the libm calls in casadi's fmax/fmin of a generated file (CASADI_MIN_MAX says
    why).  A file that neither defines nor calls them is left as it is; one that calls them in
    another form than casadi's known one, or still calls libm's after the replacement, is
    refused (a casadi upgrade: review the replacement)."""
    src = c_path.read_text()

    def refuse(name):
        raise ModelicaBuildError(f"{mo_path}: model {model}: casadi's {name} is not in the form fmus/build.py "
                                 f"knows (CASADI_MIN_MAX); review the inlined min/max for this casadi version")

    for name in ("casadi_fmax", "casadi_fmin"):
        defined = f"casadi_real {name}(casadi_real x, casadi_real y) {{" in src
        if not defined:
            if f"{name}(" in src:
                refuse(name)  # called, but defined in a form not known here
            continue
        call = f"  return {name[len('casadi_'):]}(x, y);\n"
        if src.count(call) != 1:
            refuse(name)
        src = src.replace(call, CASADI_MIN_MAX[call])
    if "return fmax(" in src or "return fmin(" in src:
        refuse("fmax/fmin")
    c_path.write_text(src)


def build_fmu(mo_path: Path, out_dir: Path = FMU_DIR, force: bool = False, quiet: bool = False) -> Path:
    """Build one FMU; returns its path.  Skips the work when up to date."""

    mo_path = Path(mo_path).resolve()
    model = mo_path.stem
    fmu_path = Path(out_dir) / f"{model}.fmu"
    h = source_hash(mo_path)
    if not force and built_from(fmu_path, h):
        if not quiet:
            print(f"{fmu_path.relative_to(ROOT) if fmu_path.is_relative_to(ROOT) else fmu_path}: up to date")
        return fmu_path

    flat = flatten(mo_path, model)
    guid = "{" + str(uuid.UUID(h[:32])) + "}"
    work = BUILD_DIR / model
    if work.exists():
        shutil.rmtree(work)
    src_dir = work / "sources"
    bin_dir = work / "binaries" / "linux64"
    src_dir.mkdir(parents=True)
    bin_dir.mkdir(parents=True)

    fns = hoist(*flat.sym, flat.xdot_expr, flat.y_expr)
    cg = ca.CodeGenerator("model_fns.c", {"with_header": False, "with_export": False})
    cg.add(fns.pre)
    cg.add(fns.ode)
    cg.add(fns.out)
    cwd = os.getcwd()
    try:
        os.chdir(src_dir)
        cg.generate()
    finally:
        os.chdir(cwd)
    inline_min_max(src_dir / "model_fns.c", mo_path, model)
    write_config(flat, guid, src_dir / "model_config.h", fns.n)
    shutil.copy(SHELL_DIR / "fmi2_cs_shell.c", src_dir / "fmi2_cs_shell.c")
    for header in FMI2_HEADERS:
        shutil.copy(fmi_headers_dir() / header, src_dir / header)
    shutil.copy(mo_path, src_dir / mo_path.name)
    write_model_description(flat, guid, work / "modelDescription.xml", h)
    validate_description(work, model)

    so = bin_dir / f"{model}.so"
    # -O3 -fno-plt: 2-3 % of a whole release against -O2 when the generated ODE still called libm's
    # fmax/fmin through the PLT (now inlined, inline_min_max), measured, with the same d_min to the
    # bit (no -ffast-math, and -std=c99 keeps -ffp-contract=off: IEEE arithmetic, no fused
    # multiply-adds).
    cmd = [
        "gcc", "-shared", "-fPIC", "-O3", "-fno-plt", "-fvisibility=hidden", "-std=c99", "-D_POSIX_C_SOURCE=200809L",
        "-Wall", "-Wno-unused-variable", "-Wno-unused-function", "-Wno-maybe-uninitialized",
        "-I", str(src_dir),
        str(src_dir / "fmi2_cs_shell.c"), "-o", str(so), "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise ModelicaBuildError(f"{mo_path}: model {model}: gcc failed:\n{proc.stderr[-4000:]}")

    # Written beside its final place, then renamed (core/files.py): never a half-written FMU.
    def write_zip(tmp):
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for f in sorted(work.rglob("*")):
                if f.is_file():
                    zf.write(f, f.relative_to(work).as_posix())

    atomic_write(fmu_path, write_zip)
    if not quiet:
        print(
            f"built {fmu_path}: {len(flat.states)} states, {len(flat.inputs)} inputs, "
            f"{len(flat.params)} parameters, {len(flat.outputs)} derived outputs"
        )
    return fmu_path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("models", nargs="*", type=Path, help="Modelica files (default: modelica/*.mo)")
    ap.add_argument("--force", action="store_true", help="rebuild even when up to date")
    ap.add_argument("--out", type=Path, default=FMU_DIR, help="output folder for the .fmu files")
    args = ap.parse_args(argv)
    models = args.models or sorted(MODELICA_DIR.glob("*.mo"))
    try:
        for mo in models:
            build_fmu(mo, args.out, force=args.force)
    except ModelicaBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
