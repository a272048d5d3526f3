"""``studykit render ...``: frames of a scene and the renderer's report figures.

- ``studykit render frame SCENE --position N U E --yaw-deg Y --pitch-deg P --out f.png``
- ``studykit render figures [--scene riverside] [--out-dir reports/figures]``: the frame
  strip and top-down map of two preview fly-bys past the water tower.

``SCENE`` is an example name (``riverside``, ``oldtown``), ``city:SEED`` or a scene file
(CityJSON, glTF, 3D Tiles, OBJ, PLY).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

__all__ = ["register", "load_any_scene", "demo_shot", "demo_trajectories", "write_report_figures"]


def load_any_scene(spec: str):
    """The scene a reference names: an example name, ``city:SEED`` or a scene file
    (:func:`studykit.scene.resolve`, the one grammar every command accepts)."""
    from ..scene import resolve

    return resolve(spec, where="SCENE")


def _antialias(text: str):
    return text if text == "adaptive" else int(text)


def _resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"resolution must be WIDTHxHEIGHT, e.g. 1280x720, got {text!r}") from None
    return w, h


def demo_shot(scene, landmark: str = "water_tower"):
    """Two keyframes framing ``landmark`` from the west-south-west and the west-north-west,
    high enough to look over the blocks between."""
    import numpy as np

    from .. import geometry
    from ..shot import Keyframe, Shot

    target = scene.bounding_cylinder(scene.object_by_name(landmark).id)
    kfs = []
    for bearing_deg in (-125.0, -55.0):
        b = math.radians(bearing_deg)
        pos = target.center + np.array([150.0 * math.cos(b), 50.0, 150.0 * math.sin(b)])
        yaw, pitch = geometry.yaw_pitch_from_direction(target.center - pos)
        kfs.append(Keyframe(pos, float(yaw), float(pitch), target=target, intended_screen=(0.0, 0.0)))
    return Shot(keyframes=tuple(kfs), scene=scene.name, resolution=(1280, 720), shot_id=f"demo-{landmark}")


def demo_trajectories(shot, duration_s: float = 12.0):
    """Two preview fly-bys between the shot's keyframes (not planner output): one with
    heading and pitch interpolated at a constant rate, one that holds the first heading."""
    from ._paths import linear_trajectory

    a, b = shot.keyframes[0], shot.keyframes[-1]
    velocity = (b.position - a.position) / duration_s
    dyaw = (b.yaw - a.yaw + math.pi) % (2 * math.pi) - math.pi
    interp = linear_trajectory(a.position, velocity, duration_s, a.yaw, a.pitch, yaw_rate=dyaw / duration_s,
                               pitch_rate=(b.pitch - a.pitch) / duration_s, method="interpolated angles", shot=shot)
    fixed = linear_trajectory(a.position, velocity, duration_s, a.yaw, a.pitch, method="fixed heading", shot=shot)
    return [interp, fixed]


def write_report_figures(scene_name: str = "riverside", out_dir: Path | str = "reports/figures", n: int = 5) -> list[Path]:
    """Render ``render-strip.png`` and ``render-map.png`` into ``out_dir``; returns the paths."""
    from ._figures import frame_strip, save_figure, top_down_map

    scene = load_any_scene(scene_name)
    shot = demo_shot(scene)
    trajs = demo_trajectories(shot)
    out = Path(out_dir)
    strip = frame_strip(scene, trajs, n=n, resolution=(480, 270), progress=True)
    strip.suptitle(f"{scene.name}: two preview fly-bys past the water tower "
                   "(rule-of-thirds lines dashed, projected target box yellow)", fontsize=9)
    paths = [save_figure(strip, out / "render-strip.png")]
    paths.append(save_figure(top_down_map(scene, trajs, margin_m=90.0), out / "render-map.png"))
    return paths


def _cmd_frame(args) -> int:
    from ._camera import render_frame
    from ._video import save_png

    scene = load_any_scene(args.scene)
    img = render_frame(scene, args.position, math.radians(args.yaw_deg), math.radians(args.pitch_deg),
                       math.radians(args.fov_deg), args.resolution, shadows=not args.no_shadows,
                       antialias=args.antialias)
    print(save_png(img, args.out))
    return 0


def _cmd_figures(args) -> int:
    for p in write_report_figures(args.scene, args.out_dir, args.n):
        print(p)
    return 0


def register(subparsers) -> None:
    """Add ``render frame`` and ``render figures`` to the ``studykit`` command line."""
    parser = subparsers.add_parser("render", help="render frames of a scene and the renderer's figures",
                                   description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="render_command", metavar="WHAT", required=True)
    frame = sub.add_parser("frame", help="one frame as PNG")
    frame.add_argument("scene", help="example name or scene file")
    frame.add_argument("--position", nargs=3, type=float, metavar=("NORTH", "UP", "EAST"), required=True,
                       help="camera position in metres (world frame: x north, y up, z east)")
    frame.add_argument("--yaw-deg", type=float, default=0.0, help="heading, 0 = north, 90 = east")
    frame.add_argument("--pitch-deg", type=float, default=-20.0, help="pitch, negative looks down")
    frame.add_argument("--fov-deg", type=float, default=50.0, help="vertical field of view")
    frame.add_argument("--resolution", type=_resolution, default=(1280, 720), help="WIDTHxHEIGHT")
    frame.add_argument("--antialias", type=_antialias, default=1,
                       help="rays per pixel side (1..4), or 'adaptive' (extra rays on edges only)")
    frame.add_argument("--no-shadows", action="store_true")
    frame.add_argument("--out", type=Path, required=True, help="PNG to write")
    frame.set_defaults(func=_cmd_frame)
    figs = sub.add_parser("figures", help="frame strip and top-down map for the report")
    figs.add_argument("--scene", default="riverside")
    figs.add_argument("--out-dir", type=Path, default=Path("reports/figures"))
    figs.add_argument("-n", type=int, default=5, help="frames per row")
    figs.set_defaults(func=_cmd_figures)


def main(argv=None) -> int:
    """Run the ``render`` subcommands on their own (``python -m studykit.render``)."""
    from ..errors import StudykitError

    parser = argparse.ArgumentParser(prog="python -m studykit.render")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["render", *(argv if argv is not None else __import__("sys").argv[1:])])
    try:
        return args.func(args)
    except StudykitError as exc:
        print(f"studykit render: error: {exc}", file=__import__("sys").stderr)
        return 1
