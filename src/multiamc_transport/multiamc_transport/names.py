"""ROS 2 node, namespace and topic names, and their DDS topic names.

The rules are those of ``rcl_validate_topic_name`` / ``rmw_validate_*``
(design.ros2.org "Topic and Service name mapping to DDS"): tokens of
alphanumerics and underscores that do not start with a digit, separated by
single ``/``; relative names are prefixed with the namespace; ``~`` stands for
the node's fully qualified name. ``rmw_cyclonedds`` then adds the ``rt``
prefix: ``/exp1/y`` is DDS topic ``rt/exp1/y``.
"""

import re

__all__ = [
    "MAX_TOPIC_LENGTH",
    "validate_node_name",
    "normalize_namespace",
    "resolve_topic",
    "dds_topic_name",
]

#: Longest fully qualified topic name ROS 2 accepts (RMW_TOPIC_MAX_NAME_LENGTH).
MAX_TOPIC_LENGTH = 255 - 8
_MAX_NODE_NAME_LENGTH = 255
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _check_tokens(what: str, name: str, path: str) -> None:
    """Raise ValueError unless each ``/``-separated token of ``path`` is valid."""
    for token in path.split("/"):
        if token == "":
            raise ValueError(f"invalid {what} {name!r}: empty token (repeated or trailing '/')")
        if not _TOKEN.match(token):
            if token[0].isdigit():
                raise ValueError(f"invalid {what} {name!r}: token {token!r} starts with a digit")
            raise ValueError(
                f"invalid {what} {name!r}: token {token!r} may contain only letters, digits and '_'"
            )


def validate_node_name(name: str) -> str:
    """Check a ROS 2 node name.

    Parameters
    ----------
    name : str
        Node name, e.g. ``"multiamc_plant"``.

    Returns
    -------
    str
        ``name`` unchanged.

    Raises
    ------
    ValueError
        If it is empty, too long, starts with a digit or has characters other
        than letters, digits and ``_``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"invalid node name {name!r}: must be a non-empty string")
    if len(name) > _MAX_NODE_NAME_LENGTH:
        raise ValueError(f"invalid node name {name!r}: longer than {_MAX_NODE_NAME_LENGTH}")
    if not _TOKEN.match(name):
        raise ValueError(
            f"invalid node name {name!r}: letters, digits and '_' only, not starting with a digit"
        )
    return name


def normalize_namespace(namespace: str) -> str:
    """Return the absolute form of a ROS 2 namespace.

    ``""`` becomes ``"/"`` and ``"exp1"`` becomes ``"/exp1"`` (as rcl does).

    Raises
    ------
    ValueError
        If the namespace is not a valid ROS 2 namespace.
    """
    if not isinstance(namespace, str):
        raise ValueError(f"invalid namespace {namespace!r}: must be a string")
    ns = namespace if namespace.startswith("/") else "/" + namespace
    if ns == "/":
        return ns
    if ns.endswith("/"):
        raise ValueError(f"invalid namespace {namespace!r}: must not end with '/'")
    _check_tokens("namespace", namespace, ns[1:])
    if len(ns) > MAX_TOPIC_LENGTH:
        raise ValueError(f"invalid namespace {namespace!r}: longer than {MAX_TOPIC_LENGTH}")
    return ns


def resolve_topic(topic: str, namespace: str = "/", node_name: str = "") -> str:
    """Expand a topic name to its fully qualified ROS 2 name.

    Parameters
    ----------
    topic : str
        ``"y"`` (relative), ``"/clock"`` (absolute) or ``"~/diag"`` (private).
    namespace : str
        Node namespace (normalised with :func:`normalize_namespace`).
    node_name : str
        Node name, needed only for ``~`` names.

    Returns
    -------
    str
        E.g. ``resolve_topic("y", "/exp1") == "/exp1/y"``.

    Raises
    ------
    ValueError
        If the topic (or namespace) is invalid; the message names it.
    """
    if not isinstance(topic, str) or not topic:
        raise ValueError(f"invalid topic name {topic!r}: must be a non-empty string")
    ns = normalize_namespace(namespace)
    base = ns.rstrip("/")
    if topic.startswith("/"):
        full = topic
    elif topic == "~" or topic.startswith("~/"):
        if not node_name:
            raise ValueError(f"invalid topic name {topic!r}: '~' needs a node name")
        full = f"{base}/{validate_node_name(node_name)}{topic[1:]}"
    else:
        if "{" in topic or "}" in topic:
            raise ValueError(f"invalid topic name {topic!r}: substitutions are not supported")
        full = f"{base}/{topic}"
    if full == "/" or full.endswith("/"):
        raise ValueError(f"invalid topic name {topic!r}: must not end with '/'")
    _check_tokens("topic name", topic, full[1:])
    if len(full) > MAX_TOPIC_LENGTH:
        raise ValueError(f"invalid topic name {topic!r}: {full!r} is longer than {MAX_TOPIC_LENGTH}")
    return full


def dds_topic_name(ros_name: str) -> str:
    """DDS topic name of a fully qualified ROS 2 topic (``/a/b`` -> ``rt/a/b``)."""
    if not ros_name.startswith("/"):
        raise ValueError(f"topic name {ros_name!r} is not fully qualified")
    return "rt" + ros_name
