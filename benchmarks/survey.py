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
import asyncio
import csv
import dataclasses
import hashlib
import io
import os
import random
import re
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

__all__ = ["ServerProcess", "LoadResult", "free_port", "expected_answer", "run_load", "verify", "main"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclasses.dataclass
class ServerProcess:
    """``studykit survey serve`` in a subprocess (stdout/stderr to ``log``)."""

    definition: Path
    db: Path
    port: int
    synchronous: str = "FULL"
    log: Path | None = None
    env: dict[str, str] | None = None
    proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def cpu_s(self) -> float:
        """CPU seconds (user + system) of the server so far: the supervisor, its workers
        that have exited (reaped: cutime/cstime) and the running worker."""
        if self.proc is None or self.proc.poll() is not None:
            return float("nan")

        def stat(pid: int) -> list[int]:
            return [int(v) for v in Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[11:15]]

        utime, stime, cutime, cstime = stat(self.proc.pid)
        ticks = utime + stime + cutime + cstime
        children = Path(f"/proc/{self.proc.pid}/task/{self.proc.pid}/children").read_text().split()
        for child in children:
            try:
                ticks += sum(stat(int(child))[:2])
            except FileNotFoundError:  # exited in between; its time is in cutime next time
                continue
        return ticks / os.sysconf("SC_CLK_TCK")

    def start(self, timeout_s: float = 30.0) -> "ServerProcess":
        import httpx

        cmd = [sys.executable, "-m", "studykit.study.cli", "survey", "serve", str(self.definition), "--db", str(self.db),
               "--host", "127.0.0.1", "--port", str(self.port), "--log-level", "warning",
               "--synchronous", self.synchronous]
        log_path = self.log or self.db.with_suffix(".server.log")
        env = {**os.environ, **(self.env or {})}
        with open(log_path, "ab") as log:
            self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                tail = Path(log_path).read_text(errors="replace")[-2000:]
                raise RuntimeError(f"survey server exited with {self.proc.returncode}:\n{tail}")
            try:
                if httpx.get(f"{self.url}/healthz", timeout=1.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.01)
        self.stop()
        raise RuntimeError(f"survey server did not answer /healthz within {timeout_s} s (log: {log_path})")

    def worker_pid(self, timeout_s: float = 10.0) -> int:
        """The pid of the supervisor's worker (the process that serves), once it is up."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            children = Path(f"/proc/{self.proc.pid}/task/{self.proc.pid}/children").read_text().split()
            if children:
                return int(children[0])
            time.sleep(0.005)
        raise RuntimeError("the survey supervisor has no worker")

    def kill_worker(self) -> int:
        """SIGKILL the worker (the serving process crashes; its supervisor re-forks it)."""
        pid = self.worker_pid()
        os.kill(pid, signal.SIGKILL)
        return pid

    def wait_healthy(self, timeout_s: float = 30.0, not_pid: int | None = None) -> None:
        """Until ``/healthz`` answers 200 (from a worker other than ``not_pid``)."""
        import httpx

        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{self.url}/healthz", timeout=1.0).status_code == 200:
                    if not_pid is None or self.worker_pid() != not_pid:
                        return
            except httpx.HTTPError:
                pass
            time.sleep(0.005)
        raise RuntimeError(f"survey server not healthy within {timeout_s} s")

    def kill(self) -> None:
        """SIGKILL: no shutdown handlers, no flushing — the crash case."""
        if self.proc is not None and self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
            self.proc.wait()

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()


@dataclasses.dataclass
class LoadResult:
    participants: list[str] = dataclasses.field(default_factory=list)
    acked: list[tuple[str, str, int, str]] = dataclasses.field(default_factory=list)  # token, item, answer, status
    latencies_s: list[float] = dataclasses.field(default_factory=list)
    transport_retries: int = 0
    server_errors: int = 0
    rejected: list[tuple[str, str, int, str]] = dataclasses.field(default_factory=list)
    wall_s: float = 0.0
    items_total: int = 0
    #: html flow: latency per request kind ("page", "form", "media") and per answered step
    by_kind_s: dict[str, list[float]] = dataclasses.field(default_factory=dict)
    steps_s: list[float] = dataclasses.field(default_factory=list)
    media_bytes: int = 0


def expected_answer(token: str, item: str) -> int:
    """The answer 1..5 a simulated participant gives (deterministic, so it can be checked)."""
    return hashlib.sha256(f"{token}|{item}".encode()).digest()[0] % 5 + 1


class _Connection:
    """One keep-alive HTTP/1.1 connection of one simulated participant (like a browser tab).

    A minimal asyncio client instead of httpx: with hundreds of connections in one event
    loop httpx's pool spent ~7 ms of CPU per request here (measured), so the benchmark
    measured its client, not the server.
    """

    def __init__(self, host: str, port: int):
        self.host, self.port = host, port
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def request(self, method: str, path: str, payload: dict | None = None) -> tuple[int, bytes]:
        """``(status, body)`` of a JSON request; raises ConnectionError when the server is gone."""
        import json

        body = b"" if payload is None else json.dumps(payload).encode()
        status, _headers, data = await self.send(method, path, body, "application/json")
        return status, data

    async def send(self, method: str, path: str, body: bytes = b"",
                   content_type: str | None = None) -> tuple[int, dict[str, str], bytes]:
        """``(status, headers, body)`` of one request on this connection."""
        ctype = f"Content-Type: {content_type}\r\n" if content_type else ""
        head = (f"{method} {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
                f"{ctype}Content-Length: {len(body)}\r\n\r\n").encode()
        try:
            if self.writer is None:
                self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
            self.writer.write(head + body)
            await self.writer.drain()
            status_line = await self.reader.readline()
            if not status_line:
                raise ConnectionError("server closed the connection")
            status = int(status_line.split()[1])
            length, close, headers = 0, False, {}
            while True:
                line = await self.reader.readline()
                if line in (b"\r\n", b"\n", b""):
                    break
                name, _, value = line.decode("latin-1").partition(":")
                name, value = name.strip().lower(), value.strip()
                headers[name] = value
                if name == "content-length":
                    length = int(value)
                elif name == "connection" and value.lower() == "close":
                    close = True
                elif name == "transfer-encoding":
                    raise ValueError(f"unexpected Transfer-Encoding {value} (the app sends lengths)")
            data = await self.reader.readexactly(length) if method != "HEAD" else b""
        except (OSError, asyncio.IncompleteReadError, ValueError, IndexError) as exc:
            self.close()
            raise ConnectionError(str(exc)) from None
        if close:
            self.close()
        return status, headers, data

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.reader = self.writer = None


async def _participant(host: str, port: int, result: LoadResult, deadline: float, questionnaire: str | None,
                       think_s: float) -> None:
    import json

    conn = _Connection(host, port)
    rng = random.Random(id(conn))
    body = {"consent": True, "age": 25, "gender": "prefer not to say", "experience": "none"}
    if questionnaire:
        body["questionnaire"] = questionnaire
    try:
        while True:
            if time.monotonic() > deadline:
                raise TimeoutError("load run passed its deadline while creating a participant")
            try:
                status, data = await conn.request("POST", "/api/participants", body)
            except ConnectionError:
                result.transport_retries += 1
                await asyncio.sleep(0.05)
                continue
            if status == 201:
                break
            result.server_errors += status >= 500
            await asyncio.sleep(0.05)
        info = json.loads(data)
        token = info["token"]
        result.participants.append(token)
        items = [it["id"] for it in info["items"]]
        result.items_total += len(items)
        for item in items:
            answer = expected_answer(token, item)
            while True:
                if time.monotonic() > deadline:
                    raise TimeoutError("load run passed its deadline while answering")
                start = time.perf_counter()
                try:
                    status, data = await conn.request("POST", f"/api/p/{token}/answers/{item}", {"answer": answer})
                except ConnectionError:
                    result.transport_retries += 1
                    await asyncio.sleep(0.05)
                    continue
                elapsed = time.perf_counter() - start
                if status == 200:
                    result.latencies_s.append(elapsed)
                    result.acked.append((token, item, answer, json.loads(data)["status"]))
                    break
                if status >= 500:
                    result.server_errors += 1
                    await asyncio.sleep(0.05)
                    continue
                result.rejected.append((token, item, status, data[:200].decode(errors="replace")))
                break
            if think_s:
                # Uniform in [0, 2 think_s]: participants do not answer in lockstep.
                await asyncio.sleep(think_s * 2.0 * rng.random())
    finally:
        conn.close()


_LINKS = re.compile(r'(?:src|href)="(/(?:media|static)/[^"]+)"')
_ACTION = re.compile(r'<form method="post" action="([^"]+)"')


async def _html_participant(host: str, port: int, result: LoadResult, deadline: float, think: tuple[float, float],
                            arrive_s: float, rng: random.Random) -> None:
    """One participant through the HTML pages (see the module docstring), bounded by
    ``deadline``; every request's latency goes to ``result.by_kind_s``."""
    conn = _Connection(host, port)
    cached: set[str] = set()

    async def fetch(kind: str, method: str, path: str, body: bytes = b"", ctype: str | None = None):
        if time.monotonic() > deadline:
            raise TimeoutError("html load run passed its deadline")
        start = time.perf_counter()
        status, headers, data = await conn.send(method, path, body, ctype)
        result.by_kind_s.setdefault(kind, []).append(time.perf_counter() - start)
        if status >= 500:
            result.server_errors += 1
        return status, headers, data

    async def page_with_media(path: str) -> str:
        status, _h, data = await fetch("page", "GET", path)
        if status != 200:
            raise RuntimeError(f"GET {path}: {status} {data[:200]!r}")
        html = data.decode("utf-8")
        for link in _LINKS.findall(html):
            if link not in cached:  # immutable media and the stylesheet: a browser asks once
                status, _h, data = await fetch("media", "GET", link)
                if status != 200:
                    raise RuntimeError(f"GET {link}: {status}")
                result.media_bytes += len(data)
                cached.add(link)
        return html

    async def think_time():
        await asyncio.sleep(rng.uniform(*think))

    form = "application/x-www-form-urlencoded"
    try:
        await asyncio.sleep(arrive_s)
        await page_with_media("/")
        await think_time()
        status, headers, _ = await fetch("form", "POST", "/start", b"consent=yes", form)
        if status != 303:
            raise RuntimeError(f"POST /start: {status}")
        location = headers["location"]
        token = location.split("/p/")[1].split("/")[0]
        result.participants.append(token)
        await page_with_media(location)
        await think_time()
        body = b"age=30&gender=prefer+not+to+say&experience=none"
        status, headers, _ = await fetch("form", "POST", f"/p/{token}/demographics", body, form)
        location = headers["location"]
        html = await page_with_media(location)
        while "/item/" in location:
            item = location.rsplit("/", 1)[1]
            answer = expected_answer(token, item)
            (action,) = _ACTION.findall(html)
            await think_time()
            step = time.perf_counter()
            status, headers, data = await fetch("form", "POST", action, f"answer={answer}".encode(), form)
            if status != 303:
                result.rejected.append((token, item, status, data[:200].decode(errors="replace")))
                return
            result.acked.append((token, item, answer, "recorded"))
            result.items_total += 1
            location = headers["location"]
            html = await page_with_media(location)
            result.steps_s.append(time.perf_counter() - step)
    finally:
        conn.close()


async def _run(url: str, n: int, timeout_s: float, questionnaire: str | None, think_s: float, result: LoadResult,
               html_think: tuple[float, float] | None = None, arrival_s: float = 0.0):
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    deadline = time.monotonic() + timeout_s
    start = time.perf_counter()
    if html_think is None:
        jobs = [_participant(parts.hostname, parts.port, result, deadline, questionnaire, think_s) for _ in range(n)]
    else:
        rng = random.Random(20210508)  # the same think times every run
        jobs = [_html_participant(parts.hostname, parts.port, result, deadline, html_think,
                                  rng.uniform(0.0, arrival_s), random.Random(rng.getrandbits(64))) for _ in range(n)]
    await asyncio.gather(*jobs)
    result.wall_s = time.perf_counter() - start
    return result


def run_load(url: str, n_participants: int = 200, *, timeout_s: float = 300.0, questionnaire: str | None = None,
             think_s: float = 0.0, result: LoadResult | None = None, html_think_s: tuple[float, float] | None = None,
             arrival_s: float = 0.0) -> LoadResult:
    """Run ``n_participants`` concurrent participants against ``url`` (``http://host:port``),
    each on its own keep-alive connection; they retry through connection failures (a
    restarting server) until ``timeout_s``. ``result`` can be passed in to watch progress
    from another thread. With ``html_think_s=(min, max)`` they take the HTML pages instead
    of the JSON API, pausing uniformly in that range before every form, arriving spread
    over ``arrival_s``."""
    result = result if result is not None else LoadResult()
    return asyncio.run(_run(url, n_participants, timeout_s, questionnaire, think_s, result, html_think_s, arrival_s))


def verify(db_path: str | os.PathLike[str], result: LoadResult, definition: str | os.PathLike[str]) -> dict[str, int]:
    """Compare what the server acknowledged with the database and its export.

    Participants address items by their opaque URL ids; the export names the definition's
    item ids, mapped back with the study seed of ``definition``.
    """
    import json

    from studykit.study.export import responses_csv
    from studykit.study.placement import item_url_id

    study_seed = int(json.loads(Path(definition).read_text(encoding="utf-8"))["study_seed"])
    text, _ = responses_csv(db_path)
    rows = list(csv.DictReader(io.StringIO(text)))
    stored: dict[tuple[str, str], list[int]] = {}
    for row in rows:
        stored.setdefault((row["participant"], item_url_id(study_seed, row["item"])), []).append(int(row["answer"]))
    lost = sum(1 for token, item, answer, _ in result.acked if stored.get((token, item)) != [answer])
    duplicated = sum(1 for values in stored.values() if len(values) > 1)
    complete = sum(
        1 for token in result.participants
        if sum(1 for (p, _item) in stored if p == token) == result.items_total // max(len(result.participants), 1)
    )
    return {"acked": len(result.acked), "in_db": len(rows), "lost": lost, "duplicated": duplicated,
            "complete_participants": complete, "rejected": len(result.rejected)}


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
