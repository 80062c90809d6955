"""An observer that interrupts a run from inside, as a user's Ctrl-C or a scheduler's SIGTERM
would: for tests of interrupted, resumed and parked runs."""

from __future__ import annotations

import os


class SignalAt:
    """Sends ``sig`` to this process once the run reaches ``step`` (once)."""

    def __init__(self, step: int, sig: int):
        self.step, self.sig, self.sent = step, sig, False

    def start(self, sim):
        pass

    def observe(self, sim):
        if not self.sent and sim.state.step >= self.step:
            self.sent = True
            os.kill(os.getpid(), self.sig)

    def finish(self, sim, status):
        pass
