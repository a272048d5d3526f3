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
60× faster than a person watching two clips) and ``sigkill`` (burst; the server is killed
with SIGKILL after a third of the answers and restarted; participants retry until it is
back and continue where they were).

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
            time.sleep(0.05)
        self.stop()
        raise RuntimeError(f"survey server did not answer /healthz within {timeout_s} s (log: {log_path})")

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
        """``(status, body)``; raises ConnectionError when the server is gone."""
        import json

        body = b"" if payload is None else json.dumps(payload).encode()
        head = (f"{method} {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
                f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n").encode()
        try:
            if self.writer is None:
                self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
            self.writer.write(head + body)
            await self.writer.drain()
            status_line = await self.reader.readline()
            if not status_line:
                raise ConnectionError("server closed the connection")
            status = int(status_line.split()[1])
            length, close = 0, False
            while True:
                line = await self.reader.readline()
                if line in (b"\r\n", b"\n", b""):
                    break
                name, _, value = line.decode("latin-1").partition(":")
                name = name.strip().lower()
                if name == "content-length":
                    length = int(value)
                elif name == "connection" and value.strip().lower() == "close":
                    close = True
            data = await self.reader.readexactly(length)
        except (OSError, asyncio.IncompleteReadError, ValueError, IndexError) as exc:
            self.close()
            raise ConnectionError(str(exc)) from None
        if close:
            self.close()
        return status, data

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


async def _run(url: str, n: int, timeout_s: float, questionnaire: str | None, think_s: float, result: LoadResult):
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    deadline = time.monotonic() + timeout_s
    start = time.perf_counter()
    await asyncio.gather(*(_participant(parts.hostname, parts.port, result, deadline, questionnaire, think_s)
                           for _ in range(n)))
    result.wall_s = time.perf_counter() - start
    return result


def run_load(url: str, n_participants: int = 200, *, timeout_s: float = 300.0, questionnaire: str | None = None,
             think_s: float = 0.0, result: LoadResult | None = None) -> LoadResult:
    """Run ``n_participants`` concurrent participants against ``url`` (``http://host:port``),
    each on its own keep-alive connection; they retry through connection failures (a
    restarting server) until ``timeout_s``. ``result`` can be passed in to watch progress
    from another thread."""
    result = result if result is not None else LoadResult()
    return asyncio.run(_run(url, n_participants, timeout_s, questionnaire, think_s, result))


def verify(db_path: str | os.PathLike[str], result: LoadResult) -> dict[str, int]:
    """Compare what the server acknowledged with the database and its export."""
    from studykit.study.export import responses_csv

    text, _ = responses_csv(db_path)
    rows = list(csv.DictReader(io.StringIO(text)))
    stored: dict[tuple[str, str], list[int]] = {}
    for row in rows:
        stored.setdefault((row["participant"], row["item"]), []).append(int(row["answer"]))
    lost = sum(1 for token, item, answer, _ in result.acked if stored.get((token, item)) != [answer])
    duplicated = sum(1 for values in stored.values() if len(values) > 1)
    complete = sum(
        1 for token in result.participants
        if sum(1 for (p, _item) in stored if p == token) == result.items_total // max(len(result.participants), 1)
    )
    return {"acked": len(result.acked), "in_db": len(rows), "lost": lost, "duplicated": duplicated,
            "complete_participants": complete, "rejected": len(result.rejected)}


def _scenario(name: str, definition: Path, folder: Path, n: int, synchronous: str, kill_at: float | None,
              think_s: float) -> dict:
    db = folder / f"{name}.sqlite"
    # Other work on the machine shows up in the latencies; record how busy it was.
    load_before = os.getloadavg()[0]
    server = ServerProcess(definition, db, free_port(), synchronous=synchronous).start()
    result = LoadResult()
    downtime = 0.0
    try:
        if kill_at is None:
            run_load(server.url, n, think_s=think_s, result=result)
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
            server.kill()
            killed = time.perf_counter()
            server.start()
            downtime = time.perf_counter() - killed
            thread.join()
            if errors:
                raise errors[0]
    finally:
        server.stop()
    checks = verify(db, result)
    lat = np.array(result.latencies_s) * 1000.0
    return {
        "scenario": name,
        "participants": n,
        "items_each": result.items_total // max(len(result.participants), 1),
        "synchronous": synchronous,
        **checks,
        "p50_ms": float(np.percentile(lat, 50)),
        "p95_ms": float(np.percentile(lat, 95)),
        "p99_ms": float(np.percentile(lat, 99)),
        "max_ms": float(lat.max()),
        "answers_per_s": len(result.acked) / result.wall_s,
        "wall_s": result.wall_s,
        "restart_s": downtime,
        "transport_retries": result.transport_retries,
        "server_5xx": result.server_errors,
        "loadavg_1min_before": load_before,
        "cpus": os.cpu_count(),
    }


#: name: (synchronous, kill after this share of the answers, with think time)
_SCENARIOS = {
    "burst": ("FULL", None, False),
    "burst-normal": ("NORMAL", None, False),
    "paced": ("FULL", None, True),
    "sigkill": ("FULL", 1 / 3, False),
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
    parser.add_argument("--scenarios", nargs="+", default=list(_SCENARIOS), choices=list(_SCENARIOS))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="studykit-bench-survey-") as tmp:
        folder = Path(tmp)
        placeholder_study(folder, per_baseline=args.items_per_baseline)
        rows = []
        for name in args.scenarios:
            synchronous, kill_at, paced = _SCENARIOS[name]
            print(f"survey load: {name} ({args.participants} participants) ...", flush=True)
            think_s = args.think_ms / 1000.0 if paced else 0.0
            row = _scenario(name, folder / "study.json", folder, args.participants, synchronous, kill_at, think_s)
            rows.append({**row, "think_ms_mean": think_s * 1000.0})
    table = pd.DataFrame(rows)
    with pd.option_context("display.width", 200, "display.max_columns", 30, "display.float_format", "{:.1f}".format):
        print(table.to_string(index=False))
    path = write_csv(table, "survey")
    print(f"wrote {path}")
    failed = table[(table["lost"] > 0) | (table["duplicated"] > 0)]
    if not failed.empty:
        print(f"LOST OR DUPLICATED ANSWERS in {list(failed['scenario'])}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
