"""ROS_DOMAIN_IDs for the tests, so that graphs of one test session never see each other."""
import itertools
import os

_domains = (1 + (os.getpid() + i) % 230 for i in itertools.count())


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID not used before in this test session."""
    return next(_domains)
