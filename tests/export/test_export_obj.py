"""OBJ meshes: golden tetrahedron compared as text, re-read with trimesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from mvcap.errors import MvcapInputError
from mvcap.export.obj import write_obj, write_obj_sequence

GOLDEN = Path(__file__).parents[1] / "golden"
TET_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])  # outward (counter-clockwise seen from outside)


def test_tetrahedron_matches_golden_text(tmp_path):
    out = write_obj(tmp_path / "tet.obj", TET_V, TET_F)
    assert out.read_text() == (GOLDEN / "tetrahedron.obj").read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["tet.obj"]  # no temporary left behind


def test_trimesh_reads_it_back(tmp_path):
    path = write_obj(tmp_path / "tet.obj", TET_V * 0.5 + [0.1, -0.2, 1.3], TET_F)
    mesh = trimesh.load(str(path), process=False)
    np.testing.assert_allclose(mesh.vertices, TET_V * 0.5 + [0.1, -0.2, 1.3], atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, TET_F)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(0.125 / 6, rel=1e-5)  # positive: outward winding


def test_sequence_names_and_content(tmp_path):
    verts = np.stack([TET_V + [t, 0, 0] for t in range(3)])
    paths = write_obj_sequence(tmp_path / "meshes", verts, TET_F)
    assert [p.name for p in paths] == ["000000.obj", "000001.obj", "000002.obj"]
    assert sorted(p.name for p in (tmp_path / "meshes").iterdir()) == [p.name for p in paths]
    assert "v 2.000000 0.000000 0.000000" in paths[2].read_text()
    assert write_obj_sequence(tmp_path / "m2", verts[:1], TET_F, start=17)[0].name == "000017.obj"


def test_bad_faces_are_reported(tmp_path):
    with pytest.raises(MvcapInputError, match=r"faces: vertex indices must lie in \[0, 4\)"):
        write_obj(tmp_path / "x.obj", TET_V, TET_F + 1)
    with pytest.raises(MvcapInputError, match=r"vertices: expected shape \(\*, 3\)"):
        write_obj(tmp_path / "x.obj", TET_V[:, :2], TET_F)
    assert not (tmp_path / "x.obj").exists()
