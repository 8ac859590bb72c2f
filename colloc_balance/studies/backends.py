"""Where a sweep's cases run: worker processes on this machine (``LocalBackend``) or a Dask distributed cluster
(``DaskBackend``). Both take cases with ``submit``, say how many run at once (``slots``), wait for the running
ones (``close``) or stop now (``abort``); the sweep's order, resume rule and folders do not depend on which."""
from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor


def _end_with_parent(parent_pid: int) -> None:
    """Worker initialiser: the worker ends when the sweep's main process dies, even by SIGKILL or the OOM
    killer, which give it no chance to stop its workers (Linux: the kernel sends SIGKILL on the parent's
    death; elsewhere a watchdog thread notices that the parent has gone within a second)."""
    import signal
    import sys
    import threading

    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)
    threading.Thread(target=watch, daemon=True, name="parent-watchdog").start()


class LocalBackend:
    """Worker processes on this machine."""

    def __init__(self, workers: int):
        self.pool = ProcessPoolExecutor(max_workers=max(1, workers), initializer=_end_with_parent,
                                        initargs=(os.getpid(),))
        self.slots = max(1, workers)

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)

    def abort(self):
        """Stop now: running cases are lost (their folders are written atomically, so none is
        half-written), the worker processes end within a second."""
        # the executor has no kill of its own; its private process table is the only list of its workers alone
        # (multiprocessing.active_children() would also reach children this process started otherwise, e.g. a
        # Dask LocalCluster's)
        for proc in list(getattr(self.pool, "_processes", {}).values()):
            proc.terminate()
        self.pool.shutdown(wait=False, cancel_futures=True)


def _with_figures(figures: bool, fn, *args):
    """``fn(*args)`` in a worker with this sweep's figure setting (``COLLOC_BALANCE_FIGURES``)."""
    from colloc_balance.output.results import FIGURES_ENV

    os.environ[FIGURES_ENV] = "all" if figures else "none"
    return fn(*args)


class DaskBackend:
    """A Dask distributed cluster (its scheduler and workers): ``scheduler`` is an address such as
    tcp://host:8786, or a ``distributed.LocalCluster`` / ``Client`` object (tests)."""

    def __init__(self, scheduler, workers: int):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise RuntimeError("--backend dask needs the optional 'distributed' package: "
                               "pip install 'colloc_balance[dask]'") from exc
        self.own = not hasattr(scheduler, "submit")
        self.futures: list = []
        self.client = Client(scheduler) if self.own else scheduler
        n = len(self.client.scheduler_info().get("workers", {})) or 1
        self.slots = max(1, workers if workers > 1 else n)

    def submit(self, fn, *args):
        from colloc_balance.output.results import figures_wanted

        # a cluster's workers do not share this process's environment: the figure setting goes with the task
        fut = self.client.submit(_with_figures, figures_wanted(), fn, *args, pure=False)
        self.futures.append(fut)
        return fut

    def close(self):
        if self.own:
            self.client.close()

    def abort(self):
        for fut in list(self.futures):
            fut.cancel()
        self.close()
