"""``build_geometry`` through the disk cache (core/cache.py).

A geometry's convex hulls (Qhull over every STL component and TOML shape) are a pure function
of the geometry file, the STL files it names, the variant chosen and the code that builds them;
they cost more than a whole release, and importing Qhull and trimesh costs more still.  The
built pieces are therefore stored (vertices and hull triangles per piece, the part structure)
under the SHA-256 of all of those, and read back as they were made.
"""

from __future__ import annotations

import json
import tomllib
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..core import cache
from .shapes import ConvexPiece, Part

HERE = Path(__file__).resolve().parent
CODE = (HERE / "shapes.py", HERE / "spec.py", HERE / "stl.py", HERE / "cached.py")


def _stl_files(raw, base: Path) -> list[Path]:
    """Every STL file a geometry TOML names (in any variant override): its shapes with kind "stl"."""
    found = []

    def walk(node):
        if isinstance(node, dict):
            if node.get("kind") == "stl" and isinstance(node.get("path"), str):
                p = Path(node["path"])
                found.append(p if p.is_absolute() else base / p)
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(raw)
    return sorted(set(found))


def stl_files(geometry_file: str | Path) -> list[Path]:
    """The STL files a geometry file names (in any variant), for the case's fingerprint; none when
    it cannot be read or parsed (loading the case says why)."""
    path = Path(geometry_file)
    try:
        return _stl_files(_parsed(path.read_text(encoding="utf-8")), path.parent)
    except (OSError, ValueError):
        return []


def build_geometry_cached(geometry_file: str | Path, span: str | None = None, canards: str | None = None,
                          wing_variant: str | None = None, with_tank: bool = True):
    """``spec.build_geometry(geometry_file, ...)``, from the cache when it holds the same inputs."""
    path = Path(geometry_file)
    try:
        raw = _parsed(path.read_text(encoding="utf-8"))
        files = [path, *_stl_files(raw, path.parent)]
        key = cache.key("geometry", {"span": span, "canards": canards, "wing_variant": wing_variant,
                                     "with_tank": with_tank}, files=files, code=CODE)
    except (OSError, ValueError):
        key = None  # unreadable input: build_geometry names the problem
    if key is not None:
        hit = cache.load_arrays("geometry", key)
        if hit is not None:
            try:
                return _from_arrays(hit)
            except (KeyError, ValueError, IndexError):
                pass  # a corrupt entry: made again
    from .spec import build_geometry

    store_pieces, parts = build_geometry(path, span=span, canards=canards, wing_variant=wing_variant,
                                         with_tank=with_tank)
    if key is not None:
        cache.store_arrays("geometry", key, _to_arrays(store_pieces, parts))
    return store_pieces, parts


@lru_cache(maxsize=8)
def _parsed(text: str) -> dict:
    """The geometry TOML parsed, once per text in this process (a worker asks for every
    configuration and span of one file).  Callers only read it."""
    return tomllib.loads(text)


def _to_arrays(store_pieces, parts) -> dict:
    """Five arrays: the manifest (names), every piece's vertices and triangles one after the
    other, and their counts (one .npz member costs about 0.2 ms to read; a geometry has ~60 pieces)."""
    manifest = {"store": [p.name for p in store_pieces],
                "parts": [[part.name, [p.name for p in part.pieces]] for part in parts]}
    pieces = list(store_pieces) + [p for part in parts for p in part.pieces]
    return {"manifest": np.frombuffer(json.dumps(manifest).encode(), dtype=np.uint8),
            "vertices": np.concatenate([p.vertices for p in pieces]),
            "vertex_counts": np.array([len(p.vertices) for p in pieces], dtype=np.int64),
            "faces": np.concatenate([p.faces for p in pieces]),
            "face_counts": np.array([len(p.faces) for p in pieces], dtype=np.int64)}


def _from_arrays(a: dict):
    manifest = json.loads(a["manifest"].tobytes().decode())
    names = list(manifest["store"]) + [n for _, ns in manifest["parts"] for n in ns]
    nv, nf = a["vertex_counts"], a["face_counts"]
    if len(nv) != len(names) or len(nf) != len(names) or nv.sum() != len(a["vertices"]) \
            or nf.sum() != len(a["faces"]):
        raise ValueError("the stored pieces do not match their names")
    v_at, f_at = np.concatenate([[0], np.cumsum(nv)]), np.concatenate([[0], np.cumsum(nf)])
    pieces = iter([ConvexPiece.from_hull(n, a["vertices"][v_at[i]:v_at[i + 1]], a["faces"][f_at[i]:f_at[i + 1]])
                   for i, n in enumerate(names)])
    store_pieces = [next(pieces) for _ in manifest["store"]]
    parts = [Part(name, tuple(next(pieces) for _ in ns)) for name, ns in manifest["parts"]]
    return store_pieces, parts
