"""rosbag2 (Jazzy) compatible bags: a directory with ``metadata.yaml`` (version 9) and ``<name>_0.mcap``.

No rclpy here: the writer takes serialized CDR bytes and plain QoS dicts, the
reader gives bytes back (decode with ``rclpy.serialization`` or
mcap-ros2-support).  The facts it follows are those of rosbag2's MCAP storage
plugin (``rosbag2_storage_mcap``, Jazzy):

- header profile ``ros2``; one schema per type, named ``pkg/msg/Type``, encoding
  ``ros2msg``, data = the full definition text (:func:`message_definition`);
- channels with message encoding ``cdr`` and metadata ``offered_qos_profiles``
  (a YAML string, version-9 strings) and ``topic_type_hash``;
- a ``rosbag2`` metadata record with ``serialized_metadata`` (written on close);
- chunked, zstd-compressed chunks, flushed on demand (:meth:`BagWriter.flush`)
  so a killed recorder loses only what came after the last flush;
  :func:`recover` turns such a file back into a complete bag.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from heli_msgs_py.schema import SchemaError, message_definition, qos_yaml, type_hash

from .mcap_writer import COMPRESSIONS, ChunkedWriter

__all__ = ["BagWriter", "BagError", "BagInfo", "read_info", "iter_messages", "chunk_sizes", "read_parameters",
           "read_counts", "recover", "check_metadata", "bytes_needed", "mcap_path", "INFINITE_DURATION",
           "PARAMETERS_RECORD", "COUNTS_RECORD"]

ROSBAG2_VERSION = 9
#: rmw's RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}
#: MCAP metadata record names: the nodes' parameters at the start of the run.
PARAMETERS_RECORD = "heli_parameters"
#: ... and the recorder's own count at the end: per topic "published recorded" (heli_nodekit.counts).
COUNTS_RECORD = "heli_recording"
MCAP_MAGIC = b"\x89MCAP0\r\n"
DEFAULT_CHUNK_SIZE = 1024 * 768  # rosbag2's (mcap cpp DefaultChunkSize)
#: Bag bytes per second of plant time at 500 Hz with every topic, zstd (a 10 s lockstep run: 1.68 MB);
#: the recorder's disk-space check asks for twice this, scaled by the rate.
BYTES_PER_PLANT_SECOND = 170_000


def bytes_needed(seconds: float, rate_hz: float = 500.0, compression: str = "zstd") -> int:
    """Free space a recording of ``seconds`` of plant time should find: twice the measured size, plus 16 MiB."""
    per_s = BYTES_PER_PLANT_SECOND * rate_hz / 500.0 * (1.0 if compression == "zstd" else 4.0)
    return int(2 * per_s * seconds) + 16 * 1024 * 1024


class BagError(RuntimeError):
    """A bag that cannot be written or read as asked."""


# -- writing ---------------------------------------------------------------------------------
def mcap_path(bag_dir: Path) -> Path:
    return bag_dir / f"{bag_dir.name}_0.mcap"


@dataclass
class _Topic:
    name: str
    type: str
    qos: list[dict]
    hash: str
    channel: int
    count: int = 0


@dataclass
class BagWriter:
    """Writes one rosbag2 bag directory.  ``open`` refuses a directory that already holds files."""

    bag_dir: Path
    compression: str = "zstd"  # zstd | lz4 | none
    chunk_size: int = DEFAULT_CHUNK_SIZE
    ros_distro: str = field(default_factory=lambda: os.environ.get("ROS_DISTRO", "jazzy"))
    topics: dict[str, _Topic] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    custom_data: dict[str, str] = field(default_factory=dict)

    def __post_init__(self):
        self.bag_dir = Path(self.bag_dir)
        if self.compression not in COMPRESSIONS:
            raise BagError(f"compression must be one of {', '.join(COMPRESSIONS)}, got {self.compression!r}")
        if self.bag_dir.exists() and any(self.bag_dir.iterdir()):
            raise BagError(f"{self.bag_dir} exists and is not empty: give a new directory")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self.path = mcap_path(self.bag_dir)
        self._file = open(self.path, "wb")
        self._mcap = ChunkedWriter(self._file, chunk_size=self.chunk_size, compression=self.compression)
        self._mcap.start(profile="ros2", library="heli_bag")
        self._schemas: dict[str, int] = {}
        self._closed = False

    def add_topic(self, name: str, type_name: str, qos: list[dict]) -> _Topic:
        """Register a topic (schema once per type); returns the handle for :meth:`write`."""
        if name in self.topics:
            return self.topics[name]
        try:
            text, h = message_definition(type_name), type_hash(type_name)
        except SchemaError as e:
            raise BagError(str(e)) from e
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(type_name, "ros2msg", text.encode())
        channel = self._mcap.register_channel(name, "cdr", self._schemas[type_name],
                                              {"offered_qos_profiles": qos_yaml(qos), "topic_type_hash": h})
        self.topics[name] = _Topic(name, type_name, qos, h, channel)
        return self.topics[name]

    def write(self, topic: _Topic, log_ns: int, publish_ns: int, data: bytes) -> None:
        """Add one message (may write a finished chunk: an ``OSError`` — disk full, directory gone,
        permission — then comes from here or from :meth:`flush`; what was flushed before is intact)."""
        self._mcap.add_message(topic.channel, log_ns, data, publish_ns)
        topic.count += 1
        if self.start_ns is None or log_ns < self.start_ns:
            self.start_ns = log_ns
        if self.end_ns is None or log_ns > self.end_ns:
            self.end_ns = log_ns

    def add_metadata(self, name: str, values: dict[str, str]) -> None:
        self._mcap.add_metadata(name, {k: str(v) for k, v in values.items()})

    def flush(self) -> None:
        """End the chunk in progress and push it to the OS: a SIGKILL after this loses nothing before."""
        self._mcap.flush()

    def metadata(self) -> dict:
        """The BagMetadata (version 9) of what was written so far."""
        return bag_metadata(self.path.name, [(t.name, t.type, t.qos, t.hash, t.count) for t in self.topics.values()],
                            self.start_ns or 0, (self.end_ns or 0) - (self.start_ns or 0), self.custom_data,
                            self.ros_distro)

    def abandon(self) -> None:
        """After an I/O error: close the file as it is (no summary: ``bag recover`` rebuilds one)."""
        self._closed = True
        try:
            self._file.close()
        except OSError:
            pass  # the unflushed tail is lost; every flushed chunk is on disk

    def close(self) -> None:
        """Write the ``rosbag2`` record, the summary and ``metadata.yaml``; idempotent."""
        if self._closed:
            return
        self._closed = True
        meta = self.metadata()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
        self._mcap.finish()
        self._file.close()
        write_metadata_yaml(self.bag_dir, meta)


def bag_metadata(file_name: str, topics: list[tuple], start_ns: int, duration_ns: int,
                 custom_data: dict[str, str], ros_distro: str) -> dict:
    """BagMetadata fields (rosbag2_storage/bag_metadata.hpp) for a single-file bag.
    ``topics``: (name, type, qos dicts, type hash, message count)."""
    total = sum(t[4] for t in topics)
    return {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": name, "type": typ, "serialization_format": "cdr",
                                "offered_qos_profiles": qos, "type_description_hash": h},
             "message_count": n} for name, typ, qos, h, n in topics],
        "compression_format": "",  # compression lives in the MCAP chunks (like rosbag2's zstd presets)
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                   "duration": {"nanoseconds": int(duration_ns)}, "message_count": total}],
        "custom_data": dict(custom_data) or None,
        "ros_distro": ros_distro,
    }


def write_metadata_yaml(bag_dir: Path, meta: dict) -> Path:
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": meta}, sort_keys=False))
    tmp.replace(path)
    return path


# -- reading ---------------------------------------------------------------------------------
def _metadata_file(bag: Path) -> Path | None:
    """The .mcap file metadata.yaml names, or None if metadata.yaml is missing, broken or names none."""
    try:
        info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        path = bag / info["relative_file_paths"][0]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, IndexError, TypeError):
        return None
    return path if path.is_file() else None


def _resolve(bag: Path) -> Path:
    """The .mcap file of a bag directory (from metadata.yaml when it is sound, else the directory's
    only .mcap) or a bare .mcap."""
    bag = Path(bag)
    if bag.is_file():
        return bag
    if not bag.is_dir():
        raise BagError(f"{bag}: no such bag (a directory with metadata.yaml and a .mcap file, or a .mcap file)")
    path = _metadata_file(bag)
    if path is not None:
        return path
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{bag}: no readable metadata.yaml and " + ("no .mcap file" if not files else
                       f"{len(files)} .mcap files: name the one to read"))
    return files[0]


def check_metadata(bag: Path) -> str:
    """A bag directory whose metadata.yaml is missing or broken but whose MCAP summary is intact gets
    a new metadata.yaml built from that summary (as ``ros2 bag reindex`` does); returns what was done
    ("" if nothing needed doing)."""
    bag = Path(bag)
    if not bag.is_dir() or _metadata_file(bag) is not None:
        return ""
    info = read_info(bag)  # BagError if the .mcap itself is unreadable or has no summary
    topics = [(t["name"], t["type"], yaml.safe_load(t["qos"] or "[]") or [], t["type_hash"], t["count"])
              for t in info.topics]
    meta = bag_metadata(info.path.name, topics, info.start_ns, info.end_ns - info.start_ns, {},
                        os.environ.get("ROS_DISTRO", "jazzy"))
    broken = (bag / "metadata.yaml").exists()
    if broken:
        (bag / "metadata.yaml").replace(bag / "metadata.yaml.broken")
    write_metadata_yaml(bag, meta)
    return (f"metadata.yaml was {'unreadable (kept as metadata.yaml.broken)' if broken else 'missing'}: rebuilt "
            f"from the summary of {info.path.name}")


@dataclass
class BagInfo:
    path: Path
    topics: list[dict]  # name, type, count, qos (YAML text)
    start_ns: int
    end_ns: int
    message_count: int
    metadata: dict[str, dict[str, str]]  # MCAP metadata records by name (last one wins)
    has_summary: bool
    compression: str


def read_info(bag: Path) -> BagInfo:
    """Topics, types, counts and times from the MCAP summary (what ``ros2 bag info`` shows)."""
    path = _resolve(bag)
    _check_magic(path)
    try:
        return _read_info(path, bag)
    except (McapError, struct.error, ValueError, KeyError, EOFError) as e:
        raise BagError(f"{path}: not a readable MCAP file ({e.__class__.__name__}: {e})") from None


def _check_magic(path: Path) -> None:
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as e:
        raise BagError(f"{path}: cannot be read ({e.strerror})") from None
    if head != MCAP_MAGIC:
        raise BagError(f"{path}: not an MCAP file" + (" (empty)" if not head else f" (it starts with {head!r})"))


def _read_info(path: Path, bag: Path) -> BagInfo:
    with open(path, "rb") as f:
        f.seek(max(path.stat().st_size - len(MCAP_MAGIC), 0))
        closed = f.read() == MCAP_MAGIC
        f.seek(0)
        reader = make_reader(f)
        header = reader.get_header()
        if header.profile != "ros2":
            raise BagError(f"{path}: not a ROS 2 bag (MCAP profile {header.profile!r}, written by "
                           f"{header.library!r}); this tool reads rosbag2 bags")
        summary = reader.get_summary() if closed else None
        if summary is None or summary.statistics is None:
            raise BagError(f"{path} has no summary: its recorder did not close it (killed?); "
                           f"`heli bag recover {bag}` rebuilds it from every flushed chunk")
        stats = summary.statistics
        topics = []
        for cid, ch in sorted(summary.channels.items()):
            topics.append({"name": ch.topic, "type": summary.schemas[ch.schema_id].name,
                           "count": stats.channel_message_counts.get(cid, 0),
                           "qos": ch.metadata.get("offered_qos_profiles", ""),
                           "type_hash": ch.metadata.get("topic_type_hash", "")})
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        compression = sorted({ci.compression or "none" for ci in summary.chunk_indexes}) or ["none"]
    return BagInfo(path, topics, stats.message_start_time, stats.message_end_time, stats.message_count, metadata,
                   True, ",".join(compression))


def iter_messages(bag: Path, topics=None) -> Iterator[tuple[str, int, int, bytes]]:
    """``(topic, log_time_ns, publish_time_ns, cdr_bytes)`` in log-time order."""
    path = _resolve(bag)
    _check_magic(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        try:
            for _schema, channel, msg in reader.iter_messages(topics=list(topics) if topics else None,
                                                              log_time_order=True):
                yield channel.topic, msg.log_time, msg.publish_time, msg.data
        except (McapError, struct.error, ValueError, KeyError, EOFError) as e:
            raise BagError(f"{path}: not a readable MCAP file ({e.__class__.__name__}: {e})") from None


def chunk_sizes(bag: Path) -> list[tuple[int, int]]:
    """``(log time of its first message ns, bytes on disk)`` of every chunk, from the summary."""
    path = _resolve(bag)
    _check_magic(path)
    with open(path, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, struct.error, ValueError, KeyError, EOFError) as e:
            raise BagError(f"{path}: not a readable MCAP file ({e.__class__.__name__}: {e})") from None
    if summary is None:
        raise BagError(f"{path}: no summary (the recorder was killed? heli bag recover)")
    return [(c.message_start_time, c.chunk_length) for c in summary.chunk_indexes]


def read_parameters(bag: Path) -> dict[str, dict]:
    """The nodes' parameters recorded at the start of the run: ``{node: {name: value}}``."""
    out = {}
    for name, values in read_info(bag).metadata.items():
        if name.startswith(PARAMETERS_RECORD + "/"):
            out[name.split("/", 1)[1]] = {k: yaml.safe_load(v) for k, v in values.items()}
    return out


def read_counts(bag: Path) -> dict[str, tuple[int, int]] | None:
    """The recorder's ``{topic: (published, recorded)}`` (None: a bag without that record)."""
    record = read_info(bag).metadata.get(COUNTS_RECORD)
    if record is None:
        return None
    out = {}
    for topic, text in record.items():
        published, recorded = (int(v) for v in text.split())
        out[topic] = (published, recorded)
    return out


def recover(bag: Path) -> tuple[Path, int]:
    """Rewrite a bag whose recorder was killed: every record up to the last complete chunk is
    copied into a fresh file with summary, and (for a bag directory) ``metadata.yaml`` is rebuilt.
    Returns (file, messages).

    The original .mcap is kept as ``<name>_0.mcap.orig``."""
    path = _resolve(bag)
    _check_magic(path)
    bag_dir = path.parent
    orig = path.with_name(path.name + ".orig")
    if orig.exists():
        raise BagError(f"{orig} exists: this bag was recovered already")
    path.rename(orig)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    metadata: list[Metadata] = []
    messages: list[Message] = []
    with open(orig, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metadata.append(record)
        except (McapError, struct.error):
            pass  # the truncated tail (an unfinished chunk) ends the copy
    tmp = path.with_suffix(".tmp")
    counts: dict[int, int] = {}
    with open(tmp, "wb") as out:
        w = ChunkedWriter(out)
        w.start(profile="ros2", library="heli_bag recover")
        sid = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in schemas.values()}
        cid = {c.id: w.register_channel(c.topic, c.message_encoding, sid.get(c.schema_id, 0), dict(c.metadata))
               for c in channels.values()}
        for m in sorted(messages, key=lambda m: m.log_time):
            w.add_message(cid[m.channel_id], m.log_time, m.data, m.publish_time)
            counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
        for md in metadata:
            if md.name != "rosbag2":
                w.add_metadata(md.name, dict(md.metadata))
        start = min((m.log_time for m in messages), default=0)
        end = max((m.log_time for m in messages), default=0)
        topics = []
        for c in channels.values():
            qos = yaml.safe_load(c.metadata.get("offered_qos_profiles", "[]")) or []
            topics.append((c.topic, schemas[c.schema_id].name if c.schema_id in schemas else "", qos,
                           c.metadata.get("topic_type_hash", ""), counts.get(c.id, 0)))
        custom = {}
        meta = bag_metadata(path.name, topics, start, end - start, custom, os.environ.get("ROS_DISTRO", "jazzy"))
        w.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(meta, sort_keys=False)})
        w.finish()
    tmp.replace(path)
    if Path(bag).is_dir():
        write_metadata_yaml(bag_dir, meta)
    return path, len(messages)
