"""Rebuild a readable bag from one whose writer died (SIGKILL, power loss).

Such a bag has no metadata.yaml and its MCAP file ends inside a record, with
no summary or footer, so the default readers refuse it. This reads the file
record by record, keeps every complete record (so every chunk that reached the
disk, with its schemas and channels), stops at the first truncated one, and
writes the messages, in file order and byte for byte, into a new bag with a
fresh metadata.yaml; the scenario comes from the old metadata.yaml or from the
``scenario.json`` the recorder wrote when it opened the bag.
"""
from __future__ import annotations

import argparse
import io
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import breakup_chunk
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from .storage import SCENARIO_FILE, SCENARIO_KEY, BagError, close_writer, find_mcap, open_writer, read_metadata

MAGIC = b"\x89MCAP0\r\n"
_HEAD = struct.Struct("<BQ")


@dataclass
class Salvage:
    """What the records of an MCAP file that reached the disk hold."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    truncated_at: int | None = None  # byte offset of the first incomplete record; None if the file is whole


def salvage(mcap_path: Path) -> Salvage:
    """Every complete schema, channel and message record of an MCAP file, in file order."""
    found = Salvage()
    with open(mcap_path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{mcap_path}: not an MCAP file (bad magic)")
        while True:
            offset = f.tell()
            head = f.read(_HEAD.size)
            if len(head) < _HEAD.size:
                found.truncated_at = offset
                return found
            opcode, length = _HEAD.unpack(head)
            body = f.read(length)
            if len(body) < length:
                found.truncated_at = offset
                return found
            if opcode == Opcode.FOOTER:
                return found
            for record in _records(opcode, body):
                _keep(found, record)


def _records(opcode: int, body: bytes):
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.CHUNK:
        return breakup_chunk(Chunk.read(stream))
    if opcode == Opcode.SCHEMA:
        return [Schema.read(stream)]
    if opcode == Opcode.CHANNEL:
        return [Channel.read(stream)]
    if opcode == Opcode.MESSAGE:
        return [Message.read(stream, len(body))]
    return []


def _keep(found: Salvage, record) -> None:
    if isinstance(record, Schema):
        found.schemas.setdefault(record.id, record)
    elif isinstance(record, Channel):
        found.channels.setdefault(record.id, record)
    elif isinstance(record, Message):
        found.messages.append(record)


def _rihs01(schema: Schema) -> str:
    if schema.encoding != "ros2msg":
        raise BagError(f"schema {schema.name!r}: encoding {schema.encoding!r} not supported (only ros2msg)")
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(schema.data.decode(), schema.name))
    return store.hash_rihs01(schema.name)


def _custom_data(bag: Path) -> dict[str, str]:
    info = read_metadata(bag)
    if info is not None and info.get("custom_data"):
        return dict(info["custom_data"])
    sidecar = bag / SCENARIO_FILE
    return {SCENARIO_KEY: sidecar.read_text(encoding="utf-8").strip()} if sidecar.is_file() else {}


def recover(path, out=None) -> Path:
    """Write a readable copy of the bag ``path`` holding every message that reached the disk.

    Parameters
    ----------
    path : path-like
        Bag directory (with its .mcap; metadata.yaml may be missing).
    out : path-like, optional
        New bag directory; default ``<path>.recovered``. Never overwritten.

    Returns
    -------
    Path
        ``out``.
    """
    bag = Path(path)
    out = bag.with_name(bag.name + ".recovered") if out is None else Path(out)
    if out.exists():
        raise FileExistsError(f"{out}: already exists; not overwriting")
    found = salvage(find_mcap(bag))
    custom = _custom_data(bag)
    for message in found.messages:
        if message.channel_id not in found.channels:
            raise BagError(f"{bag}: message on channel {message.channel_id}, which has no channel record")
    writer = open_writer(out, custom)
    try:
        connections = {}
        for cid, channel in found.channels.items():
            schema = found.schemas[channel.schema_id]
            qos = parse_qos(channel.metadata.get("offered_qos_profiles", ""))
            connections[cid] = writer.add_connection(
                channel.topic, schema.name, msgdef=schema.data.decode(), rihs01=_rihs01(schema),
                serialization_format=channel.message_encoding, offered_qos_profiles=qos)
        for message in found.messages:
            writer.write(connections[message.channel_id], message.log_time, message.data)
    except BaseException:
        writer.abort()
        raise
    close_writer(writer)
    if SCENARIO_KEY in custom:
        (out / SCENARIO_FILE).write_text(custom[SCENARIO_KEY] + "\n", encoding="utf-8")
    return out


def message_counts(path) -> dict[str, int]:
    """Messages per topic in the metadata.yaml of a (recovered) bag."""
    info = read_metadata(Path(path)) or {}
    return {t["topic_metadata"]["name"]: t["message_count"] for t in info.get("topics_with_message_count", [])}


def main(argv=None) -> int:
    """``recover_bag BAG [--out DIR]``."""
    parser = argparse.ArgumentParser(
        prog="recover_bag",
        description="Rebuild a readable rosbag2 (MCAP) bag from one whose writer was killed: keeps every "
                    "chunk that reached the disk, drops the truncated tail, writes a new metadata.yaml. "
                    "The original bag is left untouched.")
    parser.add_argument("bag", help="bag directory (holding one .mcap file)")
    parser.add_argument("--out", help="directory of the recovered bag (default: BAG.recovered); must not exist")
    args = parser.parse_args(argv)
    try:
        out = recover(args.bag, args.out)
    except (BagError, FileExistsError, OSError) as exc:
        print(f"recover_bag: error: {exc}", file=sys.stderr)
        return 1
    counts = message_counts(out)
    print(f"recovered {sum(counts.values())} messages into {out}")
    for topic, n in counts.items():
        print(f"  {topic}: {n}")
    if not (out / SCENARIO_FILE).is_file():
        print("  warning: no scenario found (no metadata.yaml custom_data, no scenario.json)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
