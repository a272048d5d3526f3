"""SceneTextures: validation, composition with the scene (ground, pickling, fingerprint),
alpha cut-outs, and CityJSON texture coordinates carried through triangulation."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from studykit.errors import SceneError
from studykit.scene import Scene, SceneObject, load_scene
from studykit.scene._texture import SceneTextures, mean_srgb, opaque_rgb
from studykit.scene.formats.cityjson import triangulate


def box_mesh(x0, x1, y0, y1, z0, z1):
    """Closed axis-aligned box: 8 vertices, 12 triangles."""
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def _textured_box() -> Scene:
    v, t = box_mesh(0.0, 10.0, 0.0, 10.0, 0.0, 10.0)
    img = np.zeros((4, 4, 3), np.uint8)
    img[..., 0] = 200
    uv = np.tile(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], np.float32), (len(t), 1, 1))
    tex = SceneTextures((img,), np.ones((1, 3)), np.r_[np.zeros(len(t) - 2, np.int32), [-1, -1]], uv)
    return Scene(v, t, np.zeros(len(t), int), [SceneObject(0, "box", "building", (0.5, 0.5, 0.5))], name="tbox",
                 textures=tex)


def test_textures_are_validated():
    img = np.zeros((2, 2, 3), np.uint8)
    uv = np.zeros((3, 3, 2), np.float32)
    with pytest.raises(SceneError, match="images\\[0\\]"):
        SceneTextures((np.zeros((2, 2), np.uint8),), np.ones((1, 3)), np.zeros(3, int), uv)
    with pytest.raises(SceneError, match="triangle_texture must lie in -1..0"):
        SceneTextures((img,), np.ones((1, 3)), np.array([0, 1, -1]), uv)
    with pytest.raises(SceneError, match="triangle_uv"):
        SceneTextures((img,), np.ones((1, 3)), np.zeros(3, int), np.zeros((3, 2), np.float32))
    with pytest.raises(SceneError, match="factors"):
        SceneTextures((img,), -np.ones((1, 3)), np.zeros(3, int), uv)
    v, t = box_mesh(0, 1, 0, 1, 0, 1)
    with pytest.raises(SceneError, match="textures cover 3 triangles"):
        Scene(v, t, np.zeros(len(t), int), [SceneObject(0, "b", "building", (1, 1, 1))],
              textures=SceneTextures((img,), np.ones((1, 3)), np.zeros(3, int), uv))


def test_textures_follow_the_scene_through_ground_pickle_and_fingerprint():
    scene = _textured_box()
    grounded = scene.with_ground()
    assert grounded.textures.n_textured == scene.textures.n_textured
    assert np.all(grounded.textures.triangle_texture[-2:] == -1)  # the added ground quad is untextured
    again = pickle.loads(pickle.dumps(scene))
    assert again.fingerprint() == scene.fingerprint()
    np.testing.assert_array_equal(again.textures.triangle_uv, scene.textures.triangle_uv)
    plain = Scene(scene.vertices, scene.triangles, scene.triangle_object, scene.objects, name="tbox",
                  triangle_color=scene.triangle_color)
    assert plain.fingerprint() != scene.fingerprint()  # a texture is part of what a scene is
    assert plain.textures is None


def test_transparent_texels_take_the_opaque_mean():
    rgba = np.zeros((2, 2, 4), np.uint8)
    rgba[0, 0] = (10, 200, 30, 255)
    rgba[0, 1] = (30, 100, 10, 255)
    rgba[1] = (255, 255, 255, 0)  # a paint program's white behind a cut-out
    rgb = opaque_rgb(Image.fromarray(rgba, "RGBA"))
    np.testing.assert_array_equal(rgb[1, 0], [20, 150, 20])
    np.testing.assert_array_equal(rgb[0], rgba[0, :, :3])
    # the mean is taken in linear light: black and white average to sRGB 0.7354, not 0.5
    bw = np.array([[[0, 0, 0], [255, 255, 255]]], np.uint8)
    np.testing.assert_allclose(mean_srgb(bw), 0.7354, atol=1e-3)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.5, 4.0), st.floats(0.1, 0.4), st.integers(3, 9))
def test_triangulation_keeps_each_corner_with_its_texture_vertex(size, hole, n_outer):
    """A polygon with a hole: the corners earcut returns point back into the rings'
    concatenated vertex list, so every corner's texture coordinate (here its own x, z over
    the size) stays with its vertex."""
    a = np.linspace(0, 2 * np.pi, n_outer, endpoint=False)
    outer = np.stack([size * np.cos(a), np.zeros(n_outer), size * np.sin(a)], 1)
    b = np.linspace(0, 2 * np.pi, 4, endpoint=False)[::-1]
    inner = np.stack([hole * size * np.cos(b), np.zeros(4), hole * size * np.sin(b)], 1)
    world = np.concatenate([outer, inner])
    rings = [list(range(n_outer)), list(range(n_outer, n_outer + 4))]
    tri, local = triangulate(world, rings)
    assert len(tri) == n_outer + 4 - 2 + 2 * 1  # triangles of a polygon with one hole
    ring_vertices = np.concatenate([np.asarray(r) for r in rings])
    uv_of_ring_vertex = world[ring_vertices][:, [0, 2]] / size
    np.testing.assert_allclose(uv_of_ring_vertex[local], world[tri][:, :, [0, 2]] / size)


def test_cityjson_without_appearance_textures_has_none(tmp_path):
    doc = {"type": "CityJSON", "version": "2.0", "transform": {"scale": [1, 1, 1], "translate": [0, 0, 0]},
           "CityObjects": {"b": {"type": "Building", "geometry": [
               {"type": "MultiSurface", "lod": "1", "boundaries": [[[0, 1, 2, 3]]]}]}},
           "vertices": [[0, 0, 0], [5, 0, 0], [5, 0, 5], [0, 0, 5]]}
    path = tmp_path / "plain.city.json"
    path.write_text(json.dumps(doc))
    assert load_scene(path).textures is None
