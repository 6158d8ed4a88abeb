"""Bad geometry input through the command line: exit 2, one line naming the file (geometry.toml
or the STL file), the field and what is allowed, no traceback, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli.main import main
from orchestrator.geometry.stl import load_stl_part

from support import edit as _edit



def _refused(capsys, case, tmp_path, *expect):
    out = tmp_path / "out"
    rc = main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()  # the geometry is built as the release starts: after its log line
    assert "Traceback" not in err and lines[-1].startswith("error: ") and len(lines) <= 2, err
    for e in expect:
        assert e in err, err
    assert not out.exists()
    return err


@pytest.mark.parametrize("cg", ["100", "4.0", "3.28"])
def test_a_cg_outside_the_store_body_is_refused(case, tmp_path, capsys, fmu_paths, cg):
    """The body is 0.95 + 1.60 + 0.73 = 3.28 m long; a CG at 100 m gave a PASS at 3690 in."""
    _edit(case / "geometry.toml", "cg_station = 1.55 ", f"cg_station = {cg} ")
    _refused(capsys, case, tmp_path, "geometry.toml: field 'store.cg_station'", f"{float(cg):g}:",
             "allowed > 0 and < 3.28 m")


def test_a_surface_error_too_fine_to_build_is_refused(case, tmp_path, capsys, fmu_paths):
    """1e-12 m grew the process to 24 GB (facets and profile points grow as 1/sqrt of it); 5e-6 m
    here, just below the bound (the code before it built and ran that in ~15 s)."""
    _edit(case / "geometry.toml", "max_surface_error = 0.00025", "max_surface_error = 5e-6")
    out = tmp_path / "out"
    rc = main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report"])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err and not out.exists(), err
    assert "geometry.toml: invalid geometry description" in err, err
    assert "field 'max_surface_error': Input should be greater than or equal to 0.00001; allowed >= 1e-05 and " \
           "<= 0.001 (got 5e-06)" in err, err


def test_a_geometry_nan_is_no_number(case, tmp_path, capsys, fmu_paths):
    _edit(case / "geometry.toml", "cg_station = 1.55 ", "cg_station = nan ")
    out = tmp_path / "out"
    assert main(["run", str(case), "--t-end", "0.3", "--out", str(out), "--no-report"]) == 2
    err = capsys.readouterr().err
    assert "field 'store.cg_station': must be a finite number, allowed > 0 (got nan)" in err, err


def _facets(*triangles) -> str:
    return "".join("facet normal 0 0 0\n outer loop\n" + "".join(f"  vertex {x} {y} {z}\n" for x, y, z in t)
                   + " endloop\nendfacet\n" for t in triangles)


def _with_stl(case: Path, content: bytes) -> Path:
    stl = case / "parts" / "fairing.stl"
    stl.parent.mkdir()
    stl.write_bytes(content)
    with open(case / "geometry.toml", "a") as f:
        f.write('\n[[aircraft.parts]]\nname = "fairing"\n[[aircraft.parts.shapes]]\nkind = "stl"\nname = "fairing"\n'
                'path = "parts/fairing.stl"\ntranslation = [0.0, -3.0, 2.0]\n')
    return stl


def test_a_flat_stl_is_one_line_naming_the_file(case, tmp_path, capsys, fmu_paths):
    """Two triangles of a square: 4 coplanar points, no 3-D hull (the message was 58 lines of Qhull)."""
    square = [(0, 0, 0), (1, 0, 0), (1, 1, 0)], [(0, 0, 0), (1, 1, 0), (0, 1, 0)]
    stl = _with_stl(case, f"solid flat\n{_facets(*square)}endsolid flat\n".encode())
    _refused(capsys, case, tmp_path, "geometry.toml: field 'aircraft.parts[", f"{stl}: component 0 (4 vertices)",
             "flat or degenerate: no 3-D hull")


def test_random_bytes_are_no_stl(case, tmp_path, capsys, fmu_paths):
    """300 random bytes read 'cannot read STL: No module named charset_normalizer'."""
    stl = _with_stl(case, bytes(np.random.default_rng(3).integers(0, 256, 300, dtype=np.uint8)))
    _refused(capsys, case, tmp_path, f"{stl}: not a valid STL file: neither a binary STL (its size, 300 bytes, is "
                                     f"not 84 + 50 x the")


def test_stl_files_load_without_guessing_an_encoding(tmp_path):
    """A binary STL whose free-text header is not UTF-8, and an ASCII STL with a Latin-1 name:
    trimesh would ask charset_normalizer (not a dependency) what their encoding is."""
    tetra = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    tris = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    rec = np.zeros(4, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["v"] = tetra[np.array(tris)]
    binary = tmp_path / "b.stl"
    binary.write_bytes(b"\xff\xfe\xe9" * 26 + b"\xe9\xe9" + np.uint32(4).tobytes() + rec.tobytes())
    ascii_ = tmp_path / "a.stl"
    ascii_.write_bytes("solid caf\xe9\n".encode("latin-1") + _facets(*(tetra[list(t)] for t in tris)).encode()
                       + b"endsolid\n")
    for f in (binary, ascii_):
        (piece,) = load_stl_part(f, "t").pieces
        assert sorted(map(tuple, piece.vertices)) == sorted(map(tuple, tetra))
