"""Shot editor benchmark: from the end of a drag to the redrawn optimised path, and the
320 × 180 preview frame.

Two measurements of the drag latency, both from the user's action to the new ``ours`` path:

- ``python``: ``ShotEditor`` with its widget view, the action fed to the view as the front
  end's message (``{"action": "move", ...}``) and the clock stopped when the ``ours`` path
  of that shot is published to the widget's ``plans`` trait (serialised as the comm would)
  — everything but the browser and the websocket;
- ``browser``: JupyterLab on loopback, the notebook ``00_design_a_shot`` in headless
  Chromium, a real mouse drag; the page's own clock from ``pointerup`` to the frame after the
  path was redrawn (``data-latencies`` on the editor element).

Shots of 2 to 6 keyframes (circling the water tower), 20 drags each after one warm-up
drag; a user pauses between drags, so each drag waits for both methods' plans before the
next. The first plan of a new keyframe count pays the planner's one-off problem build and is
reported on its own row. Load average and CPU seconds are recorded beside the wall times.

Targets (issue 16): median <= 0.3 s, p95 <= 0.6 s, preview <= 0.15 s.
``python -m benchmarks editor [--quick] [--no-browser]``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import secrets
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["main", "LabServer", "free_port", "open_editor_notebook", "drag_keyframe", "wait_replanned", "CHROMIUM",
           "CHROMIUM_ARGS"]

TARGET_MEDIAN_S = 0.3
TARGET_P95_S = 0.6
TARGET_PREVIEW_S = 0.15
REPO = Path(__file__).resolve().parents[1]
NOTEBOOK = REPO / "notebooks" / "00_design_a_shot.ipynb"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _load() -> float:
    return os.getloadavg()[0]


# ---------------------------------------------------------------------- JupyterLab
class LabServer:
    """JupyterLab on 127.0.0.1 with a fresh token, config and settings in ``root``, serving
    ``root`` with a copy of the editor notebook whose parameters cell is ``parameters``
    (the way papermill injects them)."""

    def __init__(self, root: Path, parameters: dict | None = None, notebook: Path = NOTEBOOK) -> None:
        self.root = Path(root)
        self.port = free_port()
        self.token = secrets.token_hex(16)
        self.parameters = dict(parameters or {})
        self.notebook_source = notebook
        self.proc: subprocess.Popen | None = None
        self.log = self.root / "jupyterlab.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def notebook_url(self, name: str = NOTEBOOK.name) -> str:
        return f"{self.url}/lab/tree/{name}?token={self.token}"

    def _write_notebook(self) -> Path:
        import nbformat

        nb = nbformat.read(self.notebook_source, as_version=4)
        cell = next(c for c in nb.cells if "parameters" in c.metadata.get("tags", []))
        lines = []
        for line in cell.source.splitlines():
            name = line.split("=", 1)[0].strip()
            lines.append(f"{name} = {self.parameters.pop(name)!r}" if name in self.parameters else line)
        lines += [f"{k} = {v!r}" for k, v in self.parameters.items()]
        cell.source = "\n".join(lines)
        out = self.root / self.notebook_source.name
        nbformat.write(nb, out)
        return out

    def _settings(self) -> Path:
        # no news or update checks (no network, and no toast over the page)
        settings = self.root / "lab-settings" / "@jupyterlab" / "apputils-extension"
        settings.mkdir(parents=True, exist_ok=True)
        (settings / "notification.jupyterlab-settings").write_text(
            json.dumps({"fetchNews": "false", "checkForUpdates": False}))
        return self.root / "lab-settings"

    def start(self, timeout: float = 90.0) -> "LabServer":
        import httpx

        self._write_notebook()
        env = {**os.environ, "JUPYTER_CONFIG_DIR": str(self.root / ".jupyter-config"),
               "JUPYTER_RUNTIME_DIR": str(self.root / ".jupyter-runtime"), "OMP_NUM_THREADS": "1",
               "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
               "PYTHONPATH": os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p)}
        cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ServerApp.ip=127.0.0.1",
               f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0", f"--IdentityProvider.token={self.token}",
               f"--ServerApp.root_dir={self.root}", "--LabApp.expose_app_in_browser=True",
               f"--LabApp.user_settings_dir={self._settings()}", f"--LabApp.workspaces_dir={self.root / 'workspaces'}",
               "--LabApp.news_url=", "--ServerApp.terminals_enabled=False"]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            cmd.append("--allow-root")  # containers and CI runners often run as root
        self._log_file = open(self.log, "wb")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(cmd, stdout=self._log_file, stderr=subprocess.STDOUT, env=env, cwd=self.root)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"JupyterLab exited with {self.proc.returncode}: {self.log.read_text()[-2000:]}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{self.url}/api/status", params={"token": self.token}, timeout=2).status_code == 200:
                    return self
            time.sleep(0.3)
        self.stop()
        raise RuntimeError(f"JupyterLab did not answer on {self.url} within {timeout} s: {self.log.read_text()[-2000:]}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if getattr(self, "_log_file", None):
            self._log_file.close()

    def __enter__(self) -> "LabServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def launch_chromium(pw, user_data_dir: Path):
    """Headless Debian Chromium with a fresh profile in ``user_data_dir`` (a persistent
    context is Playwright's only way to choose the profile folder)."""
    exe = CHROMIUM if os.path.exists(CHROMIUM) else shutil.which("chromium")
    return pw.chromium.launch_persistent_context(str(user_data_dir), executable_path=exe, headless=True,
                                                 args=CHROMIUM_ARGS, viewport={"width": 1500, "height": 1000})


def open_editor_notebook(page, lab: LabServer, timeout_s: float = 600.0):
    """Open the notebook, run all cells, wait for the last cell's output and both plans;
    returns the editor element's locator."""
    # JupyterLab may ask to rebuild for a prebuilt extension of another package (dash): no
    dialog = page.locator(".jp-Dialog")
    page.add_locator_handler(dialog, lambda: dialog.get_by_role("button", name="Cancel").click())
    try:
        page.goto(lab.notebook_url())
        page.wait_for_selector(".jp-NotebookPanel .jp-Cell", timeout=60_000)
        # the notebook panel among the main area's widgets (the "current" widget needs focus,
        # which a headless page does not always get)
        panel = ("(() => { const app = window.jupyterapp; if (!app) return null;"
                 " for (const w of app.shell.widgets('main')) if (w.sessionContext && w.context) return w;"
                 " return null; })()")
        page.wait_for_function(f"() => {panel} !== null", timeout=120_000)
        page.locator(".jp-NotebookPanel .jp-Cell").first.click()
        # run every cell once the notebook and its kernel session are ready (cells queue while
        # the kernel starts)
        page.evaluate(f"async () => {{ const w = {panel}; await w.context.ready; await w.sessionContext.ready;"
                      " window.jupyterapp.shell.activateById(w.id);"
                      " await window.jupyterapp.commands.execute('notebook:run-all-cells'); }")
        page.wait_for_selector("text=designed-litchi.csv", timeout=timeout_s * 1000)
        editor = page.locator(".sk-editor").first
        editor.scroll_into_view_if_needed()
        page.wait_for_function(
            "(el) => el.dataset.planStatus && el.dataset.planStatus.split(',').every(s => s.endsWith(':ok'))"
            " && el.dataset.planVersion === el.dataset.stateVersion", arg=editor.element_handle(), timeout=300_000)
    except Exception:
        # what the page showed, for the person reading the failure
        with contextlib.suppress(Exception):
            shots = Path(os.environ.get("STUDYKIT_SCREENSHOTS", "/tmp/studykit-editor-screenshots"))
            shots.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(shots / "failure.png"))
            shutil.copy(lab.log, shots / "failure-jupyterlab.log")
            print(f"screenshot of the failure: {shots / 'failure.png'} (server log beside it)", file=sys.stderr)
        raise
    return editor


def drag_keyframe(page, editor, index: int, dx_px: float, dy_px: float, steps: int = 8) -> None:
    """Drag keyframe ``index``'s marker by (dx, dy) CSS pixels with the mouse."""
    # find, scroll to and measure the marker in one step: the map is redrawn whenever a plan
    # or trace arrives, which replaces the marker's element
    box = editor.evaluate(
        "(el, i) => { const d = el.querySelector(`.sk-kf[data-index='${i}'] .sk-dot`); if (!d) return null;"
        " d.scrollIntoView({block: 'center', inline: 'nearest'}); const r = d.getBoundingClientRect();"
        " return {x: r.x, y: r.y, width: r.width, height: r.height}; }", index)
    if box is None:
        raise RuntimeError(f"keyframe {index}'s marker is not on the page")
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx_px, y + dy_px, steps=steps)
    page.mouse.up()


def wait_replanned(page, editor, before_version: int, timeout_ms: int = 60_000) -> dict:
    """Wait until the shot's version passed ``before_version`` and its ours plan is drawn;
    returns the editor element's data attributes."""
    page.wait_for_function(
        "([el, v]) => Number(el.dataset.stateVersion) > v && el.dataset.planVersion === el.dataset.stateVersion"
        " && (el.dataset.planStatus || '').includes('ours:ok')"
        " && JSON.parse(el.dataset.latencies || '[]').some(l => l.edit_id === el.dataset.lastEditId)",
        arg=[editor.element_handle(), before_version], timeout=timeout_ms)
    return editor.evaluate("(el) => ({...el.dataset})")


# ---------------------------------------------------------------------- measurements
def _stats(xs) -> tuple[float, float]:
    a = np.asarray(xs, float)
    return float(np.median(a)), float(np.percentile(a, 95))


def _python_drags(scene, n_keyframes: int, drags: int, rng) -> dict:
    from studykit.editor import ShotEditor, example_shot

    shot = example_shot(scene, "water_tower", n_keyframes=n_keyframes, arc_deg=40.0 * n_keyframes)
    ed = ShotEditor(shot, scene)
    view = ed._view if ed.widget is not None else None
    t0, c0 = time.perf_counter(), time.process_time()
    ed.wait(300)
    first = time.perf_counter() - t0
    ed._planner.wait_idle(300)  # the re-plan solver's build (priming) is done
    lat, plan_s, cpu, load = [], [], [], [_load()]
    for k in range(drags + 1):
        i = int(rng.integers(n_keyframes))
        kf = ed.keyframes[i]
        d = rng.uniform(5.0, 20.0) * np.array([math.cos(a := rng.uniform(0, 2 * math.pi)), math.sin(a)])
        msg = {"action": "move", "index": i, "north_m": float(kf.position[0] + d[0]),
               "east_m": float(kf.position[2] + d[1]), "edit_id": f"bench{k}"}
        c1 = time.process_time()
        t1 = time.perf_counter()
        view.handle(msg)
        v = ed.version
        deadline = time.perf_counter() + 120
        while not any(r["version"] == v and r["method"] == "ours" for r in ed.timings):
            if time.perf_counter() > deadline:
                raise RuntimeError(f"no ours plan for version {v} within 120 s")
            time.sleep(0.002)
        rec = next(r for r in ed.timings if r["version"] == v and r["method"] == "ours")
        json.dumps(view.widget.plans)  # what the comm sends
        cpu_edit = time.process_time() - c1
        ed.wait(120)
        ed._tracer.wait_idle(60)
        if k == 0:
            continue  # warm-up drag
        lat.append(rec["edit_to_path_s"])
        plan_s.append(rec["plan_s"])
        cpu.append(cpu_edit)
        _ = t1
    load.append(_load())
    ed.close()
    return {"first_plan_s": first, "latency": lat, "plan": plan_s, "cpu": cpu, "load": load,
            "cpu_first_s": time.process_time() - c0}


def _preview(scene, n: int) -> dict:
    from studykit.editor import ShotEditor, example_shot

    ed = ShotEditor(example_shot(scene, "water_tower", n_keyframes=4), scene)
    plans = ed.wait(300)
    ed.preview_image()  # the renderer's first frame loads its tables
    wall, cpu, load = [], [], [_load()]
    traj = plans["ours"]
    for k in range(n):
        if k % 2:
            ed.select(k % 4)
        else:
            ed.scrub(traj.end_time * k / n)
        c0, t0 = time.process_time(), time.perf_counter()
        img = ed.preview_image()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    load.append(_load())
    ed.close()
    return {"wall": wall, "cpu": cpu, "load": load, "shape": img.shape}


def _browser_drags(drags: int, out_dir: Path) -> dict:
    from playwright.sync_api import sync_playwright

    import tempfile

    with tempfile.TemporaryDirectory(prefix="studykit-editor-bench-") as tmp, \
            tempfile.TemporaryDirectory(prefix="studykit-editor-chromium-") as profile, \
            LabServer(Path(tmp), {"OUT_DIR": str(Path(tmp) / "study-output")}) as lab, sync_playwright() as pw:
        ctx = launch_chromium(pw, Path(profile))
        page = ctx.new_page()
        editor = open_editor_notebook(page, lab)
        load = [_load()]
        rng = np.random.default_rng(7)
        lat = []
        for k in range(drags + 1):
            data = editor.evaluate("(el) => ({...el.dataset})")
            n = len(json.loads(data["keyframes"]))
            i = int(rng.integers(n))
            a = rng.uniform(0, 2 * math.pi)
            r = rng.uniform(8, 25)
            drag_keyframe(page, editor, i, r * math.cos(a), r * math.sin(a))
            data = wait_replanned(page, editor, int(data["stateVersion"]))
            got = json.loads(data["latencies"])[-1]
            # wait for the baseline too, as a user pausing between drags would
            page.wait_for_function("(el) => el.dataset.planStatus.split(',').every(s => !s.endsWith(':planning'))",
                                   arg=editor.element_handle(), timeout=60_000)
            if k:
                lat.append(got["ms"] / 1000.0)
        load.append(_load())
        out_dir.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(out_dir / "editor-bench.png"), full_page=False)
        ctx.close()
    return {"latency": lat, "load": load}


def _browser_rows(drags: int) -> list[dict]:
    """The browser measurement as CSV rows (none, with the reason printed, when it cannot run)."""
    if not (os.path.exists(CHROMIUM) or shutil.which("chromium")):
        print("browser measurement skipped: no chromium", file=sys.stderr)
        return []
    try:
        b = _browser_drags(drags, Path("/tmp/studykit-editor-screenshots"))
    except Exception as exc:  # the Python numbers stand; say why the browser ones are missing
        print(f"browser measurement failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return []
    med, p95 = _stats(b["latency"])
    print(f"browser (3 keyframes): drag end -> path drawn median {med:.3f} s, p95 {p95:.3f} s; load {b['load']}")
    return [{"measure": "drag_to_path", "where": "browser", "n_keyframes": 3, "samples": len(b["latency"]),
             "median_s": med, "p95_s": p95, "target_median_s": TARGET_MEDIAN_S, "target_p95_s": TARGET_P95_S,
             "met": med <= TARGET_MEDIAN_S and p95 <= TARGET_P95_S,
             "load1_before": b["load"][0], "load1_after": b["load"][1]}]


def main(argv=None) -> None:
    import pandas as pd

    from benchmarks import write_csv
    from studykit.scene import example

    parser = argparse.ArgumentParser(prog="python -m benchmarks editor", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="5 drags per shot size, 2 and 4 keyframes only")
    parser.add_argument("--no-browser", action="store_true", help="skip the JupyterLab + Chromium measurement")
    parser.add_argument("--browser-only", action="store_true",
                        help="only the browser measurement, replacing its rows in reports/bench/editor.csv")
    args = parser.parse_args(argv)
    if args.browser_only:
        from benchmarks import reports_dir

        old = pd.read_csv(reports_dir() / "editor.csv")
        rows = _browser_rows(5 if args.quick else 15)
        frame = pd.concat([old[old["where"] != "browser"], pd.DataFrame(rows).assign(cpus=os.cpu_count())])
        frame = frame.astype({"n_keyframes": int, "samples": int})
        print(frame.to_string(index=False))
        print(f"wrote {write_csv(frame, 'editor')}")
        return
    drags = 5 if args.quick else 20
    sizes = (2, 4) if args.quick else (2, 3, 4, 5, 6)
    scene = example("riverside")
    rng = np.random.default_rng(16)
    rows = []
    for n in sizes:
        r = _python_drags(scene, n, drags, rng)
        med, p95 = _stats(r["latency"])
        pmed, pp95 = _stats(r["plan"])
        rows.append({"measure": "drag_to_path", "where": "python", "n_keyframes": n, "samples": len(r["latency"]),
                     "median_s": med, "p95_s": p95, "plan_median_s": pmed, "plan_p95_s": pp95,
                     "cpu_median_s": float(np.median(r["cpu"])), "target_median_s": TARGET_MEDIAN_S,
                     "target_p95_s": TARGET_P95_S, "met": med <= TARGET_MEDIAN_S and p95 <= TARGET_P95_S,
                     "load1_before": r["load"][0], "load1_after": r["load"][1]})
        rows.append({"measure": "first_plan_of_size", "where": "python", "n_keyframes": n, "samples": 1,
                     "median_s": r["first_plan_s"], "p95_s": r["first_plan_s"], "cpu_median_s": r["cpu_first_s"],
                     "load1_before": r["load"][0], "load1_after": r["load"][1]})
        print(f"{n} keyframes: drag -> path median {med:.3f} s, p95 {p95:.3f} s (plan {pmed:.3f}/{pp95:.3f} s, "
              f"CPU {np.median(r['cpu']):.3f} s); first plan {r['first_plan_s']:.1f} s; load {r['load']}", flush=True)
    pv = _preview(scene, 10 if args.quick else 30)
    med, p95 = _stats(pv["wall"])
    rows.append({"measure": "preview_320x180", "where": "python", "n_keyframes": 4, "samples": len(pv["wall"]),
                 "median_s": med, "p95_s": p95, "cpu_median_s": float(np.median(pv["cpu"])),
                 "target_median_s": TARGET_PREVIEW_S, "met": med <= TARGET_PREVIEW_S,
                 "load1_before": pv["load"][0], "load1_after": pv["load"][1]})
    print(f"preview {pv['shape']}: median {med:.3f} s, p95 {p95:.3f} s, CPU {np.median(pv['cpu']):.3f} s", flush=True)
    if not args.no_browser:
        rows += _browser_rows(5 if args.quick else 15)
    frame = pd.DataFrame(rows)
    frame["cpus"] = os.cpu_count()
    path = write_csv(frame, "editor")
    print(frame.to_string(index=False))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
