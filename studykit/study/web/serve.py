"""Run the survey server (``studykit survey serve``): a supervisor that re-forks its worker.

A crashed server must be back within a second, on a busy machine too. Starting Python,
importing FastAPI, uvicorn, pydantic and Jinja2 and validating the definition costs most of
a second of CPU before the first request; so the supervisor does all of that once, binds the
listening socket, and forks two processes: the worker that serves, and a standby that has
opened the database and built the app and then waits on a pipe. When the worker dies
(SIGKILL, the OOM killer, a crash), the supervisor tells the standby to serve (it only starts
its event loop and accepts on the same socket; connections that arrive meanwhile wait in the
socket's backlog instead of being refused) and forks a new standby. A process that dies
within a second of its start is replaced after a growing pause (up to 5 s), so a broken
database or disk does not spin the CPU. ``ps`` names them ``survey-worker`` and
``survey-standby``.

SIGTERM or SIGINT to the supervisor stops the worker gracefully (queued answers are
committed) and exits. The worker dies with its supervisor (``PR_SET_PDEATHSIG``), so
killing the supervisor never leaves a worker holding the port; that case is a cold start
by whatever runs the supervisor (systemd, docker), measured separately by
``benchmarks/survey.py``. ``supervise=False`` serves in the one process.
"""

from __future__ import annotations

import ctypes
import gc
import logging
import os
import signal
import socket
import sys
import time
from pathlib import Path

__all__ = ["WORKER_NAME", "STANDBY_NAME", "serve"]

log = logging.getLogger("studykit.survey")
_PR_SET_PDEATHSIG = 1
_PR_SET_NAME = 15
#: Process names of the serving worker and the standby (``ps``, ``/proc/<pid>/comm``).
WORKER_NAME = "survey-worker"
STANDBY_NAME = "survey-standby"


def _die_with_parent(parent: int) -> None:
    """Linux: SIGKILL this process when the supervisor dies."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the worker outlives a killed supervisor
        return
    if os.getppid() != parent:  # the supervisor died before prctl took effect
        os._exit(1)


def _bind(host: str, port: int, backlog: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(backlog)
    sock.set_inheritable(True)
    return sock


def serve(definition_path: str | os.PathLike[str], db: str | os.PathLike[str], *, host: str = "127.0.0.1",
          port: int = 8000, root_path: str = "", proxy_headers: bool = False, forwarded_allow_ips: str = "127.0.0.1",
          synchronous: str = "FULL", log_level: str = "info", access_log: bool = False, supervise: bool = True,
          backlog: int = 2048, **app_kwargs) -> int:
    """Serve the study of ``definition_path`` with answers in ``db`` until stopped; returns
    the exit status. ``app_kwargs`` go to :func:`studykit.study.web.create_app`."""
    import uvicorn

    from ..definition import load_definition
    from .app import create_app, templates_env

    definition = load_definition(definition_path)
    db = Path(db)
    templates = templates_env(app_kwargs.get("assets"), compile_all=True)
    _preload_uvicorn()

    def prepare(sock: socket.socket | None):
        """The worker's uvicorn server, ready to run (database open, app built)."""
        app = create_app(definition, db, synchronous=synchronous, templates=templates, **app_kwargs)
        config = uvicorn.Config(app, host=host, port=port, root_path=root_path, proxy_headers=proxy_headers,
                                forwarded_allow_ips=forwarded_allow_ips, log_level=log_level, access_log=access_log,
                                timeout_keep_alive=30, backlog=backlog,
                                # no WebSocket routes: do not import a WebSocket library
                                ws="none")
        config.load()
        return uvicorn.Server(config)

    if not supervise:
        _freeze()
        prepare(None).run()
        return 0

    sock = _bind(host, port, backlog)
    # Everything loaded so far lives as long as the server: keep it out of the cyclic GC's
    # generations (shorter collections under load; pages stay shared with the workers).
    _freeze()
    return _supervise(prepare, sock)


def _set_name(name: str) -> None:
    """The process name ``ps`` and ``/proc/<pid>/comm`` show (Linux; at most 15 bytes)."""
    try:
        ctypes.CDLL(None).prctl(_PR_SET_NAME, ctypes.c_char_p(name.encode()[:15]), 0, 0, 0)
    except (OSError, AttributeError):
        return


def _supervise(prepare, sock: socket.socket) -> int:
    """Keep one worker serving on ``sock`` and one standby ready; see the module docstring."""
    supervisor = os.getpid()
    stopping: list[int] = []
    children: dict[int, str] = {}  # pid -> "worker" | "standby"

    def spawn(standby: bool) -> tuple[int, int | None]:
        """Fork a worker (serving at once) or a standby (serving once told); (pid, pipe)."""
        go_r, go_w = os.pipe() if standby else (None, None)
        pid = os.fork()
        if pid == 0:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            _die_with_parent(supervisor)
            _set_name(WORKER_NAME if not standby else STANDBY_NAME)
            try:
                server = prepare(sock)
                if standby:
                    os.close(go_w)
                    if os.read(go_r, 1) != b"g":  # end of file: the supervisor stops
                        os._exit(0)
                    _set_name(WORKER_NAME)
                server.run(sockets=[sock])
            except BaseException:  # noqa: BLE001 - reported, then the supervisor decides
                log.exception("survey worker failed")
                os._exit(1)
            os._exit(0)
        children[pid] = "standby" if standby else "worker"
        if standby:
            os.close(go_r)
        return pid, go_w

    def forward(signum, _frame):
        stopping.append(signum)
        for pid in list(children):
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass

    signal.signal(signal.SIGTERM, forward)
    signal.signal(signal.SIGINT, forward)
    worker, _ = spawn(standby=False)
    standby, go = spawn(standby=True)
    started, pause_s = time.monotonic(), 0.0
    while children:
        pid, status = os.wait()
        role = children.pop(pid, None)
        if stopping or role is None:
            continue
        how = f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status) else f"status {os.WEXITSTATUS(status)}"
        lived_s = time.monotonic() - started
        # A worker that dies right after it started points at the disk or the database, not
        # a one-off crash: pause more and more (up to 5 s) instead of spinning.
        pause_s = min(5.0, max(0.25, 2 * pause_s)) if lived_s < 1.0 else 0.0
        print(f"survey {role} exited ({how}) after {lived_s:.1f} s; replacing it"
              + (f" in {pause_s:.2f} s" if pause_s else ""), file=sys.stderr, flush=True)
        if role == "worker":
            promoted = False
            if standby in children:  # promote the standby: it has the app built already
                try:
                    os.write(go, b"g")
                    promoted = True
                except BrokenPipeError:  # it died a moment ago; reaped next round
                    pass
                os.close(go)
                go = None
            if promoted:
                children[standby] = "worker"
                worker, standby = standby, 0
            else:
                time.sleep(pause_s)
                worker, _ = spawn(standby=False)
            started = time.monotonic()
        elif go is not None:
            os.close(go)
            go = None
        if not stopping and standby not in children:
            time.sleep(pause_s)
            if not stopping:
                standby, go = spawn(standby=True)
    sock.close()
    return 0


def _preload_uvicorn() -> None:
    """Import what uvicorn would import when a worker starts (its protocol, loop and
    lifespan modules), so that a re-forked worker finds them loaded."""
    import importlib

    for name in ("uvloop", "httptools", "uvicorn.loops.uvloop", "uvicorn.loops.auto", "uvicorn.server",
                 "uvicorn.protocols.http.httptools_impl", "uvicorn.protocols.http.h11_impl", "uvicorn.lifespan.on",
                 "uvicorn.middleware.proxy_headers"):
        try:
            importlib.import_module(name)
        except ImportError:  # an optional speed-up that is not installed: uvicorn falls back
            continue


def _freeze() -> None:
    gc.collect()
    gc.freeze()
