"""A ROS 2 profile MCAP writer (ROS-free), laid out as rosbag2's MCAP storage plugin writes it.

- Header profile ``ros2``.
- One schema per type: name ``pkg/msg/Type``, encoding ``ros2msg``, data the complete
  definition (:func:`haql_ros.msgdefs.full_definition`).
- One channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (rosbag2
  YAML) and ``topic_type_hash`` (``RIHS01_...``).
- Messages with log time (receive time), publish time (source timestamp) and sequence number.
- Chunked, zstd compressed, with message indexes, summary, statistics and a ``rosbag2``
  metadata record (``serialized_metadata``) at close.

Crash safety: every finished chunk is handed to the OS as soon as it is written (the stream
flushes on every write), so a SIGKILL loses only the open chunk; :meth:`flush` closes the open
chunk early (the recorder does so every ``flush_period``). :mod:`haql_ros.bag_recover` turns such
a cut-off file back into a complete one.

Never overwrite, never a half-file under the final name: the writer refuses an existing ``path`` (unless
``overwrite``), writes to ``<path>.<pid>.part`` in the same directory and gives it the final name only on a
clean :meth:`close` (a hard link, which fails if another writer took the name meanwhile, so two writers can
never interleave or replace each other). After a crash the ``.part`` file stays for ``haql-bag-recover``.
"""

from __future__ import annotations

import errno
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional, Union

import yaml
from mcap.writer import CompressionType, Writer

from haql_ros.msgdefs import full_definition

LIBRARY = "haql_ros recorder (ROS 2 MCAP profile, as rosbag2_storage_mcap)"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: mcap's C++ default chunk size, used by rosbag2's MCAP storage plugin.
DEFAULT_CHUNK_SIZE = 768 * 1024


def partial_path(path: Union[str, Path], pid: Optional[int] = None) -> Path:
    """The temporary name a writer records ``path`` under: ``<path>.<pid>.part`` in the same directory."""
    path = Path(path)
    return path.with_name(f"{path.name}.{os.getpid() if pid is None else pid}.part")


def final_path(part: Union[str, Path]) -> Optional[Path]:
    """The final name of a ``.part`` file written by this module (None for any other name)."""
    part = Path(part)
    pieces = part.name.split(".")
    if len(pieces) >= 3 and pieces[-1] == "part" and pieces[-2].isdigit():
        return part.with_name(".".join(pieces[:-2]))
    return None


class _FlushingFile(io.BufferedWriter):
    """A buffered file whose every ``write`` reaches the OS (the mcap writer writes whole records)."""

    def write(self, data) -> int:  # type: ignore[override]
        n = super().write(data)
        super().flush()
        return n


@dataclass
class TopicRecord:
    """Bookkeeping of one recorded topic."""

    name: str
    type: str
    channel_id: int
    offered_qos_profiles: str
    type_hash: str
    message_count: int = 0


class Ros2McapWriter:
    """Write ROS 2 CDR messages to an MCAP file in the ``ros2`` profile.

    Args:
        path: output file (parent directories are created).
        chunk_size: uncompressed bytes per chunk before it is compressed and written.
        compression: ``"zstd"`` (default, as rosbag2's presets), ``"lz4"`` or ``"none"``.
        overwrite: replace an existing ``path`` at close (default: refuse it).

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
    """

    def __init__(
        self,
        path: Union[str, Path],
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "zstd",
        overwrite: bool = False,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, got {compression!r}")
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        self.path = Path(path)
        self.overwrite = overwrite
        if self.path.exists() and not overwrite:
            raise FileExistsError(errno.EEXIST, "exists (pass overwrite to replace it)", str(self.path))
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.part = partial_path(self.path)
        self._stream = _FlushingFile(io.FileIO(self.part, "x"))
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._writer.start(profile="ros2", library=LIBRARY)
        self._schemas: Dict[str, int] = {}
        self.topics: Dict[str, TopicRecord] = {}
        self.message_count = 0
        self.start_time: Optional[int] = None
        self.end_time: Optional[int] = None
        self._closed = False

    def add_topic(
        self, topic: str, type_name: str, offered_qos_profiles: str = "[]", type_hash: str = ""
    ) -> TopicRecord:
        """Register a topic (its schema on first use of the type) and return its record.

        Raises:
            haql_ros.msgdefs.DefinitionNotFound: no definition files for ``type_name``.
        """
        if topic in self.topics:
            return self.topics[topic]
        if type_name not in self._schemas:
            encoding, text = full_definition(type_name)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=encoding, data=text.encode("utf-8")
            )
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": offered_qos_profiles, "topic_type_hash": type_hash},
        )
        record = TopicRecord(topic, type_name, channel_id, offered_qos_profiles, type_hash)
        self.topics[topic] = record
        return record

    def write(self, record: TopicRecord, data: bytes, log_time: int, publish_time: int, sequence: int = 0) -> None:
        """Append one serialized (CDR) message; times in nanoseconds."""
        self._writer.add_message(
            channel_id=record.channel_id, log_time=log_time, data=data, publish_time=publish_time, sequence=sequence
        )
        record.message_count += 1
        self.message_count += 1
        if self.start_time is None or log_time < self.start_time:
            self.start_time = log_time
        if self.end_time is None or log_time > self.end_time:
            self.end_time = log_time

    def flush(self) -> None:
        """Write the open chunk now (no-op without messages) and hand everything to the OS."""
        if not self._closed:
            self._writer.flush()

    def bag_metadata_yaml(self) -> str:
        """The ``rosbag2`` metadata record text (rosbag2 BagMetadata, version 9)."""
        start = self.start_time or 0
        duration = (self.end_time or start) - start
        topics = [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.offered_qos_profiles,
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in self.topics.values()
        ]
        info = {
            "rosbag2_bagfile_information": {
                "version": 9,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": self.message_count,
                "topics_with_message_count": topics,
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self.path.name],
                "files": [
                    {
                        "path": self.path.name,
                        "starting_time": {"nanoseconds_since_epoch": start},
                        "duration": {"nanoseconds": duration},
                        "message_count": self.message_count,
                    }
                ],
                "custom_data": {},
                "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
            }
        }
        return yaml.safe_dump(info, sort_keys=False)

    def close(self) -> None:
        """Write the last chunk, the ``rosbag2`` metadata, summary and footer; give the file its final name.

        Raises:
            FileExistsError: another writer created ``path`` meanwhile; the complete recording stays under
                :attr:`part` (the message names both).
        """
        if self._closed:
            return
        self._writer.add_metadata("rosbag2", {"serialized_metadata": self.bag_metadata_yaml()})
        self._writer.finish()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._closed = True
        if self.overwrite:
            os.replace(self.part, self.path)
            return
        try:
            os.link(self.part, self.path)  # atomic and never replaces: fails if the name was taken meanwhile
        except FileExistsError:
            raise FileExistsError(
                errno.EEXIST, f"appeared while recording; the recording is kept as {self.part}", str(self.path)
            ) from None
        except OSError:  # a file system without hard links: rename if the name is still free
            if self.path.exists():
                raise
            os.replace(self.part, self.path)
            return
        os.unlink(self.part)
