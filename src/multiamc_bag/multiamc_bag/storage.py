"""The rosbag2 container: a version-9 bag directory with one zstd-chunked MCAP file.

Wraps ``rosbags.rosbag2.Writer`` (0.11.9) for what it does not do itself: the
``ros_distro: jazzy`` stamp (it writes ``rosbags``), chunks flushed to disk on
demand (its own chunks close only at 1 MiB), and the run's scenario kept both
in ``metadata.yaml`` ``custom_data`` and in a ``scenario.json`` written at open,
so a bag whose writer was killed still says what it recorded.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_typestore

ROS_DISTRO = "jazzy"
SCENARIO_KEY = "multiamc_scenario"  # custom_data key; the value is the scenario as JSON
SCENARIO_FILE = "scenario.json"
METADATA_FILE = "metadata.yaml"
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

_INFINITE = QosTime(9223372036, 854775807)  # RMW_DURATION_INFINITE, as Jazzy writes it


class BagError(Exception):
    """A bag is missing, unreadable, or does not hold a complete run."""


def offered_qos(depth: int) -> Qos:
    """The loop's QoS (docs/graph.md): reliable, volatile, keep-last(``depth``)."""
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, QosDurability.VOLATILE, _INFINITE,
               _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)


def open_writer(path: Path, custom_data: dict[str, str]) -> Writer:
    """Create the bag directory ``path`` and open a version-9 MCAP writer with zstd chunks.

    Raises FileExistsError if ``path`` exists (a bag is never overwritten).
    """
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path}: already exists; not overwriting a bag")
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    for key, value in custom_data.items():
        writer.set_custom_data(key, value)
    writer.open()
    storage = writer.storage
    if not (hasattr(storage, "close_chunk") and hasattr(storage, "chunk") and hasattr(storage, "bio")):
        writer.abort()
        raise RuntimeError("this rosbags version's MCAP writer lacks close_chunk/chunk/bio (written for 0.11.9)")
    close_storage = storage.close
    # The MCAP file embeds a copy of metadata.yaml (record 'rosbag2'): stamp the distro there too.
    storage.close = lambda version, text: close_storage(version, _with_distro(text))
    return writer


def flush_chunk(writer: Writer) -> None:
    """Write the pending chunk (if it holds messages) and push it to the OS (survives SIGKILL)."""
    storage = writer.storage
    if storage.chunk.msgs:
        storage.close_chunk()
        storage.bio.flush()


def close_writer(writer: Writer) -> None:
    """Close the writer, then rewrite ``metadata.yaml`` atomically with ``ros_distro: jazzy``."""
    writer.close()
    meta = writer.path / METADATA_FILE
    info = yaml.safe_load(meta.read_text(encoding="utf-8"))
    info["rosbag2_bagfile_information"]["ros_distro"] = ROS_DISTRO
    write_atomically(meta, yaml.safe_dump(info, sort_keys=False))


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a synced temporary file and a rename."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _with_distro(metadata_text: str) -> str:
    info = yaml.safe_load(metadata_text)
    info["ros_distro"] = ROS_DISTRO
    return yaml.safe_dump(info, sort_keys=False).strip()


def read_metadata(bag: Path) -> dict | None:
    """``rosbag2_bagfile_information`` of a bag directory, or None if it has no metadata.yaml."""
    meta = Path(bag) / METADATA_FILE
    if not meta.is_file():
        return None
    try:
        return yaml.safe_load(meta.read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{meta}: not a rosbag2 metadata file ({exc})") from None


def scenario_json(scenario: dict) -> str:
    """The scenario as the JSON text stored in the bag."""
    try:
        return json.dumps(scenario, sort_keys=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"scenario must be JSON-serialisable: {exc}") from None


def find_mcap(bag: Path) -> Path:
    """The single ``.mcap`` file of a bag directory."""
    bag = Path(bag)
    if not bag.is_dir():
        raise BagError(f"{bag}: not a bag directory")
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{bag}: expected one .mcap file, found {len(files)}")
    return files[0]
