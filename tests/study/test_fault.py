"""Fault tolerance: SIGKILL the survey server in the middle of a load and restart it."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import httpx
import pytest

from benchmarks.survey import LoadResult, ServerProcess, free_port, run_load, verify
from studykit.study.placeholder import placeholder_study

pytestmark = pytest.mark.slow  # real server processes, SIGKILL and restart

N_PARTICIPANTS = 30
N_ITEMS = 4


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fault")
    placeholder_study(folder, per_baseline=N_ITEMS // 2)
    return folder / "study.json"


@pytest.mark.timeout(120)
def test_sigkill_mid_load_loses_no_acknowledged_answer(study, tmp_path):
    db = tmp_path / "responses.sqlite"
    server = ServerProcess(study, db, free_port()).start()
    result = LoadResult()
    errors: list[BaseException] = []

    def load():
        try:
            # think time spreads the load so that the kill lands while participants are mid-way
            run_load(server.url, N_PARTICIPANTS, think_s=0.02, timeout_s=90, result=result)
        except BaseException as exc:
            errors.append(exc)

    thread = threading.Thread(target=load)
    thread.start()
    try:
        while len(result.acked) < N_PARTICIPANTS * N_ITEMS // 3 and thread.is_alive():
            time.sleep(0.002)
        server.kill()
        acked_before_kill = list(result.acked)
        # Every answer acknowledged before the crash is on disk, before any restart.
        assert verify(db, LoadResult(participants=[], acked=acked_before_kill), study)["lost"] == 0
        mid_way = {t for t, *_ in acked_before_kill}
        server.start()
        thread.join(100)
    finally:
        server.stop()
    assert not errors, errors
    assert 0 < len(acked_before_kill) < N_PARTICIPANTS * N_ITEMS
    assert result.transport_retries > 0  # the kill really interrupted participants
    checks = verify(db, result, study)
    assert checks["lost"] == 0 and checks["duplicated"] == 0
    # Everyone, including those interrupted mid-way, finished on the restarted server.
    assert checks["complete_participants"] == len(result.participants) == N_PARTICIPANTS
    assert checks["in_db"] == N_PARTICIPANTS * N_ITEMS
    assert mid_way and set(result.participants) >= mid_way


@pytest.mark.timeout(60)
def test_participant_continues_after_restart_from_the_same_link(study, tmp_path):
    db = tmp_path / "responses.sqlite"
    server = ServerProcess(study, db, free_port()).start()
    try:
        with httpx.Client(base_url=server.url, follow_redirects=True) as client:
            r = client.post("/start", data={"consent": "yes"})
            token = str(r.url).split("/p/")[1].split("/")[0]
            r = client.post(f"/p/{token}/demographics", data={"age": "40", "gender": "male", "experience": "none"})
            first_item = str(r.url).rsplit("/", 1)[1]
            r = client.post(f"/p/{token}/item/{first_item}", data={"answer": "4"})
            assert r.status_code == 200 and "Video pair 2 of" in r.text
        server.kill()
        server.start()
        with httpx.Client(base_url=server.url, follow_redirects=True) as client:
            r = client.get(f"/p/{token}")
            assert r.status_code == 200 and "Video pair 2 of" in r.text
            state = client.get(f"/api/p/{token}").json()
            assert [it["answer"] for it in state["items"] if it["id"] == first_item] == [4]
    finally:
        server.stop()


@pytest.mark.timeout(60)
def test_a_killed_worker_is_reforked_and_a_killed_supervisor_takes_its_worker_along(study, tmp_path):
    import os

    server = ServerProcess(study, tmp_path / "responses.sqlite", free_port()).start()
    try:
        with httpx.Client(base_url=server.url) as client:
            token = client.post("/api/participants", json={"consent": True, "age": 30, "gender": "male",
                                                           "experience": "none"}).json()["token"]
        children = Path(f"/proc/{server.proc.pid}/task/{server.proc.pid}/children").read_text().split()
        names = {int(c): Path(f"/proc/{c}/comm").read_text().strip() for c in children}
        assert sorted(names.values()) == ["survey-standby", "survey-worker"]
        first = server.kill_worker()
        server.wait_healthy(not_pid=first)
        second = server.worker_pid()
        # the standby (app already built) took over; a new standby is forked behind it
        assert second != first and names[second] == "survey-standby"
        with httpx.Client(base_url=server.url) as client:  # same database, same participant
            assert client.get(f"/api/p/{token}").status_code == 200
        server.kill()  # the supervisor: PR_SET_PDEATHSIG takes the worker with it
        deadline = time.monotonic() + 10
        while os.path.exists(f"/proc/{second}") and time.monotonic() < deadline:
            time.sleep(0.01)
        assert not os.path.exists(f"/proc/{second}") or "zombie" in open(f"/proc/{second}/status").read().lower()
        server.start()  # the port is free again: nothing kept it
        assert httpx.get(server.url + "/healthz").status_code == 200
    finally:
        server.stop()
