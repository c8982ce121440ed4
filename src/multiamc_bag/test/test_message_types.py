"""The bag's own type store describes its types exactly as ROS 2 Jazzy does."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from multiamc_bag.message_types import DEFINITIONS, TYPESTORE
from multiamc_bag.writer import TOPIC_TYPES


def _share_dirs() -> list[Path]:
    """Where the installed interface packages' ``share/`` folders are: the ament prefixes, then this venv's."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    return [Path(p) / "share" for p in prefixes]


def _installed_msg(type_name: str) -> tuple[str, Path]:
    package, _, name = type_name.split("/")
    for share in _share_dirs():
        path = share / package / "msg" / f"{name}.msg"
        if path.exists():
            return path.read_text(), path
    pytest.fail(f"{type_name}: no {package}/msg/{name}.msg under {[str(s) for s in _share_dirs()]}")


def test_every_topic_type_is_defined():
    assert set(TOPIC_TYPES.values()) <= set(DEFINITIONS)


@pytest.mark.parametrize("type_name", sorted(DEFINITIONS))
def test_definition_and_hash_equal_rosbags_jazzy_store(type_name):
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    assert TYPESTORE.generate_msgdef(type_name, ros_version=2) == jazzy.generate_msgdef(type_name, ros_version=2)
    assert TYPESTORE.hash_rihs01(type_name) == jazzy.hash_rihs01(type_name)


@pytest.mark.parametrize("type_name", sorted(DEFINITIONS))
def test_definition_equals_the_installed_msg_file(type_name):
    text, path = _installed_msg(type_name)
    fields = get_types_from_msg(text, type_name)[type_name]
    assert fields == get_types_from_msg(DEFINITIONS[type_name], type_name)[type_name], path
