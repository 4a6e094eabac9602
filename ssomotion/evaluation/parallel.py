"""Benchmark episodes in worker processes (``ssomotion evaluate --workers N``).

:class:`WorkerPool` is a small process pool made for this job:

* it starts its processes with the ``spawn`` method (no forked copy of a process that holds
  torch threads, a tqdm lock or an open model), so it behaves the same on every platform and
  under ``forkserver``-only setups; everything it sends is pickled (top-level functions,
  frozen configs, episodes);
* each process runs ``initializer(*initargs)`` once (here: pin torch to one thread, load the
  checkpoint, set up an :class:`~ssomotion.evaluation.runner.Evaluation`), then applies the
  work function to the items it takes from a shared queue (idle workers take the next
  item, so a slow one does not hold up the others); the evaluation's items are one scene's
  episodes each (:func:`scene_groups`), so every room is prepared once per run;
* the workers ignore SIGINT (Ctrl-C reaches the whole process group): the main process
  alone handles it, terminates every worker and re-raises, so an interrupted run stops at
  once and, as the outputs are only written at the end (atomically), leaves nothing behind;
* a worker that dies (killed, out of memory) or whose work raises stops the run with that
  error (an :class:`~ssomotion.errors.SSOMotionError` keeps its one-line message); workers
  whose main process was killed outright stop after their current item.

As with any ``spawn`` pool, a script that calls :func:`~ssomotion.evaluation.runner.evaluate`
with ``workers > 1`` needs the ``if __name__ == "__main__":`` guard (the ``ssomotion``
command has it).

Each episode's record depends only on the run's settings and the episode's place in its set
(:func:`~ssomotion.evaluation.systems.sample_seed`), never on which worker ran it or when:
:func:`run_parallel` returns the same records as a serial run, in the items' order.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import signal
import threading
import traceback
from typing import Any, Callable, Iterator, Sequence

from ssomotion.errors import SSOMotionError

#: Start method of the worker processes.
START_METHOD = "spawn"
#: Seconds between checks that the workers are alive while waiting for a result.
POLL_SECONDS = 0.2
_NOTHING = object()
#: In a worker: reports progress on its current item to the main process (:func:`report`).
_report: Callable[[int], None] | None = None


def report(n: int = 1) -> None:
    """From a work function in a worker: ``n`` more units of the current item are done (the
    main process hands them to :meth:`WorkerPool.imap_unordered`'s ``on_progress``); does
    nothing outside a worker."""
    if _report is not None:
        _report(n)


class WorkerError(RuntimeError):
    """A worker's work raised an unexpected exception (its traceback is in the message)."""


def _describe(exc: BaseException) -> tuple[str, str, str]:
    return type(exc).__name__, str(exc), traceback.format_exc()


def _worker_main(initializer: Callable[..., Any], initargs: tuple, work: Callable[[Any, Any], Any],
                 tasks: Any, results: Any) -> None:
    """A worker process: set up once, then ``work(state, item)`` for each queued item."""
    global _report
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's to handle
    try:
        state = initializer(*initargs)
    except BaseException as e:  # noqa: BLE001 - reported to the main process
        results.put(("init_error", None, isinstance(e, SSOMotionError), _describe(e)))
        return
    parent = mp.parent_process()
    while True:
        try:
            job = tasks.get(timeout=1.0)
        except queue.Empty:
            job = _NOTHING
        if parent is not None and not parent.is_alive():
            return  # the main process was killed outright: do not linger
        if job is _NOTHING:
            continue
        if job is None:
            return
        key, item = job
        _report = lambda n, key=key: results.put(("progress", key, n, None))  # noqa: E731
        try:
            out = work(state, item)
        except BaseException as e:  # noqa: BLE001 - reported to the main process
            results.put(("error", key, isinstance(e, SSOMotionError), _describe(e)))
            continue
        results.put(("ok", key, out, None))


class WorkerPool:
    """``workers`` processes that each run ``initializer(*initargs)`` once and then
    ``work(state, item)`` per item (see the module docstring). Use as a context manager;
    leaving it (normally, on an error or on Ctrl-C) terminates every worker."""

    def __init__(self, workers: int, initializer: Callable[..., Any], initargs: tuple, work: Callable[[Any, Any], Any],
                 start_method: str = START_METHOD):
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers
        self._ctx = mp.get_context(start_method)
        self._args = (initializer, initargs, work)
        self._tasks = self._results = None
        self.processes: list[Any] = []

    def start(self) -> None:
        """Start the workers. Call :meth:`close` afterwards whatever happens (also when this
        raises, e.g. on Ctrl-C halfway): ``try: pool.start(); ... finally: pool.close()``,
        or use the pool as a context manager."""
        self._tasks, self._results = self._ctx.Queue(), self._ctx.Queue()
        main = threading.current_thread() is threading.main_thread()
        # started with SIGINT ignored, a spawned interpreter keeps ignoring it (no KeyboardInterrupt
        # tracebacks from workers that are still importing when Ctrl-C comes)
        old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            for _ in range(self.workers):
                p = self._ctx.Process(target=_worker_main, args=(*self._args, self._tasks, self._results), daemon=True)
                self.processes.append(p)
                p.start()
        finally:
            if main:
                signal.signal(signal.SIGINT, old)

    def __enter__(self) -> "WorkerPool":
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Terminate and reap every worker (those already done exit on their own)."""
        for q in (self._tasks, self._results):
            if q is not None:
                q.cancel_join_thread()  # never block exit on items no worker will read
        started = [p for p in self.processes if p.pid is not None]
        for p in started:
            if p.is_alive():
                p.terminate()
        for p in started:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join(timeout=5)
        for q in (self._tasks, self._results):
            if q is not None:
                q.close()
        self._tasks = self._results = None

    def imap_unordered(self, items: Sequence[Any], on_progress: Callable[[int, int], None] | None = None
                       ) -> Iterator[tuple[int, Any]]:
        """``(position in items, work result)`` as the results come in; ``on_progress(position,
        n)`` is called for each :func:`report` of the work functions."""
        if self._tasks is None:
            raise RuntimeError("WorkerPool.imap_unordered outside its with block")
        for key, item in enumerate(items):
            self._tasks.put((key, item))
        for _ in self.processes:
            self._tasks.put(None)
        pending = set(range(len(items)))
        while pending:
            try:
                kind, key, payload, info = self._results.get(timeout=POLL_SECONDS)
            except queue.Empty:
                self._check_alive()
                continue
            if kind == "progress":
                if on_progress is not None:
                    on_progress(key, payload)
                continue
            if kind == "ok":
                pending.discard(key)
                yield key, payload
                continue
            name, message, trace = info
            if payload:  # an SSOMotionError: the user's one-line message
                raise SSOMotionError(message)
            where = "setting up" if kind == "init_error" else f"item {key}"
            raise WorkerError(f"evaluation worker failed {where}: {name}: {message}\n{trace}")

    def _check_alive(self) -> None:
        for p in self.processes:
            if p.exitcode not in (None, 0):
                raise SSOMotionError(f"evaluation worker (pid {p.pid}) died with exit code {p.exitcode}"
                                     + (" (killed: out of memory?)" if p.exitcode == -signal.SIGKILL else ""))
        if not any(p.is_alive() for p in self.processes):
            try:  # results still in the pipe after the last worker exited
                item = self._results.get(timeout=1.0)
            except queue.Empty:
                raise SSOMotionError("every evaluation worker exited with episodes left undone") from None
            self._results.put(item)


# =========================================================================== the evaluation's workers
def work_group(evaluation: Any, group: Sequence[tuple[str, int, Any]]) -> list[Any]:
    """The records of one scene's episodes (:func:`scene_groups`); the scene is prepared
    once for them and let go afterwards."""
    records = evaluation.run_group(group, on_sample=lambda name: report(1))
    for _, _, episode in group:
        evaluation.forget(episode)
    return records


def scenes_in_order(items: Sequence[tuple[str, int, Any]]) -> list[list[int]]:
    """Positions of ``items`` grouped by their episode's scene (``episode.scene``; an episode
    without one is a group of its own), in item order within a group and the groups in the
    order of their first item."""
    groups: dict[Any, list[int]] = {}
    for pos, (_, _, episode) in enumerate(items):
        key = getattr(episode, "scene", None)
        groups.setdefault(("scene", key) if key is not None else ("item", pos), []).append(pos)
    return list(groups.values())


def scene_groups(items: Sequence[tuple[str, int, Any]]) -> list[list[int]]:
    """:func:`scenes_in_order`, the largest group first: a worker takes a whole room, so each
    room is built, voxelised and measured once per run instead of once per worker, its
    episodes are rolled out together (:meth:`~ssomotion.evaluation.runner.Evaluation.run_group`),
    and the longest rooms start first."""
    return sorted(scenes_in_order(items), key=lambda g: (-len(g), g[0]))


def run_parallel(items: Sequence[tuple[str, int, Any]], workers: int, init: Callable[..., Any], init_args: tuple,
                 per_episode: int, progress: bool = True) -> list[Any]:
    """The records of ``items`` (in their order) from ``workers`` processes, each set up
    once by ``init(*init_args)`` (a module-level function: it is pickled by name; it
    returns an evaluation with ``run_group`` and ``forget``, e.g.
    :func:`ssomotion.evaluation.runner.init_worker`) and taking one scene's episodes at a
    time (:func:`scene_groups`); one progress bar over all samples (``per_episode`` each)."""
    from tqdm.auto import tqdm

    records: list[Any] = [None] * len(items)
    groups = scene_groups(items)
    pool = WorkerPool(min(workers, len(groups)), init, init_args, work_group)
    try:  # not `with`: a Ctrl-C inside __enter__ would skip __exit__
        pool.start()
        with tqdm(total=len(items) * per_episode, desc=f"{pool.workers} workers", unit="sample",
                  disable=not progress, dynamic_ncols=True) as bar:
            done = [0] * len(groups)  # samples reported per group

            def progress(key: int, n: int) -> None:
                done[key] += n
                bar.update(n)

            for key, group_records in pool.imap_unordered([[items[p] for p in g] for g in groups], progress):
                for pos, record in zip(groups[key], group_records):
                    records[pos] = record
                    if record.skipped is not None:
                        tqdm.write(f"skipped {record.id}: {record.skipped}")
                bar.set_postfix_str(group_records[-1].id)
                bar.update(per_episode * len(group_records) - done[key])  # skipped episodes report no samples
    finally:
        pool.close()
    return records
