"""Load benchmark of the survey web app: many simulated participants on loopback.

``python -m benchmarks survey [--participants 200] [--items-per-baseline 5]``

A placeholder study (10 items per questionnaire by default) is served by
``studykit survey serve`` in its own process (uvicorn, one worker, SQLite in WAL mode) and
``--participants`` simulated participants start at the same time, each creating their
session through the JSON API and answering every item as fast as the server lets them
(see the scenarios below; real participants spend ~30 s per item). Reported per
scenario:

- ``lost``: answers the server acknowledged (HTTP 200) that are not in the database with
  the value sent; ``duplicated``: (participant, item) pairs with more than one row in the
  export; target 0 for both;
- answer latency p50/p95/p99/max (client side, ms; target p95 ≤ 100 ms on 2 cores — the
  client shares the machine with the server, so this is pessimistic);
- throughput and wall time.

Scenarios: ``burst`` (all participants answer as fast as they can; synchronous=FULL, the
default of ``survey serve``), ``burst-normal`` (the same with synchronous=NORMAL), ``paced``
(a think time uniform in [0, 2 × ``--think-ms``] between answers, 500 ms on average — still
60× faster than a person watching two clips), ``sigkill`` (burst; the server is killed
with SIGKILL after a third of the answers and restarted; participants retry until it is
back and continue where they were; the worker process is killed, its supervisor
re-forks it), ``html`` (the participant's real path through the HTML
pages, like a browser without JavaScript: consent page and stylesheet, sign-up form,
demographics form, then per item the page, every clip and still it links (each fetched
once per participant, as a browser caches immutable media), the answer form and its 303;
a think time uniform in ``--html-think-s`` (default 5–20 s) before every form; the
participants arrive spread over ``--html-arrival-s``; latencies are per request, with
media, and per step: answer POST + next page + its media on one connection) and
``restart`` (on the database of the previous scenarios: SIGKILL the idle server's worker,
which its supervisor re-forks, and separately the whole server, started again from
scratch; the time until ``/healthz`` answers again, ``--restarts`` times each).

Every row records the server's CPU seconds (``/proc/<pid>/stat``) and the client's, and
the 1-minute load average before and after: the client and any other work on the machine
compete with the server for the same cores.

The harness (:class:`ServerProcess`, :func:`run_load`, :func:`verify`) is also used by the
fault test of ``tests/study``.
"""


from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from ._survey_load import (
    LoadResult,
    ServerProcess,
    expected_answer,
    free_port,
    run_load,
    verify,
)

__all__ = ["ServerProcess", "LoadResult", "free_port", "expected_answer", "run_load", "verify", "main"]


def _percentiles(values_s: list[float], prefix: str) -> dict[str, float]:
    lat = np.array(values_s, dtype=float) * 1000.0
    if lat.size == 0:
        return {f"{prefix}p50_ms": float("nan"), f"{prefix}p95_ms": float("nan"), f"{prefix}p99_ms": float("nan"),
                f"{prefix}max_ms": float("nan")}
    return {f"{prefix}p50_ms": float(np.percentile(lat, 50)), f"{prefix}p95_ms": float(np.percentile(lat, 95)),
            f"{prefix}p99_ms": float(np.percentile(lat, 99)), f"{prefix}max_ms": float(lat.max())}


def _client_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _scenario(name: str, definition: Path, folder: Path, n: int, synchronous: str, kill_at: float | None,
              think_s: float, html_think_s: tuple[float, float] | None = None, arrival_s: float = 0.0) -> dict:
    db = folder / f"{name}.sqlite"
    # Other work on the machine shows up in the latencies; record how busy it was.
    load_before = os.getloadavg()[0]
    server = ServerProcess(definition, db, free_port(), synchronous=synchronous).start()
    result = LoadResult()
    downtime = 0.0
    cpu_server = 0.0
    cpu_client = _client_cpu_s()
    timeout_s = 300.0 if html_think_s is None else arrival_s + 40 * html_think_s[1] + 120.0
    try:
        cpu_start = server.cpu_s()
        if kill_at is None:
            run_load(server.url, n, think_s=think_s, result=result, html_think_s=html_think_s, arrival_s=arrival_s,
                     timeout_s=timeout_s)
            cpu_server = server.cpu_s() - cpu_start
        else:
            n_items = len(__import__("json").loads(definition.read_text())["questionnaires"][0]["items"])
            errors: list[BaseException] = []

            def load():
                try:
                    run_load(server.url, n, think_s=think_s, result=result)
                except BaseException as exc:  # reported below, after the server is stopped
                    errors.append(exc)

            thread = threading.Thread(target=load)
            thread.start()
            while len(result.acked) < kill_at * n * n_items and thread.is_alive():
                time.sleep(0.005)
            # The serving process crashes; the supervisor re-forks it (a cold restart of the
            # whole server is the 'restart' scenario and tests/study/test_fault.py).
            pid = server.kill_worker()
            killed = time.perf_counter()
            server.wait_healthy(not_pid=pid)
            downtime = time.perf_counter() - killed
            thread.join()
            cpu_server = server.cpu_s() - cpu_start
            if errors:
                raise errors[0]
    finally:
        server.stop()
    cpu_client = _client_cpu_s() - cpu_client
    checks = verify(db, result, definition)
    steps = len(result.acked)
    row = {
        "scenario": name,
        "participants": n,
        "items_each": result.items_total // max(len(result.participants), 1),
        "synchronous": synchronous,
        **checks,
    }
    if html_think_s is None:
        row.update(_percentiles(result.latencies_s, ""))
    else:
        every = [v for values in result.by_kind_s.values() for v in values]
        row.update(_percentiles(every, ""))  # every HTML-flow request, media included
        row.update(_percentiles(result.by_kind_s.get("page", []), "page_"))
        row.update(_percentiles(result.by_kind_s.get("media", []), "media_"))
        row.update(_percentiles(result.by_kind_s.get("form", []), "form_"))
        row.update(_percentiles(result.steps_s, "step_"))
        row["requests"] = len(every)
        row["media_mb"] = result.media_bytes / 1e6
    row.update({
        "answers_per_s": steps / result.wall_s,
        "wall_s": result.wall_s,
        "restart_s": downtime,
        "transport_retries": result.transport_retries,
        "server_5xx": result.server_errors,
        "server_cpu_s": cpu_server,
        "server_cpu_ms_per_answer": 1000.0 * cpu_server / max(steps, 1),
        "client_cpu_s": cpu_client,
        "loadavg_1min_before": load_before,
        "loadavg_1min_after": os.getloadavg()[0],
        "cpus": os.cpu_count(),
        "think_s": (f"{html_think_s[0]:g}-{html_think_s[1]:g}" if html_think_s else f"0-{2 * think_s:g}"),
    })
    return row


def _worker_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _restarts(definition: Path, db: Path, times: int) -> list[dict]:
    """SIGKILL the idle server's worker (the supervisor re-forks it), and the whole server
    (started again from scratch, as systemd would), ``times`` times each; the time until
    ``/healthz`` answers again and the CPU the new process used until then."""
    rows = []
    for kind in ("restart-worker", "restart-cold"):
        load_before = os.getloadavg()[0]
        server = ServerProcess(definition, db, free_port()).start()
        walls, cpus = [], []
        try:
            for _ in range(times):
                if kind == "restart-worker":
                    pid = server.kill_worker()
                    killed = time.perf_counter()
                    server.wait_healthy(not_pid=pid)
                    walls.append(time.perf_counter() - killed)
                    cpus.append(_worker_cpu_s(server.worker_pid()))
                else:
                    server.kill()
                    killed = time.perf_counter()
                    server.start()
                    walls.append(time.perf_counter() - killed)
                    cpus.append(server.cpu_s())
        finally:
            server.stop()
        rows.append({"scenario": kind, "participants": 0, "restarts": times, "restart_s": float(np.median(walls)),
                     "restart_min_s": float(min(walls)), "restart_max_s": float(max(walls)),
                     "server_cpu_s": float(np.median(cpus)), "server_5xx": 0, "lost": 0, "duplicated": 0,
                     "loadavg_1min_before": load_before, "loadavg_1min_after": os.getloadavg()[0],
                     "cpus": os.cpu_count()})
    return rows


#: name: (synchronous, kill after this share of the answers, with think time, html flow)
_SCENARIOS = {
    "burst": ("FULL", None, False, False),
    "burst-normal": ("NORMAL", None, False, False),
    "paced": ("FULL", None, True, False),
    "sigkill": ("FULL", 1 / 3, False, False),
    "html": ("FULL", None, False, True),
    "restart": ("FULL", None, False, False),
}


def main(argv: list[str] | None = None) -> int:
    import pandas as pd

    from benchmarks import write_csv
    from studykit.study.placeholder import placeholder_study

    parser = argparse.ArgumentParser(prog="python -m benchmarks survey", description=__doc__.split("\n")[0])
    parser.add_argument("--participants", type=int, default=200)
    parser.add_argument("--items-per-baseline", type=int, default=5, help="items per baseline (2 baselines)")
    parser.add_argument("--think-ms", type=float, default=500.0,
                        help="mean pause between a participant's answers in the 'paced' scenario")
    parser.add_argument("--html-think-s", type=float, nargs=2, default=(5.0, 20.0), metavar=("MIN", "MAX"),
                        help="pause before every form of the 'html' scenario, uniform in [MIN, MAX] s")
    parser.add_argument("--html-arrival-s", type=float, default=20.0,
                        help="the html participants arrive uniformly spread over this many seconds")
    parser.add_argument("--restarts", type=int, default=5, help="SIGKILL + restart repetitions of 'restart'")
    parser.add_argument("--scenarios", nargs="+", default=list(_SCENARIOS), choices=list(_SCENARIOS))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="studykit-bench-survey-") as tmp:
        folder = Path(tmp)
        placeholder_study(folder, per_baseline=args.items_per_baseline)
        rows = []
        for name in args.scenarios:
            synchronous, kill_at, paced, html = _SCENARIOS[name]
            print(f"survey load: {name} ({args.participants} participants) ...", flush=True)
            if name == "restart":
                previous = sorted(folder.glob("*.sqlite"), key=lambda p: p.stat().st_size)
                db = previous[-1] if previous else folder / "restart.sqlite"
                rows.extend(_restarts(folder / "study.json", db, args.restarts))
                continue
            think_s = args.think_ms / 1000.0 if paced else 0.0
            rows.append(_scenario(name, folder / "study.json", folder, args.participants, synchronous, kill_at,
                                  think_s, html_think_s=tuple(args.html_think_s) if html else None,
                                  arrival_s=args.html_arrival_s))
    table = pd.DataFrame(rows)
    with pd.option_context("display.width", 250, "display.max_columns", 60, "display.float_format", "{:.1f}".format):
        print(table.T.to_string())
    path = write_csv(table, "survey")
    print(f"wrote {path}")
    failed = table[(table["lost"] > 0) | (table["duplicated"] > 0) | (table["server_5xx"] > 0)]
    if not failed.empty:
        print(f"LOST OR DUPLICATED ANSWERS, OR 5xx, in {list(failed['scenario'])}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
