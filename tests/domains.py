"""What the repository-level tests share: the repository, the install space, ROS_DOMAIN_IDs that never collide."""
import itertools
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INSTALL = ROOT / "ros2_ws" / "install"

_domains = (1 + (os.getpid() + i) % 230 for i in itertools.count())


def next_domain_id() -> int:
    """A ROS_DOMAIN_ID not used before in this test session."""
    return next(_domains)
