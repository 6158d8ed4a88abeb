"""Campaign tasks: one release each, with an identifier that says exactly what it ran.

A ``Task`` is one release: a stage ("envelope", "stage1", "stage2", or a study's
own), a label, the envelope point it belongs to, and the full condition dict
(``Condition.model_dump()``).  Its ``run_id`` is the SHA-256 of the canonical JSON
(sorted keys, no spaces, floats by repr) of

    case name, case fingerprint, effective [simulation], stage, condition

The *fingerprint* is the SHA-256 of every file the case's physics reads (case.toml,
ejector curve, geometry and the STL files it names, every aero table its configurations, spans and canards
name), of the two FMU files in their roles (the case's, or the ones swapped in with
``--store-fmu``/``--ejector-fmu``: ``CaseRef``), and of every module of the physics
packages (core, physics, geometry, case, cosim).  Change any of them and every run is
a new run: a campaign never mixes results of different data, FMUs or code.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

from ..core.files import canonical_json, json_safe

if TYPE_CHECKING:
    from ..case.loader import Case
# The case loader (scipy, pydantic, the aero tables) is imported where a case is loaded, not
# with this module: a campaign starts its pool workers from a process that has not loaded it
# yet (cli/campaign.py), so their imports and the parent's overlap.

FORMAT_VERSION = 2
# the table order of the stages; the probabilistic studies' own after the paper's
STAGES = ("envelope", "stage1", "stage2", "oat", "montecarlo", "subset", "sobol", "boundary", "boundary_grid")
STAGE_RANK = {s: i for i, s in enumerate(STAGES)}

# The packages whose code decides a release's numbers (part of the fingerprint).
PHYSICS_PACKAGES = ("core", "physics", "geometry", "case", "cosim")


# -- identifiers ---------------------------------------------

def run_identifier(case_name: str, fingerprint: str, simulation: dict, stage: str, condition: dict) -> str:
    return hashlib.sha256(canonical_json({
        "case": case_name, "fingerprint": fingerprint, "simulation": simulation,
        "stage": stage, "condition": condition}).encode()).hexdigest()


def case_files(case) -> list[Path]:
    """Every data file the case's physics reads (see the module docstring; the FMUs: ``fmu_files``)."""
    from ..case.loader import replace_condition

    from ..geometry.cached import stl_files

    files = {Path(case.file), Path(case.folder) / case.spec.ejector.curve, Path(case.geometry_file),
             *stl_files(case.geometry_file)}
    sp = case.spec
    for conf in sp.configurations:
        for span in sp.geometry.spans:
            for can in sp.geometry.canards:
                for wing in sp.geometry.wing_variants:
                    cond = replace_condition(sp.nominal, configuration=conf, span=span, canards=can, wing=wing)
                    files.update(Path(p) for p in case.aero_files(cond))
    return sorted(files)


def fmu_files(case) -> dict[str, Path]:
    """The FMU file of each role the case's releases use."""
    return {"store": Path(case.fmu_store), "ejector": Path(case.fmu_ejector)}


def file_digest(p: Path) -> str:
    """SHA-256 of a file (hex), or "missing"."""
    return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "missing"


_CODE_DIGESTS: dict = {}


def _code_digests() -> dict:
    """SHA-256 of every module of the physics packages, read once per process (the code this process runs)."""
    if not _CODE_DIGESTS:
        pkg = Path(__file__).resolve().parent.parent
        for sub in PHYSICS_PACKAGES:
            for p in sorted((pkg / sub).glob("*.py")):
                _CODE_DIGESTS[f"code:{sub}/{p.name}"] = hashlib.sha256(p.read_bytes()).digest()
    return _CODE_DIGESTS


def case_fingerprint(case) -> str:
    h = hashlib.sha256()
    items = {}
    for p in case_files(case):
        label = f"case:{p.relative_to(case.folder)}" if Path(case.folder) in p.parents else f"file:{p.name}"
        items[label] = hashlib.sha256(p.read_bytes()).digest() if p.is_file() else b"<missing>"
    for role, p in fmu_files(case).items():
        items[f"fmu:{role}"] = file_digest(p).encode()
    items.update(_code_digests())
    for label in sorted(items):
        h.update(label.encode() + b"\0" + items[label])
    return h.hexdigest()


# -- the case a worker loads --------------------------------------------------

@dataclass(frozen=True)
class CaseRef:
    """What a worker needs to rebuild the case: its folder, [simulation] overrides and the
    FMUs swapped in for the case's ([fmus]); "" keeps the case's."""

    path: str
    simulation: tuple = ()  # sorted ((field, value), ...)
    store_fmu: str = ""
    ejector_fmu: str = ""

    @classmethod
    def make(cls, path, simulation: dict | None = None, store_fmu=None, ejector_fmu=None) -> "CaseRef":
        def absolute(p):
            return str(Path(p).resolve()) if p else ""

        return cls(str(Path(path).resolve()), tuple(sorted((simulation or {}).items())), absolute(store_fmu),
                   absolute(ejector_fmu))

    def load(self) -> Case:
        from ..case.loader import load_case

        case = load_case(self.path)
        case = case.with_simulation(**dict(self.simulation)) if self.simulation else case
        swaps = {k: Path(v) for k, v in (("fmu_store", self.store_fmu), ("fmu_ejector", self.ejector_fmu)) if v}
        return dataclasses.replace(case, **swaps) if swaps else case

    def key(self) -> str:
        return canonical_json({"path": self.path, "simulation": dict(self.simulation), "store_fmu": self.store_fmu,
                               "ejector_fmu": self.ejector_fmu})


# -- tasks ----------------------------------------------------------------------

@dataclass
class Task:
    """One release of a campaign.  ``condition`` is a plain dict (Condition.model_dump())."""

    run_id: str
    stage: str
    label: str
    point: str
    condition: dict
    meta: dict = field(default_factory=dict)
    seq: int = 0  # generation order within its stage (the table order)
    fingerprint: str = ""  # of the case and code the identifier was made with; a worker checks it

    def payload(self) -> dict:
        return {"run_id": self.run_id, "stage": self.stage, "label": self.label, "point": self.point,
                "condition": self.condition, "meta": self.meta, "fingerprint": self.fingerprint}

    def sort_key(self):
        return (STAGE_RANK.get(self.stage, len(STAGES)), self.seq, self.run_id)


def make_task(case, fingerprint: str, stage: str, label: str, point: str, data: dict, meta: dict | None = None,
              seq: int = 0) -> Task:
    """A task from a condition dict: validated and normalised if valid; if not, the
    raw dict is kept and the run will be recorded as failed with the reason."""
    from ..case.loader import validate_condition

    try:
        cond = validate_condition(case, data, source=f"{stage} {point} {label}").model_dump()
    except Exception:  # kept as given, made plain JSON (a NaN is null): the run records why it failed
        cond = json.loads(canonical_json(json_safe(data)))
    rid = run_identifier(case.name, fingerprint, case.spec.simulation.model_dump(), stage, cond)
    return Task(rid, stage, label, point, cond, dict(meta or {}), seq, fingerprint)
