"""Domain id and Cyclone DDS configuration taken from the environment.

- ``ROS_DOMAIN_ID`` (default 0) is the DDS domain id, as in ROS 2.
- Unless ``CYCLONEDDS_URI`` is set or ``MULTIAMC_DDS_LOCALHOST_ONLY=0``, the
  participant gets a loopback-only configuration (interface ``lo``, no
  multicast, unicast discovery of up to 32 participants on 127.0.0.1).
"""

import os
from typing import Mapping, Optional

__all__ = ["MAX_DOMAIN_ID", "LOCALHOST_CONFIG", "domain_id_from_env", "localhost_only", "dds_config"]

#: Highest domain id ROS 2 allows (Cyclone's port mapping limit is 232).
MAX_DOMAIN_ID = 232

#: Loopback-only Cyclone DDS configuration.
LOCALHOST_CONFIG = (
    '<CycloneDDS><Domain Id="any">'
    "<General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
    '<Peers><Peer address="127.0.0.1"/></Peers></Discovery>'
    "</Domain></CycloneDDS>"
)

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


def domain_id_from_env(env: Optional[Mapping[str, str]] = None) -> int:
    """DDS domain id from ``ROS_DOMAIN_ID`` (0 when unset or empty).

    Raises
    ------
    ValueError
        If ``ROS_DOMAIN_ID`` is not an integer in 0..232.
    """
    env = os.environ if env is None else env
    raw = env.get("ROS_DOMAIN_ID", "").strip()
    if raw == "":
        return 0
    try:
        value = int(raw, 10)
    except ValueError:
        raise ValueError(f"ROS_DOMAIN_ID={raw!r} is not an integer") from None
    if not 0 <= value <= MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID={value} is outside 0..{MAX_DOMAIN_ID}")
    return value


def localhost_only(env: Optional[Mapping[str, str]] = None) -> bool:
    """Whether to confine DDS to loopback (``MULTIAMC_DDS_LOCALHOST_ONLY``, default on)."""
    env = os.environ if env is None else env
    raw = env.get("MULTIAMC_DDS_LOCALHOST_ONLY", "").strip().lower()
    if raw == "" or raw in _TRUE:
        return True
    if raw in _FALSE:
        return False
    raise ValueError(f"MULTIAMC_DDS_LOCALHOST_ONLY={raw!r}: use 0 or 1")


def dds_config(env: Optional[Mapping[str, str]] = None) -> Optional[str]:
    """Configuration to create the domain with, or None to use Cyclone's own.

    None when the user set ``CYCLONEDDS_URI`` (Cyclone reads it) or lifted the
    localhost confinement.
    """
    env = os.environ if env is None else env
    if env.get("CYCLONEDDS_URI", "").strip():
        return None
    return LOCALHOST_CONFIG if localhost_only(env) else None
