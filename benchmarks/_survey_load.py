"""The load harness of ``benchmarks/survey.py`` and ``tests/study/test_fault.py``: the
survey server in a subprocess (:class:`ServerProcess`, supervisor and worker), simulated
participants on their own keep-alive connections through the JSON API or the HTML pages
(:func:`run_load`), and the check of what was acknowledged against the export
(:func:`verify`)."""

from __future__ import annotations

import asyncio
import csv
import dataclasses
import hashlib
import io
import os
import random
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["ServerProcess", "LoadResult", "free_port", "expected_answer", "run_load", "verify"]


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
            for child in Path(f"/proc/{self.proc.pid}/task/{self.proc.pid}/children").read_text().split():
                try:  # the supervisor also keeps a standby ("survey-standby")
                    if Path(f"/proc/{child}/comm").read_text().strip() == "survey-worker":
                        return int(child)
                except FileNotFoundError:
                    continue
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
