"""Running one computation in a process of its own, under a memory and a time limit.

A scoring job that needs more memory than the machine has (a caption of millions of
characters, where an organiser raised the caption limit) must fail alone. Computed in the
worker's own process it would take the worker down with it, and the queue would hand the
job to the next worker, which it would take down too. In a child process with an address
space limit (`RLIMIT_AS`) the allocation that crosses the limit fails there, the child
dies or reports it, and the worker records why and goes on.

Children come from a fork server (a small process started once, with capeval already
imported), so a job costs a fork, not an interpreter start; it is safe to use from the
server's threads, since the fork server itself runs no threads.
"""

from __future__ import annotations

import multiprocessing
import resource
import signal
import sys
import traceback
from collections.abc import Callable
from typing import Any

#: Imported once by the fork server, so that children start with them loaded.
PRELOAD = ["capeval.server.services.scoring", "capeval.server.services.scoring_warmup"]


class LimitExceeded(Exception):
    """The computation ran out of memory or time, or its process died; the message says
    which, in words for the submission's page."""


def _context() -> multiprocessing.context.BaseContext:
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        return context
    return multiprocessing.get_context("spawn")  # no fork server on this platform


def run_limited(function: Callable[..., Any], args: tuple, *, memory_bytes: int | None,
                timeout_seconds: float | None) -> Any:
    """`function(*args)` in a child process whose address space is at most `memory_bytes`
    (None: no limit), waiting at most `timeout_seconds`. Returns its result or raises
    a RuntimeError with the child's traceback for an exception it raised; raises
    `LimitExceeded` when it ran out of memory or time or died."""
    context = _context()
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(target=_child, args=(sender, function, args, memory_bytes),
                            name="capeval-scoring-job", daemon=True)
    child.start()
    sender.close()  # ours: the child holds its own end; EOF then means it is gone
    try:
        if not receiver.poll(timeout_seconds):
            raise LimitExceeded(f"scoring took longer than the limit of {timeout_seconds:g} "
                                f"seconds (CAPEVAL_SCORING_TIMEOUT_SECONDS) and was stopped")
        try:
            kind, value = receiver.recv()
        except EOFError:
            child.join()
            raise LimitExceeded(_death(child.exitcode, memory_bytes)) from None
    finally:
        receiver.close()
        if child.is_alive():
            child.kill()
        child.join()
    if kind == "memory":
        raise LimitExceeded(_out_of_memory(memory_bytes))
    if kind == "error":
        raise RuntimeError(f"the scoring process failed:\n{value}")
    return value


def _child(sender, function: Callable[..., Any], args: tuple, memory_bytes: int | None) -> None:
    if memory_bytes is not None and sys.platform != "win32":
        resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    try:
        outcome = ("ok", function(*args))
    except MemoryError:
        outcome = ("memory", None)
    except Exception:  # as text: not every exception survives pickling
        outcome = ("error", traceback.format_exc())
    try:
        sender.send(outcome)
    except MemoryError:
        sender.send(("memory", None))


def _out_of_memory(memory_bytes: int | None) -> str:
    limit = "" if memory_bytes is None else f" of {memory_bytes / 2**30:.3g} GiB"
    return (f"scoring ran out of memory (the limit{limit}, CAPEVAL_SCORING_MEMORY_BYTES, "
            f"was reached); a caption of millions of characters needs more. Fix: submit "
            f"captions of ordinary length")


def _death(exitcode: int | None, memory_bytes: int | None) -> str:
    """Why a child that sent nothing ended: a Rust allocation over the limit aborts it
    (SIGABRT), the kernel's out-of-memory killer sends SIGKILL."""
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name
        if -exitcode in (signal.SIGABRT, signal.SIGKILL):
            return f"{_out_of_memory(memory_bytes)} (the scoring process ended by {name})"
        return f"the scoring process ended by {name} before it finished"
    return f"the scoring process exited with status {exitcode} before it finished"
