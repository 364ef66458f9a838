"""A test helper: a problem whose log posterior raises KeyboardInterrupt at a chosen call."""
from __future__ import annotations


class InterruptAfter:
    """The problem, but Ctrl-C arrives during the ``calls``-th evaluation of the log posterior."""

    def __init__(self, problem, calls):
        self._problem = problem
        self._left = calls

    def __getattr__(self, name):
        return getattr(self._problem, name)

    def compiled_log_posterior(self):
        """None: the sampler must call :meth:`log_posterior` (the compiled steps never do)."""
        return None

    def log_posterior(self, u):
        self._left -= 1
        if self._left <= 0:
            raise KeyboardInterrupt
        return self._problem.log_posterior(u)
