"""Ctrl-C (SIGINT) during a long run: stop at the next safe point and keep what is done.

CasADi catches an interrupt inside an IPOPT solve itself (the solve returns with
``NonIpopt_Exception_Thrown``, and Python never sees a KeyboardInterrupt), or, when it lands
while CasADi itself has control, raises it as a RuntimeError naming the KeyboardInterrupt; so a
loop cannot just catch KeyboardInterrupt.  :func:`trap` installs a SIGINT handler for the
duration of a loop that records the request; inside :meth:`Trap.abortable` it also raises, which
aborts a running solve.  The loop then checks :attr:`Trap.requested` and stops before applying
anything from the aborted step.  Outside the main thread (where no handler can be installed)
Ctrl-C behaves as usual.

:func:`deferred` covers a whole command (``run``, one method of ``compare``): Ctrl-C raises as
usual (set-up aborts at once), but from the end of a :func:`trap` block -- a loop that has
computed something -- until the command's block ends, it is only recorded
(:attr:`Deferral.requested`), so that what the loop computed is assembled, evaluated and written
whole before the command stops.  A loop that starts after such a Ctrl-C starts as interrupted.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class Trap:
    """The state of one :func:`trap`: whether Ctrl-C was pressed, and whether to abort now."""

    def __init__(self) -> None:
        self.requested = False
        self._abortable = False

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True
        if self._abortable:
            raise KeyboardInterrupt

    @contextmanager
    def abortable(self) -> Iterator[None]:
        """A block that Ctrl-C aborts at once (a solve); the interrupt is recorded, not raised on."""
        self._abortable = True
        try:
            yield
        except KeyboardInterrupt:
            self.requested = True
        except RuntimeError as err:
            if not (self.requested and is_wrapped_interrupt(err)):
                raise
        finally:
            self._abortable = False


def is_wrapped_interrupt(err: BaseException) -> bool:
    """Whether ``err`` is a KeyboardInterrupt as CasADi passes it on when the signal lands while
    CasADi, not IPOPT, has control: a RuntimeError ("Error in Function::call for 'mppo_horizon'
    [IpoptInterface] ...: KeyboardInterrupt")."""
    return isinstance(err, RuntimeError) and "KeyboardInterrupt" in str(err)


class Deferral:
    """The state of one :func:`deferred` block."""

    def __init__(self) -> None:
        self.requested = False  # Ctrl-C pressed after a loop had ended (recorded, not raised)
        self.keeping = False  # a loop has ended: its result is being assembled and written

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        if not self.keeping:
            raise KeyboardInterrupt
        self.requested = True


_deferrals: list[Deferral] = []  # the deferred() blocks entered, innermost last


@contextmanager
def deferred() -> Iterator[Deferral]:
    """Ctrl-C as usual, but recorded instead of raised from the end of a loop (a :func:`trap`
    block) to the end of this block; see the module doc."""
    state = Deferral()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    previous = signal.signal(signal.SIGINT, state._handler)
    _deferrals.append(state)
    try:
        yield state
    finally:
        _deferrals.remove(state)
        signal.signal(signal.SIGINT, previous)


@contextmanager
def trap() -> Iterator[Trap]:
    """Record Ctrl-C instead of raising, for the duration of the block."""
    state = Trap()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    outer = _deferrals[-1] if _deferrals else None
    if outer is not None:
        outer.keeping = False  # (this block's own handler governs while it runs)
        state.requested = outer.requested  # Ctrl-C since the last loop ended: this one starts interrupted
    previous = signal.signal(signal.SIGINT, state._handler)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)
        if outer is not None:
            outer.keeping = True  # what the block computed is kept: Ctrl-C from now on is recorded


__all__ = ["Deferral", "Trap", "deferred", "is_wrapped_interrupt", "trap"]
