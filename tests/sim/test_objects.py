"""The tabletop lab's objects: YCB models with published masses, textures, user meshes."""

import numpy as np
import pytest

from vismanip.sim.objects import (
    DEFAULT_DENSITY_KG_M3, YCB_MASSES_KG, YCB_OBJECTS, load_mesh_object, procedural_texture, ycb_object,
)

DATA = __import__("pathlib").Path(__file__).parents[1] / "data" / "user_meshes"


def test_ycb_objects_have_published_masses_and_pieces():
    assert len(YCB_OBJECTS) == 8
    for name in YCB_OBJECTS:
        o = ycb_object(name)
        assert o.mass_kg == YCB_MASSES_KG[name]
        assert len(o.parts) >= 1 and all(p.shape[1] == 3 for p in o.parts)
        assert o.faces.max() < len(o.vertices)
        # metres: every YCB object is between 3 cm and 26 cm in its largest extent
        assert 0.03 < float(np.ptp(o.vertices, axis=0).max()) < 0.26
    assert YCB_MASSES_KG["021_bleach_cleanser"] == pytest.approx(1.131)


def test_some_objects_textured_and_some_plain():
    textured = [n for n in YCB_OBJECTS if ycb_object(n).textured]
    plain = [n for n in YCB_OBJECTS if not ycb_object(n).textured]
    assert len(textured) == 5 and set(plain) == {"011_banana", "024_bowl", "025_mug"}
    for n in textured:
        o = ycb_object(n)
        assert o.uv is not None and o.uv.shape == (len(o.vertices), 2)
        assert o.texture.dtype == np.uint8 and o.texture.ndim == 3
        assert float(o.texture.std()) > 20.0  # real structure, not a flat colour


def test_procedural_texture_deterministic_and_structured():
    a, b = procedural_texture(3, 128), procedural_texture(3, 128)
    assert (a == b).all()
    assert not (procedural_texture(4, 128) == a).all()
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 5


def test_user_stl_gets_convex_parts_mass_and_resting_frame(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    o = load_mesh_object(DATA / "doorstop.stl")
    assert o.name == "doorstop" and len(o.parts) >= 1
    assert o.vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    # a wedge lying on its 60 x 120 mm face: 45 mm tall
    assert float(o.vertices[:, 2].max()) == pytest.approx(0.045, abs=1e-3)
    assert o.mass_kg == pytest.approx(0.5 * 0.06 * 0.045 * 0.12 * DEFAULT_DENSITY_KG_M3, rel=0.02)
    assert any((tmp_path / "convex").iterdir())  # cached


def test_user_concave_mesh_is_decomposed(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    o = load_mesh_object(DATA / "revolved_cup.obj", mass_kg=0.2)
    assert len(o.parts) > 3  # a cup is not one convex piece
    assert o.mass_kg == 0.2


def test_user_obj_with_texture(tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    o = load_mesh_object(DATA / "label_box.obj", texture=DATA / "label.png", name="my box")
    assert o.textured and o.uv.shape == (len(o.vertices), 2) and o.name == "my box"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"path": "nowhere.stl"}, "no mesh file"),
        ({"path": DATA / "label.png"}, "expected an .obj or .stl"),
        ({"path": DATA / "pill_bottle.stl", "texture": DATA / "label.png"}, "no per-vertex texture coordinates"),
        ({"path": DATA / "pill_bottle.stl", "mass_kg": -1.0}, "positive mass"),
    ],
)
def test_bad_user_meshes_are_named(kwargs, match, tmp_path, monkeypatch):
    monkeypatch.setenv("VISMANIP_CACHE", str(tmp_path))
    with pytest.raises(ValueError, match=match):
        load_mesh_object(**kwargs)


def test_mesh_in_millimetres_is_refused(tmp_path):
    import trimesh

    p = tmp_path / "mm.stl"
    trimesh.creation.box(extents=[50, 40, 100]).export(p)
    with pytest.raises(ValueError, match="expected metres"):
        load_mesh_object(p)
