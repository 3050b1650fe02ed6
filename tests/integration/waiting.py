"""Waiting on a condition with a bounded timeout, for the integration tests (never a bare sleep)."""

import time


def wait_for(predicate, timeout, what, poll=0.05):
    """Polls predicate() until it returns something true and returns that; fails naming `what`
    after timeout seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError("timed out after %.0f s waiting for %s" % (timeout, what))
