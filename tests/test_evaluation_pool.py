"""The worker pool of ``ssomotion evaluate --workers``: results, errors, dead workers and
Ctrl-C. The work functions live here, at the top level and light (spawned workers import
this module), so these tests start their processes quickly."""

from __future__ import annotations

import os
import signal
import time

import pytest

from ssomotion.errors import SSOMotionError
from ssomotion.evaluation.parallel import WorkerError, WorkerPool


def _init(tag: str) -> dict:
    return {"tag": tag, "pid": os.getpid()}


def _bad_init(tag: str) -> dict:
    raise SSOMotionError(f"{tag}: no such checkpoint")


def _work(state: dict, item: tuple[str, float]):
    kind, arg = item
    if kind == "sleep":
        time.sleep(arg)
        return state["tag"], state["pid"], arg
    if kind == "fail":
        raise SSOMotionError(f"episode {arg}: cannot be planned")
    if kind == "bug":
        raise ZeroDivisionError("boom")
    if kind == "crash":
        os._exit(3)
    raise AssertionError(kind)


def test_every_item_once_in_any_order_then_the_workers_are_gone():
    items = [("sleep", 0.01 * (k % 3)) for k in range(7)]
    with WorkerPool(2, _init, ("t",), _work) as pool:
        procs = list(pool.processes)
        got = dict(pool.imap_unordered(items))
    assert sorted(got) == list(range(7))
    assert all(tag == "t" and arg == items[k][1] for k, (tag, _, arg) in got.items())
    assert {pid for _, pid, _ in got.values()} <= {p.pid for p in procs}
    assert all(not p.is_alive() for p in procs)


@pytest.mark.parametrize("kind, error, match", [
    ("fail", SSOMotionError, r"^episode 1: cannot be planned$"),  # the user's one-line message, as in a serial run
    ("bug", WorkerError, "ZeroDivisionError: boom"),
    ("crash", SSOMotionError, "died with exit code 3"),
])
def test_a_failing_item_stops_the_run(kind, error, match):
    with pytest.raises(error, match=match):
        with WorkerPool(1, _init, ("t",), _work) as pool:
            procs = list(pool.processes)
            list(pool.imap_unordered([("sleep", 0.0), (kind, 1), ("sleep", 30.0)]))
    assert all(not p.is_alive() for p in procs)


def test_a_failing_setup_stops_the_run():
    with pytest.raises(SSOMotionError, match="^t: no such checkpoint$"):
        with WorkerPool(1, _bad_init, ("t",), _work) as pool:
            list(pool.imap_unordered([("sleep", 0.0)]))


def test_ctrl_c_terminates_the_workers(terminal_sigint):
    """Workers ignore SIGINT (a terminal sends it to the whole group); the main process gets
    KeyboardInterrupt and terminates them at once, long before their items would end."""
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with WorkerPool(2, _init, ("t",), _work) as pool:
            procs = list(pool.processes)
            for _ in pool.imap_unordered([("sleep", 0.0), ("sleep", 60.0), ("sleep", 60.0)]):
                for p in procs:
                    os.kill(p.pid, signal.SIGINT)
                time.sleep(0.5)
                assert all(p.is_alive() for p in procs)  # ignored by the workers
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)  # the KeyboardInterrupt comes first
    assert all(not p.is_alive() for p in procs)
    assert time.perf_counter() - t0 < 50


def test_scene_groups_keep_a_room_together_largest_first():
    """The evaluation's work items are whole rooms: each scene's episodes in one group, in
    item order, the largest group first; an episode without a scene stands alone."""
    from types import SimpleNamespace

    from ssomotion.evaluation.parallel import scene_groups

    ep = lambda scene: SimpleNamespace(scene=scene)  # noqa: E731
    items = [("locomotion", 0, ep("a")), ("locomotion", 1, ep("b")), ("sit", 0, ep("a")), ("sit", 1, ep("b")),
             ("sit", 2, ep("a")), ("prediction", 0, SimpleNamespace()), ("lie", 0, ep("c"))]
    groups = scene_groups(items)
    assert groups == [[0, 2, 4], [1, 3], [5], [6]]
    assert sorted(p for g in groups for p in g) == list(range(len(items)))
