"""CityJSON 1.0–2.0 (``.city.json``, or ``.json`` told apart by its content).

Top-level city objects (their parts merged in) become scene objects. Axes: the file's
(x east, y north, z up) -> world (y, z, x); the horizontal bounds' centre is removed (RD New
coordinates are ~1e5 m, beyond float32) and kept in ``metadata["offset_m"]``; heights stay.

Appearance: the first material theme gives surface colours (``diffuseColor``); the first
texture theme gives images and per-ring texture coordinates (``vertices-texture``, origin
at the image's bottom-left), read relative to the file's folder. Images that are missing or
unreadable are counted in one warning, and their surfaces fall back to the material colour
(or the default colour of the object's type).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import FormatError, StudykitWarning
from .._scene import Scene
from .._texture import SceneTextures, mean_srgb, opaque_rgb
from ._common import KIND_COLORS, ZUP_TO_WORLD, Part, assemble, read_json, warn_missing_textures

__all__ = ["loaders", "parse_cityjson", "triangulate"]

_CITYJSON_KINDS = {
    "Building": ("building", "facade"),
    "BuildingPart": ("building", "facade"),
    "BuildingInstallation": ("building", "facade"),
    "Bridge": ("bridge", "stone"),
    "BridgePart": ("bridge", "stone"),
    "BridgeInstallation": ("bridge", "stone"),
    "BridgeConstructiveElement": ("bridge", "stone"),
    "Road": ("road", "asphalt"),
    "Railway": ("road", "asphalt"),
    "TransportSquare": ("road", "stone"),
    "Tunnel": ("road", "stone"),
    "LandUse": ("ground", "grass"),
    "PlantCover": ("ground", "grass"),
    "TINRelief": ("ground", "grass"),
    "WaterBody": ("ground", "water"),
    "SolitaryVegetationObject": ("tree", "foliage"),
}
_CITYJSON_COLORS = {
    "PlantCover": (0.30, 0.44, 0.22),
    "WaterBody": (0.18, 0.32, 0.40),
    "LandUse": (0.48, 0.50, 0.38),
    "TransportSquare": (0.55, 0.54, 0.52),
}
_ROOF_COLOR = (0.50, 0.34, 0.28)
def parse_cityjson(path: Path, data: Any = None, **_: Any) -> Scene:
    """CityJSON 1.0–2.0: top-level city objects (parts merged in) become scene objects."""
    d = read_json(path) if data is None else data
    if not isinstance(d, dict) or d.get("type") != "CityJSON":
        raise FormatError(f"{path}: not CityJSON (expected a JSON object with \"type\": \"CityJSON\")")
    version = str(d.get("version", "1.0"))
    raw = d.get("vertices")
    if not isinstance(raw, list) or not raw:
        raise FormatError(f"{path}: field 'vertices' must be a non-empty list of [x, y, z]")
    try:
        verts = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise FormatError(f"{path}: field 'vertices' must be a list of [x, y, z] numbers") from None
    if verts.ndim != 2 or verts.shape[1] != 3:
        raise FormatError(f"{path}: field 'vertices' must be a list of [x, y, z], got shape {verts.shape}")
    tr = d.get("transform")
    if tr is None:
        if version not in ("1.0",):
            raise FormatError(
                f"{path}: CityJSON {version} requires field 'transform' (scale and translate of the "
                f"integer vertices), but it is missing"
            )
    else:
        try:
            scale = np.array(tr["scale"], dtype=float)
            translate = np.array(tr["translate"], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise FormatError(f"{path}: field 'transform' must have 'scale' and 'translate' of 3 numbers") from None
        if scale.shape != (3,) or translate.shape != (3,):
            raise FormatError(f"{path}: transform.scale and transform.translate must have 3 numbers each")
        verts = verts * scale + translate
    city_objects = d.get("CityObjects")
    if not isinstance(city_objects, dict):
        raise FormatError(f"{path}: field 'CityObjects' must be an object")
    materials = _cityjson_materials(d)
    appearance = _Appearance(path, d)
    world = verts @ ZUP_TO_WORLD.T
    n_vert = len(verts)

    def root_of(key: str) -> str:
        seen = set()
        while True:
            obj = city_objects.get(key, {})
            parents = obj.get("parents") or ([obj["parent"]] if obj.get("parent") else [])
            if not parents or parents[0] not in city_objects or key in seen:
                return key
            seen.add(key)
            key = parents[0]

    groups: dict[str, list[np.ndarray]] = {}
    group_colors: dict[str, list[np.ndarray]] = {}
    group_tex: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    skipped: dict[str, int] = {}
    for key, obj in city_objects.items():
        if not isinstance(obj, dict):
            raise FormatError(f"{path}: CityObjects[{key!r}] must be an object")
        geoms = obj.get("geometry") or []
        if not geoms:
            continue
        geom = _highest_lod(geoms)
        ctype = obj.get("type", "GenericCityObject")
        kind = _CITYJSON_KINDS.get(ctype, ("other", "plain"))[0]
        base_color = np.array(_CITYJSON_COLORS.get(ctype, KIND_COLORS.get(kind, KIND_COLORS["other"])))
        surfaces = _cityjson_surfaces(geom, path, key, skipped)
        if not surfaces:
            continue
        mat_values = _material_values(geom)
        tex_values = _texture_values(geom)
        tris_obj, cols_obj, tex_obj = [], [], []
        for s_index, rings in enumerate(surfaces):
            for ring in rings:
                bad = [i for i in ring if not isinstance(i, int) or i < 0 or i >= n_vert]
                if bad:
                    raise FormatError(
                        f"{path}: CityObjects[{key!r}] geometry refers to vertex index {bad[0]!r}, "
                        f"but the file has {n_vert} vertices (valid 0..{n_vert - 1})"
                    )
            kept = [r for r in range(len(rings)) if len(rings[r]) >= 3]
            tri, local = triangulate(world, [rings[r] for r in kept])
            if len(tri) == 0:
                continue
            tex, tri_uv = appearance.surface(tex_values, s_index, rings, kept, local)
            color = base_color
            if mat_values is not None and s_index < len(mat_values) and mat_values[s_index] is not None:
                m = mat_values[s_index]
                if isinstance(m, int) and 0 <= m < len(materials):
                    color = materials[m]
            elif kind == "building":
                n = np.cross(world[tri[0, 1]] - world[tri[0, 0]], world[tri[0, 2]] - world[tri[0, 0]])
                if np.linalg.norm(n) > 0 and abs(n[1]) / np.linalg.norm(n) > 0.3:
                    color = np.array(_ROOF_COLOR)
            if tex >= 0:  # the untextured fallback colour of a textured surface: its image's mean
                color = appearance.mean_color(tex)
            tris_obj.append(tri)
            cols_obj.append(np.tile(color, (len(tri), 1)))
            tex_obj.append((np.full(len(tri), tex, np.int32), tri_uv))
        if tris_obj:
            root = root_of(key)
            groups.setdefault(root, []).extend(tris_obj)
            group_colors.setdefault(root, []).extend(cols_obj)
            group_tex.setdefault(root, []).extend(tex_obj)
    if skipped:
        warnings.warn(
            f"{path}: skipped geometries without surfaces: {dict(sorted(skipped.items()))}",
            StudykitWarning,
            stacklevel=3,
        )
    parts = []
    for root in groups:
        ctype = city_objects[root].get("type", "GenericCityObject")
        kind, material = _CITYJSON_KINDS.get(ctype, ("other", "plain"))
        tri = np.concatenate(groups[root])
        used, inverse = np.unique(tri, return_inverse=True)
        color = np.array(_CITYJSON_COLORS.get(ctype, KIND_COLORS.get(kind, KIND_COLORS["other"])))
        parts.append(Part(root, kind, material, color, world[used], inverse.reshape(-1, 3),
                          np.concatenate(group_colors[root]), appearance.textures(group_tex[root])))
    appearance.warn()
    crs = (d.get("metadata") or {}).get("referenceSystem")
    return assemble(path, parts, {"format": "cityjson", "version": version, "crs": crs}, recenter="always")



def _highest_lod(geoms: list) -> dict:
    def lod(g):
        try:
            return float(str(g.get("lod", 0)))
        except ValueError:
            return 0.0

    return max((g for g in geoms if isinstance(g, dict)), key=lod, default={})


def _cityjson_surfaces(geom: dict, path: Path, key: str, skipped: dict[str, int]) -> list[list[list[int]]]:
    """Surfaces (each a list of rings of vertex indices) of one CityJSON geometry."""
    gtype = geom.get("type")
    b = geom.get("boundaries")
    if gtype in ("MultiPoint", "MultiLineString", "GeometryInstance") or b is None:
        skipped[str(gtype)] = skipped.get(str(gtype), 0) + 1
        return []
    try:
        if gtype in ("MultiSurface", "CompositeSurface"):
            surfaces = b
        elif gtype == "Solid":
            surfaces = [s for shell in b for s in shell]
        elif gtype in ("MultiSolid", "CompositeSolid"):
            surfaces = [s for solid in b for shell in solid for s in shell]
        else:
            raise FormatError(f"{path}: CityObjects[{key!r}] has unknown geometry type {gtype!r}")
        for s in surfaces:
            if not isinstance(s, list) or not all(isinstance(r, list) for r in s):
                raise TypeError
    except TypeError:
        raise FormatError(
            f"{path}: CityObjects[{key!r}] {gtype} boundaries are not nested lists of vertex indices"
        ) from None
    return surfaces


def _material_values(geom: dict):
    """Per-surface material indices of a geometry's first material theme, flattened."""
    mat = geom.get("material")
    if not isinstance(mat, dict) or not mat:
        return None
    theme = mat[sorted(mat)[0]]
    if "value" in theme:
        return _Repeat(theme["value"])
    values = theme.get("values")
    if values is None:
        return None
    gtype = geom.get("type")
    if gtype == "Solid":
        return [v for shell in values for v in shell]
    if gtype in ("MultiSolid", "CompositeSolid"):
        return [v for solid in values for shell in solid for v in shell]
    return list(values)


class _Repeat:
    """One material index for every surface."""

    def __init__(self, value) -> None:
        self.value = value

    def __len__(self) -> int:
        return 1 << 62

    def __getitem__(self, i):
        return self.value


def _cityjson_materials(d: dict) -> list[np.ndarray]:
    out = []
    for m in (d.get("appearance") or {}).get("materials", []) or []:
        c = m.get("diffuseColor", [0.7, 0.7, 0.7]) if isinstance(m, dict) else [0.7, 0.7, 0.7]
        try:
            out.append(np.clip(np.array(c, dtype=float)[:3], 0, 1))
        except (TypeError, ValueError):
            out.append(np.array([0.7, 0.7, 0.7]))
    return out


def triangulate(world: np.ndarray, rings: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of a planar polygon with holes (mapbox-earcut): ``(vertex indices (m, 3),
    corners (m, 3))``, the corners as positions in the rings' concatenated vertex list."""
    import mapbox_earcut

    empty = np.zeros((0, 3), np.int64)
    if not rings or any(len(r) < 3 for r in rings):
        return empty, empty
    idx = np.concatenate([np.asarray(r, np.int64) for r in rings])
    pts = world[idx]
    if len(rings) == 1 and len(rings[0]) == 3:
        return idx[None, :], np.arange(3)[None, :]
    # Newell's normal of the outer ring, then drop its dominant axis to get a 2-D polygon
    outer = world[np.asarray(rings[0], np.int64)]
    nxt = np.roll(outer, -1, axis=0)
    normal = np.array(
        [
            np.sum((outer[:, 1] - nxt[:, 1]) * (outer[:, 2] + nxt[:, 2])),
            np.sum((outer[:, 2] - nxt[:, 2]) * (outer[:, 0] + nxt[:, 0])),
            np.sum((outer[:, 0] - nxt[:, 0]) * (outer[:, 1] + nxt[:, 1])),
        ]
    )
    if not np.any(normal):
        return empty, empty
    drop = int(np.argmax(np.abs(normal)))
    keep = [a for a in range(3) if a != drop]
    ends = np.cumsum([len(r) for r in rings]).astype(np.uint32)
    local = np.asarray(mapbox_earcut.triangulate_float64(pts[:, keep], ends), np.int64).reshape(-1, 3)
    return idx[local], local


def _texture_values(geom: dict):
    """Per-surface ring entries ``[[texture, uv index, ...] per ring]`` of a geometry's
    first texture theme, flattened like its surfaces (``None`` where a surface has none)."""
    tex = geom.get("texture")
    if not isinstance(tex, dict) or not tex:
        return None
    theme = tex[sorted(tex)[0]]
    values = theme.get("values") if isinstance(theme, dict) else None
    if not isinstance(values, list):
        return None
    gtype = geom.get("type")
    try:
        if gtype == "Solid":
            return [v for shell in values for v in (shell or [])]
        if gtype in ("MultiSolid", "CompositeSolid"):
            return [v for solid in values for shell in (solid or []) for v in (shell or [])]
    except TypeError:
        return None
    return list(values)


class _Appearance:
    """The file's texture images (loaded on first use, relative to its folder) and texture
    coordinates, and the tally of images that could not be used."""

    def __init__(self, path: Path, d: dict) -> None:
        app = d.get("appearance") or {}
        self.path = path
        self.entries = app.get("textures") or [] if isinstance(app, dict) else []
        try:
            self.vt = np.asarray(app.get("vertices-texture") or [], float).reshape(-1, 2)
        except (TypeError, ValueError):
            raise FormatError(f"{path}: appearance 'vertices-texture' must be a list of [u, v] numbers") from None
        self.images: dict[int, np.ndarray | None] = {}
        self.missing: dict[str, str] = {}
        self.referenced: set[int] = set()
        self.means: dict[int, np.ndarray] = {}

    def _image(self, t: int) -> np.ndarray | None:
        if t not in self.images:
            self.referenced.add(t)
            entry = self.entries[t] if 0 <= t < len(self.entries) else None
            name = str(entry.get("image")) if isinstance(entry, dict) and entry.get("image") else f"texture #{t}"
            image = None
            if entry is None:
                self.missing[name] = f"appearance.textures has {len(self.entries)} entries"
            else:
                file = (self.path.parent / name)
                if not file.is_file():
                    self.missing[name] = f"no file {file}"
                else:
                    try:
                        from PIL import Image

                        with Image.open(file) as im:
                            image = opaque_rgb(im)
                    except (OSError, ValueError) as exc:
                        self.missing[name] = f"unreadable: {exc}"
            self.images[t] = image
        return self.images[t]

    def surface(self, tex_values, s_index: int, rings, kept: list[int], local: np.ndarray):
        """``(texture index or -1, uv (m, 3, 2))`` of one triangulated surface."""
        none = -1, np.zeros((len(local), 3, 2), np.float32)
        if tex_values is None or s_index >= len(tex_values):
            return none
        entry = tex_values[s_index]
        if not isinstance(entry, list) or not entry or not isinstance(entry[0], list) or not entry[0] \
                or not isinstance(entry[0][0], int):
            return none
        t = entry[0][0]
        uv_idx = []
        for r in kept:
            ring_entry = entry[r] if r < len(entry) else None
            if not isinstance(ring_entry, list) or len(ring_entry) != len(rings[r]) + 1:
                return none
            uv_idx.extend(ring_entry[1:])
        if any(not isinstance(i, int) or i < 0 or i >= len(self.vt) for i in uv_idx):
            raise FormatError(f"{self.path}: a texture value refers to a texture vertex outside "
                              f"'vertices-texture' (valid 0..{len(self.vt) - 1})")
        if self._image(t) is None:
            return none
        uv = self.vt[np.asarray(uv_idx, np.int64)][local]
        return t, uv.astype(np.float32)

    def mean_color(self, t: int) -> np.ndarray:
        """The image's mean colour (averaged in linear light, sRGB-encoded in [0, 1])."""
        if t not in self.means:
            self.means[t] = mean_srgb(self.images[t])
        return self.means[t]

    def textures(self, items: list[tuple[np.ndarray, np.ndarray]]) -> SceneTextures | None:
        """The textures of one object from its surfaces' ``(texture per triangle, uv)``."""
        tex = np.concatenate([t for t, _ in items])
        if not np.any(tex >= 0):
            return None
        used = sorted(int(t) for t in np.unique(tex[tex >= 0]))
        remap = np.full(max(used) + 2, -1, np.int32)
        remap[used] = np.arange(len(used))
        return SceneTextures(tuple(self.images[t] for t in used), np.ones((len(used), 3)),
                             remap[tex], np.concatenate([uv for _, uv in items]))

    def warn(self) -> None:
        warn_missing_textures(self.path, self.missing, len(self.referenced),
                              "the CityJSON material colour where one is given, else the default colour of their "
                              "object type")



#: format name -> (suffixes, parse function(path, **options) -> Scene)
loaders = {"cityjson": ((".city.json",), parse_cityjson)}
