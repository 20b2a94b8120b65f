"""Ctrl-C (SIGINT) during a long run: stop at the next safe point and keep what is done.

CasADi catches an interrupt inside an IPOPT solve itself (the solve returns with
``NonIpopt_Exception_Thrown``, and Python never sees a KeyboardInterrupt), or, when it lands
while CasADi itself has control, raises it as a RuntimeError naming the KeyboardInterrupt; so a
loop cannot just catch KeyboardInterrupt.  :func:`trap` installs a SIGINT handler for the duration of a loop that
records the request; inside :meth:`Trap.abortable` it also raises, which aborts a running solve.
The loop then checks :attr:`Trap.requested` and stops before applying anything from the aborted
step.  Outside the main thread (where no handler can be installed) Ctrl-C behaves as usual.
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


@contextmanager
def trap() -> Iterator[Trap]:
    """Record Ctrl-C instead of raising, for the duration of the block."""
    state = Trap()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    previous = signal.signal(signal.SIGINT, state._handler)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)


__all__ = ["Trap", "is_wrapped_interrupt", "trap"]
