"""Test-wide setup: DDS on loopback, a ROS_DOMAIN_ID of this run's own, and
deterministic property tests (hypothesis derandomized, no example database)."""

import os
import signal

from hypothesis import HealthCheck, settings

#: Domain IDs the tests pick from: 1..101 (on Linux, IDs above 101 outside
#: 215..232 map to UDP ports inside the ephemeral range and may clash).
SAFE_DOMAIN_IDS = range(1, 102)


def test_domain_id(environ, pid: int) -> str:
    """The ROS_DOMAIN_ID of a test run.

    TMKIT_TEST_DOMAIN_ID wins; otherwise an explicitly set ROS_DOMAIN_ID (as
    ``.ci/run`` sets); otherwise one of 1..101 picked from the pid, so that
    parallel runs do not hear each other.
    """
    for var in ("TMKIT_TEST_DOMAIN_ID", "ROS_DOMAIN_ID"):
        value = environ.get(var, "").strip()
        if value:
            if not value.isdigit() or not (0 <= int(value) <= 232):
                raise ValueError(f"{var}={value!r} is not a ROS domain ID (0..232; 1..101 are safe on Linux)")
            return str(int(value))
    return str(SAFE_DOMAIN_IDS[pid % len(SAFE_DOMAIN_IDS)])


test_domain_id.__test__ = False  # a helper, not a test

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# A run started in the background by a non-interactive shell ignores SIGINT, and every
# process it starts would inherit that: the tests that press Ctrl-C on a child (exit
# 130, a recorder that drains its queue) need the default, as in a terminal.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
os.environ["ROS_DOMAIN_ID"] = test_domain_id(os.environ, os.getpid())

# Property tests are reproducible: the same examples on every run and machine,
# nothing remembered between runs.  `make fuzz` selects the "fuzz" profile.
settings.register_profile(
    "tmkit",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "fuzz",
    derandomize=False,
    database=None,
    deadline=None,
    max_examples=20_000,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile(os.environ.get("TMKIT_HYPOTHESIS_PROFILE", "tmkit"))
