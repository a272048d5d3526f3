"""Textures from the ray's barycentric coordinates: orientation, bilinear filtering,
mip-mapping; on glTF and CityJSON models the tests build themselves and on the real
3D Tiles sample when present."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from studykit.errors import StudykitWarning
from studykit.render import Look, render_frame
from studykit.scene import Scene, load_scene

FOV = math.radians(50)
LOOK = Look(haze_m=0.0, virtual_ground=False)
REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "real-inputs" / "scene_meshes"
QUADRANTS = {"top_left": (255, 0, 0), "top_right": (0, 200, 0), "bottom_left": (0, 0, 255), "bottom_right": (255, 255, 255)}


def quadrant_image(n: int = 8) -> np.ndarray:
    img = np.zeros((n, n, 3), np.uint8)
    h = n // 2
    img[:h, :h], img[:h, h:] = QUADRANTS["top_left"], QUADRANTS["top_right"]
    img[h:, :h], img[h:, h:] = QUADRANTS["bottom_left"], QUADRANTS["bottom_right"]
    return img


def write_quad_glb(path: Path, image: np.ndarray, size_m: float = 10.0, uv_repeat: float = 1.0) -> Path:
    """A glTF quad in its x-y plane (so facing south in the world), textured with ``image``
    (uv (0, 0) at the quad's lower left), written with trimesh."""
    import trimesh

    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) * size_m
    f = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * uv_repeat
    mat = trimesh.visual.material.PBRMaterial(baseColorTexture=Image.fromarray(image),
                                              baseColorFactor=[255, 255, 255, 255])
    mesh = trimesh.Trimesh(v, f, visual=trimesh.visual.TextureVisuals(uv=uv, material=mat), process=False)
    path.write_bytes(trimesh.Scene({"panel": mesh}).export(file_type="glb"))
    return path


def _front_view(scene: Scene, distance_m: float, resolution=(160, 120), antialias=1):
    """Looking north at the quad's centre from ``distance_m`` south of it."""
    lo, hi = scene.bounds
    c = (lo + hi) / 2
    pos = np.array([lo[0] - distance_m, c[1], c[2]])
    return render_frame(scene, pos, 0.0, 0.0, FOV, resolution, shadows=False, look=LOOK, return_ids=True,
                        antialias=antialias)


def _dominant(img, ids, rows, cols):
    px = img[rows, cols][ids[rows, cols] >= 0].reshape(-1, 3).astype(float)
    return px.mean(axis=0)


def _check_quadrants(img, ids):
    h, w = ids.shape
    ys, xs = np.nonzero(ids >= 0)
    r0, r1, c0, c1 = ys.min(), ys.max(), xs.min(), xs.max()
    rm, cm = (r0 + r1) // 2, (c0 + c1) // 2
    q = (r1 - r0) // 4
    tl = _dominant(img, ids, slice(r0 + q // 2, rm - q // 2), slice(c0 + q // 2, cm - q // 2))
    tr = _dominant(img, ids, slice(r0 + q // 2, rm - q // 2), slice(cm + q // 2, c1 - q // 2))
    bl = _dominant(img, ids, slice(rm + q // 2, r1 - q // 2), slice(c0 + q // 2, cm - q // 2))
    br = _dominant(img, ids, slice(rm + q // 2, r1 - q // 2), slice(cm + q // 2, c1 - q // 2))
    assert tl[0] > 2 * tl[1] and tl[0] > 2 * tl[2]  # red top left: not mirrored, not upside down
    assert tr[1] > 2 * tr[0] and tr[1] > 2 * tr[2]  # green top right
    assert bl[2] > 2 * bl[0] and bl[2] > 2 * bl[1]  # blue bottom left
    assert br.min() > 0.8 * br.max() and br.mean() > tl.mean()  # white bottom right


def test_gltf_base_color_texture_is_mapped_the_right_way_round(tmp_path):
    scene = load_scene(write_quad_glb(tmp_path / "panel.glb", quadrant_image()))
    assert scene.textures is not None and scene.textures.n_textured == 2
    img, ids = _front_view(scene, 12.0)
    assert (ids >= 0).mean() > 0.3
    _check_quadrants(img, ids)


def test_bilinear_filtering_blends_between_texels(tmp_path):
    # a 2 x 2 texture seen up close: nearest lookup would give 4 colours, bilinear a ramp
    scene = load_scene(write_quad_glb(tmp_path / "tiny.glb", quadrant_image(2)))
    img, ids = _front_view(scene, 12.0)
    colours = np.unique(img[ids >= 0].reshape(-1, 3), axis=0)
    assert len(colours) > 100


def test_mip_mapping_averages_detail_finer_than_a_pixel(tmp_path):
    # a 256 x 256 one-texel checkerboard seen from far away covers ~10 texels per pixel: the
    # pixels show its mean (linear 0.5), not a moire of black and white texels
    n = 256
    checker = ((np.add.outer(np.arange(n), np.arange(n)) % 2) * 255).astype(np.uint8)
    scene = load_scene(write_quad_glb(tmp_path / "checker.glb", np.repeat(checker[:, :, None], 3, axis=2)))
    img, ids = _front_view(scene, 200.0, resolution=(240, 180))
    on = ids >= 0
    assert 50 < on.sum() < 2000
    luma = img[on].astype(float).mean(axis=1)
    assert luma.std() < 12.0
    # against the same quad painted in the checker's mean colour (sRGB of linear 0.5)
    grey = np.full((4, 4, 3), 188, np.uint8)
    flat = load_scene(write_quad_glb(tmp_path / "grey.glb", grey))
    img_g, ids_g = _front_view(flat, 200.0, resolution=(240, 180))
    assert abs(luma.mean() - img_g[ids_g >= 0].astype(float).mean()) < 10.0


def _cityjson(path: Path, images: list[str]) -> Path:
    """Two 10 m square walls side by side facing south (CityJSON y = 0), 2 m apart, city
    objects ``wall_a`` and ``wall_b``, textured with the appearance textures ``images``."""
    s = 1000  # mm with scale 0.001
    verts = [[0, 0, 0], [10 * s, 0, 0], [10 * s, 0, 10 * s], [0, 0, 10 * s],
             [12 * s, 0, 0], [22 * s, 0, 0], [22 * s, 0, 10 * s], [12 * s, 0, 10 * s]]

    def wall(k):
        return {"type": "Building", "geometry": [{
            "type": "MultiSurface", "lod": "2", "boundaries": [[[4 * k, 4 * k + 1, 4 * k + 2, 4 * k + 3]]],
            "texture": {"photo": {"values": [[[k, 0, 1, 2, 3]]]}}}]}

    doc = {
        "type": "CityJSON", "version": "2.0",
        "transform": {"scale": [0.001, 0.001, 0.001], "translate": [85000.0, 446000.0, 0.0]},
        "CityObjects": {"wall_a": wall(0), "wall_b": wall(1)},
        "vertices": verts,
        "appearance": {"textures": [{"type": "PNG", "image": name} for name in images],
                       "vertices-texture": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]},
    }
    path.write_text(json.dumps(doc))
    return path


def test_cityjson_appearance_textures_are_rendered(tmp_path):
    Image.fromarray(quadrant_image()).save(tmp_path / "a.png")
    Image.fromarray(quadrant_image()[:, ::-1]).save(tmp_path / "b.png")
    with warnings.catch_warnings():
        warnings.simplefilter("error", StudykitWarning)  # every image is there: no warning
        scene = load_scene(_cityjson(tmp_path / "walls.city.json", ["a.png", "b.png"]))
    assert scene.textures.n_textured == 4 and len(scene.textures.images) == 2
    for name, image in (("wall_a", quadrant_image()), ("wall_b", quadrant_image()[:, ::-1])):
        oid = scene.object_by_name(name).id
        lo, hi = scene.bounding_box(oid)
        c = (lo + hi) / 2
        img, ids = render_frame(scene, c - np.array([14.0, 0.0, 0.0]), 0.0, 0.0, FOV, (160, 120), shadows=False,
                                look=LOOK, return_ids=True)
        if name == "wall_b":  # the mirrored image: compare the mirrored frame
            img, ids = img[:, ::-1], ids[:, ::-1]
        _check_quadrants(img, np.where(ids == oid, ids, -1))


def test_missing_cityjson_texture_is_named_in_one_warning(tmp_path):
    Image.fromarray(quadrant_image()).save(tmp_path / "a.png")
    with pytest.warns(StudykitWarning, match=r"1 of 2 referenced texture images are missing.*gone\.png.*"
                                             r"material colour where one is given"):
        scene = load_scene(_cityjson(tmp_path / "walls.city.json", ["a.png", "gone.png"]))
    # the wall with the missing image keeps its building colour; the other is textured
    a, b = scene.object_by_name("wall_a").id, scene.object_by_name("wall_b").id
    tex = scene.textures.triangle_texture
    assert np.all(tex[scene.triangle_object == a] >= 0) and np.all(tex[scene.triangle_object == b] < 0)
    np.testing.assert_allclose(scene.triangle_color[scene.triangle_object == b], scene.object(b).color[None, :].repeat(2, 0),
                               atol=1e-6)


def test_missing_gltf_image_is_named_in_a_warning(tmp_path):
    import trimesh

    glb = write_quad_glb(tmp_path / "panel.glb", quadrant_image())
    files = trimesh.Scene(trimesh.load(str(glb), force="scene")).export(file_type="gltf")
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    doc = json.loads((tmp_path / "model.gltf").read_text())
    doc["images"] = [{"uri": "photos/missing.png"}]
    (tmp_path / "model.gltf").write_text(json.dumps(doc))
    with pytest.warns(StudykitWarning, match=r"1 of 1 referenced texture images.*photos/missing\.png.*base colour"):
        scene = load_scene(tmp_path / "model.gltf")
    assert scene.textures is None


def test_real_tileset_trees_render_their_textures():
    tileset = REAL / "MetadataGranularities" / "tileset.json"
    if not tileset.is_file():
        pytest.skip(f"the real 3D Tiles sample is not at {tileset.resolve()} (shared/ beside the repo)")
    scene = load_scene(tileset)
    assert scene.textures is not None
    textured_objects = {scene.objects[i].name for i in np.unique(scene.triangle_object[scene.textures.triangle_texture >= 0])}
    assert sum(name.startswith("tree") for name in textured_objects) == 16  # README: 16 textured trees
    plain = Scene(scene.vertices, scene.triangles, scene.triangle_object, scene.objects, name="plain",
                  triangle_color=scene.triangle_color)
    tid = scene.object_by_name("tree-lime-2-0").id
    cyl = scene.bounding_cylinder(tid)
    pos = cyl.center + np.array([-1.2 * cyl.height, 1.4 * cyl.height, 0.0])
    yaw, pitch = 0.0, -math.atan2(1.4, 1.2)
    img, ids = render_frame(scene, pos, yaw, pitch, math.radians(40), (160, 120), look=LOOK, return_ids=True)
    flat, ids_f = render_frame(plain, pos, yaw, pitch, math.radians(40), (160, 120), look=LOOK, return_ids=True)
    tree = (ids == tid) & (ids_f == tid)
    assert tree.sum() > 300
    # the trees' texture is a palette of colour swatches (a low-poly atlas): the crown's UVs
    # pick the green swatches; without the texture the crown shows the palette's grey mean
    r, g, b = img[tree].astype(float).mean(axis=0)
    assert g > 1.2 * r and g > 1.2 * b
    fr, fg, fb = flat[tree].astype(float).mean(axis=0)
    assert max(fr, fg, fb) < 1.1 * min(fr, fg, fb)
