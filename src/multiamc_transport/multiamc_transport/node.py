"""Choice of back end and the :func:`create_node` entry point."""

import importlib.util
import os

from .api import Node

__all__ = ["BACKENDS", "select_backend", "create_node"]

BACKENDS = ("rclpy", "dds")


def select_backend(backend: str = "auto") -> str:
    """Name of the back end to use.

    Parameters
    ----------
    backend : str
        ``"rclpy"``, ``"dds"`` or ``"auto"``. ``"auto"`` takes
        ``MULTIAMC_TRANSPORT`` (``dds``/``rclpy``/``auto``) from the environment,
        else ``"rclpy"`` when rclpy is importable, else ``"dds"``.

    Raises
    ------
    ValueError
        For an unknown name (argument or MULTIAMC_TRANSPORT).
    """
    if backend not in BACKENDS + ("auto",):
        raise ValueError(f"unknown backend {backend!r}: use 'auto', 'rclpy' or 'dds'")
    if backend == "auto":
        env = os.environ.get("MULTIAMC_TRANSPORT", "").strip().lower()
        if env not in ("", "auto") + BACKENDS:
            raise ValueError(f"MULTIAMC_TRANSPORT={env!r}: use 'auto', 'rclpy' or 'dds'")
        backend = env if env in BACKENDS else "auto"
    if backend == "auto":
        backend = "rclpy" if importlib.util.find_spec("rclpy") is not None else "dds"
    return backend


def create_node(name: str, namespace: str = "", backend: str = "auto") -> Node:
    """Create a node on the chosen back end.

    Parameters
    ----------
    name : str
        ROS 2 node name.
    namespace : str
        ROS 2 namespace (``""`` or ``"/"`` for none; ``"exp1"`` means ``"/exp1"``).
    backend : str
        See :func:`select_backend`.

    Returns
    -------
    Node
        A :class:`~multiamc_transport.dds_backend.DdsNode` or
        :class:`~multiamc_transport.rclpy_backend.RclpyNode`.

    Raises
    ------
    ImportError
        If rclpy was requested but is not importable.
    ValueError
        For an invalid name, namespace, backend or ROS_DOMAIN_ID.
    """
    chosen = select_backend(backend)
    if chosen == "rclpy":
        if importlib.util.find_spec("rclpy") is None:
            raise ImportError("backend 'rclpy' requested but rclpy is not importable (source ROS 2 Jazzy)")
        from .rclpy_backend import RclpyNode

        return RclpyNode(name, namespace)
    from .dds_backend import DdsNode

    return DdsNode(name, namespace)
