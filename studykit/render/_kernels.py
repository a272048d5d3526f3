"""Compiled per-pixel kernels of the renderer (numba): shading, shadow-ray set-up, texture
lookup, sRGB encoding, edge detection and the adaptive supersampling resolve.

There is no separate NumPy path: with ``NUMBA_DISABLE_JIT=1`` the very same functions run as
plain Python (slowly), which is how the kernels can be stepped through in a debugger.

Every kernel works on one ray at a time, in float32, with no reductions across rays, so a
frame's result does not depend on the number of threads (``prange`` only splits the loop):
the frames of a clip are the same bit for bit whether rendered by 1 thread or many, in one
process or in workers. The compiled machine code is cached (``cache=True``) under the user's
cache folder (``$XDG_CACHE_HOME/studykit/numba``, or ``$NUMBA_CACHE_DIR`` when set), so only
the first import on a machine pays the compile time.

Colour: albedos and texels are sRGB-encoded; the tables hold them decoded to linear light
(the sRGB curve, IEC 61966-2-1), lighting is linear, and the output is encoded back with the
sRGB curve through a 65,536-entry table (exact to 0.05 of an 8-bit step, cheaper than a
power per channel).
"""

from __future__ import annotations

import enum
import math
import os
from pathlib import Path

import warnings

import numba
import numpy as np

# open3d brings an older TBB than numba's TBB layer accepts; numba then falls back to its
# OpenMP layer (the one it uses anyway) but says so on every first launch
warnings.filterwarnings("ignore", message="The TBB threading layer requires TBB version",
                        category=numba.NumbaWarning)

__all__ = [
    "P",
    "SRGB_ENCODE",
    "SRGB_DECODE_U8",
    "srgb_to_linear",
    "linear_to_srgb",
    "shadow_rays",
    "shadow_rays_between",
    "subsample_shadow_rays",
    "apply_occlusion",
    "shade",
    "encode",
    "find_edges",
    "camera_rays",
    "subsample_rays",
    "resolve_samples",
]


def _cache_dir() -> str:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return str(Path(base) / "studykit" / "numba")


# numba picks a function's cache folder when it is decorated: point it at the user cache for
# the decorations of this module only, and restore the global setting for everyone else.
_saved_cache_dir = numba.config.CACHE_DIR
numba.config.CACHE_DIR = _cache_dir()
try:
    _jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    _ijit = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
    _pjit = numba.njit(cache=True, nogil=True, error_model="numpy", parallel=True)

    # --- sRGB ------------------------------------------------------------------------------

    def srgb_to_linear(c):
        """sRGB-encoded values in [0, 1] (any shape) to linear light (float32)."""
        c = np.asarray(c, np.float64)
        lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
        return lin.astype(np.float32)

    def linear_to_srgb(c):
        """Linear light in [0, 1] (any shape) to sRGB-encoded values (float64)."""
        c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
        return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)

    _LUT_N = 65536
    #: uint8 sRGB code of linear values i / 65535
    SRGB_ENCODE = np.round(linear_to_srgb(np.arange(_LUT_N) / (_LUT_N - 1)) * 255.0).astype(np.uint8)
    #: linear float32 of every 8-bit sRGB code
    SRGB_DECODE_U8 = srgb_to_linear(np.arange(256) / 255.0)

    # --- the look's constants, one float32 vector ---------------------------------------------

    class P(enum.IntEnum):
        """Indices into the float32 parameter vector the shading kernel takes."""

        SUN = 0  # 3: unit vector towards the sun
        SUN_COL = 3  # 3: linear sun colour x intensity
        AMB_COL = 6  # 3: linear ambient (sky) light
        HAZE_COL = 9  # 3: linear horizon colour the haze fades to
        ZENITH = 12  # 3
        BELOW = 15  # 3
        WINDOW = 18  # 3
        GROUND = 21  # 3: virtual ground colour
        SUN_RAW = 24  # 3: linear sun colour without the intensity (water glint, sky disc)
        HAZE_K = 27  # -1 / haze distance (0: no haze)
        INV_FLOOR = 28
        INV_WINDOW = 29
        PIXEL_ANGLE = 30  # rad per pixel (pattern and texture filtering)
        GROUND_Y = 31
        VIRTUAL_GROUND = 32  # 1.0 or 0.0
        SUN_UP = 33  # max(sun.y, 0)
        N = 34

    # material codes, the order of studykit.scene.MATERIALS
    _PLAIN, _FACADE, _ROOF, _WATER, _GRASS, _ASPHALT, _FOLIAGE, _METAL, _STONE = range(9)

    @_ijit
    def _sky(dx, dy, dz, p):
        """Linear sky colour of a unit view direction."""
        if dy < 0.0:
            u = min(-dy * np.float32(6.0), np.float32(1.0))
            r = p[P.HAZE_COL] + (p[P.BELOW] - p[P.HAZE_COL]) * u
            g = p[P.HAZE_COL + 1] + (p[P.BELOW + 1] - p[P.HAZE_COL + 1]) * u
            b = p[P.HAZE_COL + 2] + (p[P.BELOW + 2] - p[P.HAZE_COL + 2]) * u
        else:
            u = math.sqrt(dy)
            r = p[P.HAZE_COL] + (p[P.ZENITH] - p[P.HAZE_COL]) * u
            g = p[P.HAZE_COL + 1] + (p[P.ZENITH + 1] - p[P.HAZE_COL + 1]) * u
            b = p[P.HAZE_COL + 2] + (p[P.ZENITH + 2] - p[P.HAZE_COL + 2]) * u
        c = dx * p[P.SUN] + dy * p[P.SUN + 1] + dz * p[P.SUN + 2]
        if c > np.float32(0.85):
            c2 = c * c
            c8 = c2 * c2 * c2 * c2
            c24 = c8 * c8 * c8
            c600 = _ipow(c24, 25)
            k = np.float32(0.35) * c24 + np.float32(0.6) * c600
            r += k * p[P.SUN_RAW]
            g += k * p[P.SUN_RAW + 1]
            b += k * p[P.SUN_RAW + 2]
        return r, g, b

    @_ijit
    def _ipow(x, n):
        """x ** n for an integer n >= 1, by squaring in float32 (numba's ``**`` with an integer
        literal multiplied n times: 300 products per water pixel for the sun's glint)."""
        out = np.float32(1.0)
        while n > 0:
            if n & 1:
                out *= x
            x *= x
            n >>= 1
        return out

    @_ijit
    def _wave(x):
        """sin(x) to within 0.001 (a parabola refined once; the ground's variation pattern
        does not need libm's accuracy, and four sines per grass pixel cost more than the rest
        of its shading)."""
        tau = np.float32(6.2831855)
        x = x - tau * np.floor(x * np.float32(0.15915494) + np.float32(0.5))  # to [-pi, pi)
        y = np.float32(1.2732395) * x - np.float32(0.40528473) * x * abs(x)
        return np.float32(0.225) * (y * abs(y) - y) + y

    @_jit
    def _texel(texels, off, w, h, s, t):
        """Bilinear, wrapping lookup at texture coordinates (s, t) (origin bottom-left) in one
        mip level stored as sRGB uint8 rows from the top; linear RGB."""
        x = s * w - np.float32(0.5)
        y = (np.float32(1.0) - t) * h - np.float32(0.5)
        fx0 = math.floor(x)
        fy0 = math.floor(y)
        ax = x - fx0
        ay = y - fy0
        x0 = int(fx0) % w
        y0 = int(fy0) % h
        x1 = (x0 + 1) % w
        y1 = (y0 + 1) % h
        w00 = (1 - ax) * (1 - ay)
        w10 = ax * (1 - ay)
        w01 = (1 - ax) * ay
        w11 = ax * ay
        i00 = off + (y0 * w + x0) * 3
        i10 = off + (y0 * w + x1) * 3
        i01 = off + (y1 * w + x0) * 3
        i11 = off + (y1 * w + x1) * 3
        lut = SRGB_DECODE_U8
        r = w00 * lut[texels[i00]] + w10 * lut[texels[i10]] + w01 * lut[texels[i01]] + w11 * lut[texels[i11]]
        g = (w00 * lut[texels[i00 + 1]] + w10 * lut[texels[i10 + 1]] + w01 * lut[texels[i01 + 1]]
             + w11 * lut[texels[i11 + 1]])
        b = (w00 * lut[texels[i00 + 2]] + w10 * lut[texels[i10 + 2]] + w01 * lut[texels[i01 + 2]]
             + w11 * lut[texels[i11 + 2]])
        return r, g, b

    @_jit
    def _texture(tex, s, t, lod, texels, levels, n_levels):
        """Trilinear (mip-mapped) lookup in texture ``tex`` at level of detail ``lod`` (log2
        of texels per pixel footprint)."""
        top = n_levels[tex] - 1
        if lod <= 0.0 or top == 0:
            lvl = 0
            frac = np.float32(0.0)
        elif lod >= top:
            lvl = top
            frac = np.float32(0.0)
        else:
            lvl = int(lod)
            frac = np.float32(lod - lvl)
        r, g, b = _texel(texels, levels[tex, lvl, 0], levels[tex, lvl, 1], levels[tex, lvl, 2], s, t)
        if frac > 0.0:
            r1, g1, b1 = _texel(texels, levels[tex, lvl + 1, 0], levels[tex, lvl + 1, 1], levels[tex, lvl + 1, 2], s, t)
            r += (r1 - r) * frac
            g += (g1 - g) * frac
            b += (b1 - b) * frac
        return r, g, b

    @_ijit
    def _code(v):
        """8-bit sRGB code of a linear value."""
        x = min(max(v, np.float32(0.0)), np.float32(1.0))
        return SRGB_ENCODE[int(x * np.float32(65535.0) + np.float32(0.5))]

    @_pjit
    def shade(rays, t_hit, prim, normals, uvs, vis, p, color, material, obj, tri_tex, tri_uv, tri_density, tex_factor,
              texels, levels, n_levels, out_u8, out_lin, out_ids):
        """Shade every ray: into ``out_u8`` (N, 3) sRGB uint8 when it has N rows, else into
        ``out_lin`` (N, 3) linear float32 (for supersampling, which averages in linear light).

        In the same pass (one read of the buffers instead of three): ``vis`` (N,) goes from
        the shadow passes' codes to 1 where the sun is seen and 0 elsewhere (1 or 4 mean
        lit, see :func:`shadow_rays_between`), and ``out_ids`` (N,) int32 gets the hit's
        object id from ``obj`` (per triangle, last row -1 for a miss)."""
        n = len(t_hit)
        to_u8 = out_u8.shape[0] == n
        for i in numba.prange(n):
            v = vis[i]
            vis[i] = 1 if (v == 1 or v == 4) else 0
            out_ids[i] = obj[prim[i]]
            # the per-ray shading is written out in the loop: numba passes a called
            # function's arrays with reference counting, which cost more than the shading
            ox, oy, oz = rays[i, 0], rays[i, 1], rays[i, 2]
            dx, dy, dz = rays[i, 3], rays[i, 4], rays[i, 5]
            tri = prim[i]
            if tri < 0:
                r, g, b = _sky(dx, dy, dz, p)
                if p[P.VIRTUAL_GROUND] > 0.0 and dy < 0.0:
                    tg = (p[P.GROUND_Y] - oy) / dy
                    if tg > 0.0:
                        light = p[P.SUN_UP]
                        gr = p[P.GROUND] * (light * p[P.SUN_COL] + p[P.AMB_COL])
                        gg = p[P.GROUND + 1] * (light * p[P.SUN_COL + 1] + p[P.AMB_COL + 1])
                        gb = p[P.GROUND + 2] * (light * p[P.SUN_COL + 2] + p[P.AMB_COL + 2])
                        f = math.exp(tg * p[P.HAZE_K])
                        r = p[P.HAZE_COL] + (gr - p[P.HAZE_COL]) * f
                        g = p[P.HAZE_COL + 1] + (gg - p[P.HAZE_COL + 1]) * f
                        b = p[P.HAZE_COL + 2] + (gb - p[P.HAZE_COL + 2]) * f
            else:
                t = t_hit[i]
                nx, ny, nz = normals[i, 0], normals[i, 1], normals[i, 2]
                ndd = nx * dx + ny * dy + nz * dz
                if ndd > 0.0:  # turn the normal towards the viewer
                    nx, ny, nz, ndd = -nx, -ny, -nz, -ndd
                px, py, pz = ox + dx * t, oy + dy * t, oz + dz * t
                mat = material[tri]
                footprint = t * p[P.PIXEL_ANGLE]
                tex = tri_tex[tri]
                if tex >= 0:
                    b1, b2 = uvs[i, 0], uvs[i, 1]
                    b0 = np.float32(1.0) - b1 - b2
                    s = b0 * tri_uv[tri, 0, 0] + b1 * tri_uv[tri, 1, 0] + b2 * tri_uv[tri, 2, 0]
                    tt = b0 * tri_uv[tri, 0, 1] + b1 * tri_uv[tri, 1, 1] + b2 * tri_uv[tri, 2, 1]
                    # the pixel's footprint on the surface grows as it is seen at a grazing angle
                    slant = max(-ndd, np.float32(0.2))
                    lod = math.log2(max(footprint / slant, np.float32(1e-6))) + tri_density[tri]
                    r, g, b = _texture(tex, s, tt, lod, texels, levels, n_levels)
                    r *= tex_factor[tex, 0]
                    g *= tex_factor[tex, 1]
                    b *= tex_factor[tex, 2]
                else:
                    r, g, b = color[tri, 0], color[tri, 1], color[tri, 2]
                # the procedural patterns stand in for detail an untextured model lacks; a texture
                # (a photographed facade, say) has its own
                if tex < 0 and mat == _FACADE and abs(ny) < 0.3:
                    # window rows on vertical walls: position along the wall (perpendicular to the
                    # normal, symmetric in its sign) in window pitches, and up it in storeys
                    fs = (px * nz - pz * nx) * p[P.INV_WINDOW]
                    fs -= np.floor(fs)
                    fy = py * p[P.INV_FLOOR]
                    fy -= np.floor(fy)
                    window = fs > 0.2 and fs < 0.8 and fy > 0.3 and fy < 0.8 and py > 2.2
                    # blend towards the pattern's mean where a window is smaller than a pixel (no moire)
                    fade = min(max((footprint - np.float32(0.35)) / np.float32(0.9), np.float32(0.0)), np.float32(1.0))
                    shop = np.float32(0.7) if py < 2.2 else np.float32(1.0)
                    cov, rest = np.float32(0.3), np.float32(0.7)
                    gr, gg, gb = p[P.WINDOW], p[P.WINDOW + 1], p[P.WINDOW + 2]
                    if window:
                        r = (gr + rest * (r - gr) * fade) * shop
                        g = (gg + rest * (g - gg) * fade) * shop
                        b = (gb + rest * (b - gb) * fade) * shop
                    else:
                        r = (r + cov * (gr - r) * fade) * shop
                        g = (g + cov * (gg - g) * fade) * shop
                        b = (b + cov * (gb - b) * fade) * shop
                elif tex < 0 and (mat == _GRASS or mat == _FOLIAGE):
                    # periods of 100 m and more only: finer patterns alias at aerial distances
                    f = np.float32(1.0) + np.float32(0.16) * _wave(px * np.float32(0.045) + _wave(pz * np.float32(0.031))) \
                        * _wave(pz * np.float32(0.052) + np.float32(0.7) * _wave(px * np.float32(0.027)))
                    r *= f
                    g *= f
                    b *= f
                cos_sun = nx * p[P.SUN] + ny * p[P.SUN + 1] + nz * p[P.SUN + 2]
                direct = cos_sun if (cos_sun > 0.0 and vis[i] != 0) else np.float32(0.0)
                amb = ny * np.float32(0.45) + np.float32(0.55)  # hemispherical sky light
                lr = r * (direct * p[P.SUN_COL] + amb * p[P.AMB_COL])
                lg = g * (direct * p[P.SUN_COL + 1] + amb * p[P.AMB_COL + 1])
                lb = b * (direct * p[P.SUN_COL + 2] + amb * p[P.AMB_COL + 2])
                if mat == _WATER:
                    cos_i = min(max(-ndd, np.float32(0.0)), np.float32(1.0))
                    fres = np.float32(0.02) + np.float32(0.98) * _ipow(np.float32(1.0) - cos_i, 5)
                    rx, ry, rz = dx + 2 * cos_i * nx, dy + 2 * cos_i * ny, dz + 2 * cos_i * nz
                    sr, sg, sb = _sky(rx, ry, rz, p)
                    gl = min(max(rx * p[P.SUN] + ry * p[P.SUN + 1] + rz * p[P.SUN + 2], np.float32(0.0)), np.float32(1.0))
                    gl = np.float32(1.5) * _ipow(gl, 300)
                    lr = lr * (1 - fres) + sr * fres + gl * p[P.SUN_RAW]
                    lg = lg * (1 - fres) + sg * fres + gl * p[P.SUN_RAW + 1]
                    lb = lb * (1 - fres) + sb * fres + gl * p[P.SUN_RAW + 2]
                elif mat == _METAL and direct > 0.0:
                    k = np.float32(2.0) * ndd
                    rx, ry, rz = dx - k * nx, dy - k * ny, dz - k * nz
                    sp = min(max(rx * p[P.SUN] + ry * p[P.SUN + 1] + rz * p[P.SUN + 2], np.float32(0.0)), np.float32(1.0))
                    sp = np.float32(0.5) * _ipow(sp, 40)
                    lr += sp * p[P.SUN_COL]
                    lg += sp * p[P.SUN_COL + 1]
                    lb += sp * p[P.SUN_COL + 2]
                f = math.exp(t * p[P.HAZE_K])
                r, g, b = (p[P.HAZE_COL] + (lr - p[P.HAZE_COL]) * f, p[P.HAZE_COL + 1] + (lg - p[P.HAZE_COL + 1]) * f,
                        p[P.HAZE_COL + 2] + (lb - p[P.HAZE_COL + 2]) * f)
            if to_u8:
                out_u8[i, 0] = _code(r)
                out_u8[i, 1] = _code(g)
                out_u8[i, 2] = _code(b)
            else:
                out_lin[i, 0] = r
                out_lin[i, 1] = g
                out_lin[i, 2] = b

    @_pjit
    def encode(lin, out):
        """Linear float32 (N, 3) to sRGB uint8 (N, 3)."""
        for i in numba.prange(lin.shape[0]):
            out[i, 0] = _code(lin[i, 0])
            out[i, 1] = _code(lin[i, 1])
            out[i, 2] = _code(lin[i, 2])

    # --- shadows ---------------------------------------------------------------------------------

    # The loops below are serial (they compact rays into a list) and call helpers with scalars
    # only: a compiled helper that takes arrays is called with reference counting on each of
    # them, which costs more per pixel than the work (measured 8x on the edge pass).

    @_ijit
    def _faces(nx, ny, nz, dx, dy, dz, sx, sy, sz):
        """Does the surface with normal n, seen along d, face the sun s (n turned to the viewer)?"""
        if nx * dx + ny * dy + nz * dz > 0.0:
            nx, ny, nz = -nx, -ny, -nz
        return nx * sx + ny * sy + nz * sz > 0.0

    @_jit
    def shadow_rays(rays, t_hit, prim, normals, sun, width, out_rays, out_index, vis):
        """Gather a shadow ray towards ``sun`` for the hits whose surface faces the sun.

        With ``width`` > 0 the rays form an image of that width and only its checkerboard's
        "black" pixels ((row + column) even) get a ray now; the others that face the sun are
        marked 2 in ``vis`` for :func:`shadow_rays_between`. Writes the rays into
        ``out_rays`` (N, 6) and their indices into ``out_index``, marks them 1 in ``vis`` (0
        for hits turned away from the sun and misses); returns how many there are.
        """
        sx, sy, sz = sun[0], sun[1], sun[2]
        k = 0
        for i in range(len(t_hit)):
            vis[i] = 0
            if prim[i] < 0 or not _faces(normals[i, 0], normals[i, 1], normals[i, 2], rays[i, 3], rays[i, 4],
                                         rays[i, 5], sx, sy, sz):
                continue
            if width > 0 and ((i // width) + (i % width)) % 2 == 1:
                vis[i] = 2
                continue
            t = t_hit[i]
            out_rays[k, 0] = rays[i, 0] + rays[i, 3] * t
            out_rays[k, 1] = rays[i, 1] + rays[i, 4] * t
            out_rays[k, 2] = rays[i, 2] + rays[i, 5] * t
            out_rays[k, 3] = sx
            out_rays[k, 4] = sy
            out_rays[k, 5] = sz
            out_index[k] = i
            vis[i] = 1
            k += 1
        return k

    @_jit
    def shadow_rays_between(rays, t_hit, prim, obj, normals, sun, width, out_rays, out_index, vis):
        """Settle the pixels :func:`shadow_rays` left pending (``vis`` 2) from their four
        checkerboard neighbours, after those were tested (``vis`` 1 lit, 3 blocked, see
        :func:`apply_occlusion`): where every neighbour inside the image lies on the same
        triangle, or on the same object facing the same way (normals within 11°) at a depth
        within 5 %, and was tested with one answer, the pixel takes that answer; a ray is
        gathered for every other one (returns how many). Shadow edges, object edges and
        creases so keep their own rays; only the insides of lit or shadowed surfaces are
        filled in.
        """
        sx, sy, sz = sun[0], sun[1], sun[2]
        n = len(t_hit)
        height = n // width
        near = np.float32(0.05)
        k = 0
        for i in range(n):
            if vis[i] != 2:
                continue
            row = i // width
            col = i - row * width
            tri = prim[i]
            answer = -1
            agree = True
            for step in range(4):
                if step == 0:
                    if col == 0:
                        continue
                    j = i - 1
                elif step == 1:
                    if col + 1 >= width:
                        continue
                    j = i + 1
                elif step == 2:
                    if row == 0:
                        continue
                    j = i - width
                else:
                    if row + 1 >= height:
                        continue
                    j = i + width
                v = vis[j]
                if (v != 1 and v != 3) or (answer >= 0 and v != answer):
                    agree = False
                    break
                answer = v
                if prim[j] == tri:
                    continue
                if obj[prim[j]] != obj[tri]:
                    agree = False
                    break
                dot = normals[i, 0] * normals[j, 0] + normals[i, 1] * normals[j, 1] + normals[i, 2] * normals[j, 2]
                if abs(dot) < 0.98 or abs(t_hit[i] - t_hit[j]) > near * t_hit[i]:
                    agree = False
                    break
            if agree and answer >= 0:
                vis[i] = 4 if answer == 1 else 5  # settled lit / shadowed, told apart from tested
                continue
            t = t_hit[i]
            out_rays[k, 0] = rays[i, 0] + rays[i, 3] * t
            out_rays[k, 1] = rays[i, 1] + rays[i, 4] * t
            out_rays[k, 2] = rays[i, 2] + rays[i, 5] * t
            out_rays[k, 3] = sx
            out_rays[k, 4] = sy
            out_rays[k, 5] = sz
            out_index[k] = i
            vis[i] = 1
            k += 1
        return k

    @_jit
    def subsample_shadow_rays(rays, t_hit, prim, obj, normals, sun, pixels, n_s, c_t, c_prim, c_normals, c_lit, width,
                              out_rays, out_index, vis):
        """Shadow rays of the sub-samples of edge pixels (sample ``j`` belongs to pixel
        ``pixels[j // n_s]``; ``c_*`` are the centre samples' buffers, ``c_lit`` 0/1).

        A sample that lands on its pixel centre's object, orientation (11°) and depth (5 %),
        where the centre's sun visibility agrees with its four neighbours on that object,
        takes the centre's answer; every other sun-facing sample gets a ray. Returns how
        many rays; ``vis`` gets 1 for rays and settled-lit samples, 0 otherwise."""
        sx, sy, sz = sun[0], sun[1], sun[2]
        n = len(t_hit)
        height = len(c_t) // width
        k = 0
        for j in range(n):
            vis[j] = 0
            if prim[j] < 0 or not _faces(normals[j, 0], normals[j, 1], normals[j, 2], rays[j, 3], rays[j, 4],
                                         rays[j, 5], sx, sy, sz):
                continue
            i = pixels[j // n_s]
            settled = False
            if c_prim[i] >= 0 and obj[c_prim[i]] == obj[prim[j]]:
                dot = normals[j, 0] * c_normals[i, 0] + normals[j, 1] * c_normals[i, 1] + normals[j, 2] * c_normals[i, 2]
                if abs(dot) >= 0.98 and abs(t_hit[j] - c_t[i]) <= np.float32(0.05) * c_t[i]:
                    row = i // width
                    col = i - row * width
                    settled = True
                    for step in range(4):
                        if step == 0:
                            q = i - 1 if col > 0 else -1
                        elif step == 1:
                            q = i + 1 if col + 1 < width else -1
                        elif step == 2:
                            q = i - width if row > 0 else -1
                        else:
                            q = i + width if row + 1 < height else -1
                        if q >= 0 and c_prim[q] >= 0 and obj[c_prim[q]] == obj[c_prim[i]] and c_lit[q] != c_lit[i]:
                            settled = False
                            break
            if settled:
                vis[j] = c_lit[i]
                continue
            t = t_hit[j]
            out_rays[k, 0] = rays[j, 0] + rays[j, 3] * t
            out_rays[k, 1] = rays[j, 1] + rays[j, 4] * t
            out_rays[k, 2] = rays[j, 2] + rays[j, 5] * t
            out_rays[k, 3] = sx
            out_rays[k, 4] = sy
            out_rays[k, 5] = sz
            out_index[k] = j
            vis[j] = 1
            k += 1
        return k

    @_jit
    def apply_occlusion(vis, index, blocked, mark):
        """Set ``vis`` to ``mark`` at the ``index`` entries whose shadow ray is ``blocked``."""
        for k in range(len(index)):
            if blocked[k]:
                vis[index[k]] = mark

    # --- adaptive supersampling ------------------------------------------------------------------

    @_jit
    def _contrasting(lin, i, j, contrast):
        """Do the colours of rays ``i`` and ``j`` differ by more than ``contrast`` in some
        channel on a gamma-2 scale (a cheap stand-in for sRGB's curve)?"""
        for c in range(3):
            a = math.sqrt(max(lin[i, c], np.float32(0.0)))
            b = math.sqrt(max(lin[j, c], np.float32(0.0)))
            if abs(a - b) > contrast:
                return True
        return False

    @_jit
    def find_edges(h, w, obj, prim, t_hit, normals, vis, lin, contrast, out_pixels):
        """Pixels on an edge of the image: where the object, the surface orientation, the
        sun's visibility or the depth (by more than 10 %) change to a 4-neighbour, and (with
        ``contrast`` > 0) the two colours ``lin`` (N, 3, linear) differ by more than
        ``contrast`` in some channel on a gamma-2 scale (an edge between two nearly equal
        colours shows no staircase worth its rays). Neighbours on one triangle are never an
        edge (one plane, one sun). Writes their flat indices into ``out_pixels`` in
        increasing order; returns their number."""
        n = h * w
        flag = np.zeros(n, np.uint8)
        lim = np.float32(0.1)
        for i in range(n):
            x = i % w
            for step in range(2):
                if step == 0:
                    if x + 1 >= w:
                        continue
                    j = i + 1
                else:
                    j = i + w
                    if j >= n:
                        continue
                if vis[i] != vis[j]:
                    edge = True
                elif prim[i] == prim[j]:
                    continue
                elif obj[i] != obj[j]:
                    edge = True
                elif obj[i] < 0:
                    continue
                else:
                    dot = normals[i, 0] * normals[j, 0] + normals[i, 1] * normals[j, 1] + normals[i, 2] * normals[j, 2]
                    ti, tj = t_hit[i], t_hit[j]
                    edge = abs(dot) < np.float32(0.95) or abs(ti - tj) > lim * min(ti, tj)
                if edge and contrast > 0.0:
                    edge = _contrasting(lin, i, j, contrast)
                if edge:
                    flag[i] = 1
                    flag[j] = 1
        k = 0
        for i in range(n):
            if flag[i]:
                out_pixels[k] = i
                k += 1
        return k

    @_pjit
    def camera_rays(w, h, origin, f, up, right, tx, ty, fill_origin, out):
        """Rays (w * h, 6) through the pixel centres of a w x h image, row-major from the top
        left (:func:`studykit.geometry.pixel_rays`, in float64 and stored as float32);
        ``fill_origin`` False keeps origin columns that already hold ``origin``."""
        for row in numba.prange(h):
            v = (1.0 - 2.0 * (row + 0.5) / h) * ty
            for col in range(w):
                u = (2.0 * (col + 0.5) / w - 1.0) * tx
                d0 = f[0] + v * up[0] + u * right[0]
                d1 = f[1] + v * up[1] + u * right[1]
                d2 = f[2] + v * up[2] + u * right[2]
                inv = 1.0 / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                j = row * w + col
                if fill_origin:
                    out[j, 0] = origin[0]
                    out[j, 1] = origin[1]
                    out[j, 2] = origin[2]
                out[j, 3] = d0 * inv
                out[j, 4] = d1 * inv
                out[j, 5] = d2 * inv

    @_jit
    def subsample_rays(pixels, w, h, offsets, origin, f, up, right, tx, ty, out):
        """Rays through sub-pixel ``offsets`` (S, 2) (pixel units, x right, y down from the
        centre) of the flat ``pixels``; ray ``k * S + s`` is sample ``s`` of pixel ``k``.
        ``f``, ``up``, ``right`` (3,) are the camera's world axes, ``tx``/``ty`` the tangents
        of the half fields of view (geometry.pixel_rays with shifted centres)."""
        n_s = offsets.shape[0]
        for k in numba.prange(len(pixels)):
            row = pixels[k] // w
            col = pixels[k] - row * w
            for s in range(n_s):
                u = (2.0 * (col + 0.5 + offsets[s, 0]) / w - 1.0) * tx
                v = (1.0 - 2.0 * (row + 0.5 + offsets[s, 1]) / h) * ty
                d0 = f[0] + v * up[0] + u * right[0]
                d1 = f[1] + v * up[1] + u * right[1]
                d2 = f[2] + v * up[2] + u * right[2]
                inv = 1.0 / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                j = k * n_s + s
                out[j, 0] = origin[0]
                out[j, 1] = origin[1]
                out[j, 2] = origin[2]
                out[j, 3] = d0 * inv
                out[j, 4] = d1 * inv
                out[j, 5] = d2 * inv

    @_jit
    def resolve_samples(lin, pixels, samples):
        """Replace each edge pixel's linear colour in ``lin`` (N, 3) by the mean of its centre
        sample and its S sub-samples ``samples`` (M * S, 3)."""
        n_s = samples.shape[0] // max(len(pixels), 1)
        wgt = np.float32(1.0 / (n_s + 1))
        for k in numba.prange(len(pixels)):
            i = pixels[k]
            for c in range(3):
                acc = lin[i, c]
                for s in range(n_s):
                    acc += samples[k * n_s + s, c]
                lin[i, c] = acc * wgt
finally:
    numba.config.CACHE_DIR = _saved_cache_dir
