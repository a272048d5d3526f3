"""What every study notebook does in its first cell, so that an executed notebook is readable.

- :func:`setup` returns the study output folder and makes matplotlib figures display as PNG
  (the figures are built as :class:`matplotlib.figure.Figure` without pyplot, which IPython
  would otherwise print as the text ``<Figure size ... with N Axes>``); it also switches off
  open3d's "WebVisualizer" banner, which open3d prints at import inside any Jupyter kernel.
- :func:`video` shows a clip inline with its path relative to the notebook's working folder,
  so the executed notebook plays it wherever the study folder is copied together with it.

Progress bars: ``studykit.pipeline.demo`` runs the notebooks with
``STUDYKIT_NOTEBOOK_PROGRESS=0``, and :func:`setup` then switches tqdm's bars off (a saved
notebook would keep each bar as a widget frozen at 0 %; the demo shows its own progress on the
terminal). In a live Jupyter session the bars are shown as usual.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["setup", "show_figures", "quiet_progress", "video", "PROGRESS_ENV"]

#: ``0`` in the environment: no progress bars in this kernel (set by the demo).
PROGRESS_ENV = "STUDYKIT_NOTEBOOK_PROGRESS"


def quiet_progress() -> None:
    """Switch off every ``tqdm.auto`` / ``tqdm.notebook`` bar made from now on in this process,
    also where the caller passes ``disable=False`` (studykit imports tqdm inside its functions,
    so they all see this)."""
    import tqdm.auto
    import tqdm.autonotebook
    import tqdm.notebook
    import tqdm.std

    class _Silent(tqdm.std.tqdm):
        def __init__(self, *args, **kwargs):
            kwargs["disable"] = True
            super().__init__(*args, **kwargs)

    for module in (tqdm.auto, tqdm.autonotebook, tqdm.notebook):
        module.tqdm = _Silent


def show_figures(dpi: int = 90) -> bool:
    """Register the PNG display of matplotlib figures in the running IPython kernel; returns
    whether a kernel was found (outside IPython this does nothing)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    if shell is None:
        return False
    from matplotlib_inline.backend_inline import set_matplotlib_formats

    set_matplotlib_formats("png", dpi=dpi, bbox_inches="tight")
    return True


def setup(out_dir: str | os.PathLike) -> Path:
    """Prepare a study notebook: figures shown inline as PNG, third-party banners off.
    Returns the study output folder ``out_dir`` as an absolute path (relative paths are taken
    from the repository root, :func:`studykit.pipeline.demo.locate`)."""
    # must precede the first import of open3d (the scene and identification packages load it)
    os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")
    show_figures()
    if os.environ.get(PROGRESS_ENV) == "0":
        quiet_progress()
    from .demo import locate

    return locate(out_dir)


def video(path: str | os.PathLike, width: int | None = None, *, loop: bool = True):
    """An inline ``<video>`` of ``path`` whose ``src`` is relative to the working folder (the
    notebook's folder in Jupyter and in the demo), not an absolute path of this machine."""
    from IPython.display import Video

    p = Path(path).resolve()
    try:
        src = Path(os.path.relpath(p, Path.cwd())).as_posix()
    except ValueError:  # another drive on Windows: nothing relative exists
        src = p.as_posix()
    attrs = "controls loop muted" if loop else "controls muted"
    return Video(src, html_attributes=attrs, width=width)
