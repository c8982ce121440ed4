"""The environment a graph's processes run in: ROS_DOMAIN_ID (checked before anything is created), the
middleware's defaults, the orchestrator's mark on the nodes it starts, the signals that stop a node.

Standard library only, so the command-line programs check it, and an orchestrator prepares its nodes, before
rclpy loads.
"""
from __future__ import annotations

import os
import signal
from pathlib import Path

#: ROS_DOMAIN_IDs that Fast DDS can map to UDP ports on Linux.
DOMAIN_IDS = range(0, 233)


#: Set by an orchestrator for the nodes it starts: the node exits when that process dies.
PARENT_ENV = "MULTIAMC_PARENT_PID"
#: The project's Fast DDS participant profile (discovery timing; see the file).
FASTDDS_PROFILE = Path(__file__).with_name("fastdds.xml")
#: What stops a node cleanly; an orchestrator starts its nodes with them blocked until their handlers are in.
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def middleware_defaults(env=os.environ) -> None:
    """Discovery on this host only and the project's Fast DDS profile, unless the environment says otherwise."""
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILE))


class EnvironmentProblem(ValueError):
    """A variable of the environment that ROS would misread; the message is one line naming it."""


def check_domain_id(value: int, source: str) -> int:
    """``value`` if it is a usable ROS_DOMAIN_ID; else EnvironmentProblem naming ``source``."""
    if value not in DOMAIN_IDS:
        raise EnvironmentProblem(f"{source}: must be in 0..{DOMAIN_IDS[-1]} (ROS_DOMAIN_ID on Linux)")
    return value


def environment_domain_id(env=os.environ) -> int:
    """ROS_DOMAIN_ID of ``env`` as rcl reads it (unset or empty: 0); EnvironmentProblem if it is not a whole
    number in DOMAIN_IDS (``xyz``, ``1e2``, ``-3``, ``500``)."""
    text = env.get("ROS_DOMAIN_ID", "")
    if text.strip() == "":
        return 0
    source = f"ROS_DOMAIN_ID={text!r} (environment)"
    if not text.strip().isdigit():
        raise EnvironmentProblem(f"{source}: must be a whole number in 0..{DOMAIN_IDS[-1]}")
    return check_domain_id(int(text), source)
