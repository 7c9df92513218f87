"""Zenoh's threads and ours: one runtime thread for a robot, callbacks run on Zenoh's own
receiving thread, and that thread's Python state kept between calls (process plumbing, not the
contract: what the robot and the world share of how they run, not of what they say)."""

from __future__ import annotations

import ctypes
import os
import threading

import zenoh

# Zenoh's runtimes (app, rx, tx, net, acc) all handed over to one worker thread (RON syntax of
# zenoh-runtime's ZENOH_RUNTIME variable). See use_one_runtime_thread.
ONE_RUNTIME_THREAD = ("(app: (worker_threads: 1), rx: (handover: app), tx: (handover: app), "
                      "net: (handover: app), acc: (handover: app))")


def use_one_runtime_thread() -> None:
    """Run this process's Zenoh on one worker thread, unless ZENOH_RUNTIME says otherwise.

    For a robot: one session, one scan in and one command out a period. With the default
    runtimes a scan crosses several threads (rx, then the tx task, plus idle workers that
    wake to steal work); on one thread it does not. Measured on 2 cores with 250 robots at
    100 ms: 70-76 % of commands in their period instead of 29-40 % (docs/performance.md).
    Must run before the first session opens: Zenoh reads the variable once, then.
    """
    os.environ.setdefault("ZENOH_RUNTIME", ONE_RUNTIME_THREAD)


def on_network_thread(callback):
    """A handler (subscriber, queryable) that runs ``callback`` on Zenoh's receiving thread.

    By default zenoh-python hands every sample to a Python thread of its own (``indirect``),
    one thread wake-up per message; run directly, a robot's answer saves that hop, and
    messages from one peer are handled in the order they came. Only for
    short callbacks in processes that have nothing else for that thread to do: while the
    callback holds the GIL, that Zenoh thread receives nothing else.
    """
    def run(sample):
        if not getattr(_kept, "state", False):
            _keep_thread_state()
        callback(sample)
    return zenoh.handlers.Callback(run, indirect=False)


# Set on a Zenoh thread once its state is kept: a thread-local lives in the thread state, so it is
# gone exactly when the state is new (a thread-ident set missed a new thread that reused the ident
# of one that had ended, seen in a long test process).
_kept = threading.local()


def _keep_thread_state() -> None:
    """Keep the calling Zenoh thread's Python thread state for good.

    Zenoh's threads are not Python's: each time one calls back into Python, CPython makes it
    a thread state and frees it afterwards, 16 KB of frame stack mapped and unmapped per
    message (strace: an mmap and a munmap per scan). One PyGILState_Ensure never released
    keeps the state, so later calls reuse it: 101-106 instead of 121-134 µs of CPU per echoed
    message in a one-client test. Safe because no callback runs once the session is closed
    (the world and the robots undeclare every entity, then close their session), and a robot
    process ends with os._exit (robot_agent.cli.exit_process): Python never finalizes while
    a session whose close timed out might still call back. A Zenoh thread that ends leaves
    its state behind (a few KB); Zenoh's threads live as long as the process.
    """
    ctypes.pythonapi.PyGILState_Ensure()
    _kept.state = True
