"""softbody.io.vtu writes the bytes meshio writes, or hands the mesh back to meshio."""
import meshio
import numpy as np
import pytest

from softbody.io.pvd import write_vtu
from softbody.io.vtu import vtu_pieces

RNG = np.random.default_rng(7)


def meshio_bytes(tmp_path, mesh) -> bytes:
    path = tmp_path / "meshio.vtu"
    meshio.write(path, mesh, file_format="vtu", binary=True, compression=None)
    return path.read_bytes()


def points(n, dtype=np.float64):
    return RNG.normal(size=(n, 3)).astype(dtype)


CASES = {
    "hexahedra with point data": ([("hexahedron", RNG.integers(0, 64, (27, 8)))],
                                  {"velocity": points(64), "stretch": RNG.normal(size=64)}),
    "triangles": ([("triangle", RNG.integers(0, 64, (40, 3)).astype(np.int32))], {}),
    "lines, f32 data": ([("line", RNG.integers(0, 64, (63, 2)))], {"s": RNG.normal(size=64).astype(np.float32)}),
    "vertices": ([("vertex", np.arange(64)[:, None])], {"penetration": np.zeros(64)}),
    "tetra and quads mixed dtypes": ([("tetra", RNG.integers(0, 64, (5, 4)).astype(np.int32)),
                                      ("quad", RNG.integers(0, 64, (6, 4)))], {"k": RNG.integers(0, 9, 64)}),
    "wedges (reordered)": ([("wedge", RNG.integers(0, 64, (3, 6)))], {}),
    "an empty block": ([("triangle", np.zeros((0, 3), dtype=np.int64))], {"v": points(64)}),
    "no cells": ([], {"v": points(64)}),
    "big-endian data": ([("line", RNG.integers(0, 64, (4, 2)).astype(">i8"))], {"v": points(64, ">f8")}),
}


@pytest.mark.parametrize("case", CASES)
def test_the_bytes_of_meshio(tmp_path, case):
    cells, data = CASES[case]
    mesh = meshio.Mesh(points(64), cells, point_data=data)
    assert b"".join(vtu_pieces(mesh)) == meshio_bytes(tmp_path, mesh)


def test_what_it_does_not_know_goes_to_meshio(tmp_path):
    flat = meshio.Mesh(RNG.normal(size=(4, 2)), [("line", [[0, 1]])])
    with_cell_data = meshio.Mesh(points(4), [("line", [[0, 1]])], cell_data={"c": [np.ones(1)]})
    odd_name = meshio.Mesh(points(4), [("line", [[0, 1]])], point_data={"dehnung\u00e9": np.ones(4)})
    polygons = meshio.Mesh(points(4), [("polygon", [[0, 1, 2, 3]])])
    wrong_width = meshio.Mesh(points(4), [("triangle", [[0, 1]])])
    for mesh in (flat, with_cell_data, odd_name, wrong_width):
        assert vtu_pieces(mesh) is None
    assert b"".join(vtu_pieces(polygons)) == meshio_bytes(tmp_path, polygons)  # a custom width meshio does not check


def test_write_vtu_leaves_the_file_and_no_temporary(tmp_path):
    cells, data = CASES["hexahedra with point data"]
    write_vtu(tmp_path / "a.vtu", points(64), dict(cells), data)
    mesh = meshio.Mesh(points(64), cells, point_data=data)
    assert [p.name for p in tmp_path.iterdir()] == ["a.vtu"]
    assert meshio.read(tmp_path / "a.vtu").points.shape == (64, 3)
    write_vtu(tmp_path / "b.vtu", mesh.points, {"line": np.array([[0, 1]])}, {"dehnung\u00e9": np.ones(64)})
    assert (tmp_path / "b.vtu").read_bytes() == meshio_bytes(tmp_path, meshio.Mesh(
        mesh.points, [("line", np.array([[0, 1]]))], point_data={"dehnung\u00e9": np.ones(64)}))


def test_another_meshio_writes_its_own_files(tmp_path, monkeypatch):
    from softbody.io import vtu

    cells, data = CASES["hexahedra with point data"]
    mesh = meshio.Mesh(points(64), cells, point_data=data)
    assert vtu.ENABLED and vtu_pieces(mesh) is not None
    monkeypatch.setattr(vtu, "ENABLED", False)
    assert vtu_pieces(mesh) is None
