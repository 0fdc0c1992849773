"""Test-wide setup: DDS on loopback and a ROS_DOMAIN_ID of this test process's own."""

import os

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# Domain IDs 1..100, picked from the pid so that parallel test runs do not hear each
# other; an explicit TMKIT_TEST_DOMAIN_ID wins.
os.environ["ROS_DOMAIN_ID"] = os.environ.get("TMKIT_TEST_DOMAIN_ID", str(1 + os.getpid() % 100))
