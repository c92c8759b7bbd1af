"""Rebuild a complete MCAP from a recording cut off by a hard kill (``haql-bag-recover``).

A recorder killed with SIGKILL leaves a file without summary and footer whose last record may
be cut in the middle. Every chunk written before the kill is intact (the writer hands each
finished chunk to the OS at once). This module reads the file record by record, keeps every
schema, channel, metadata record and every message of every complete chunk (CRC checked),
stops at the first truncated or corrupt record, and writes a new file with summary and index.

Usage: ``haql-bag-recover INPUT [OUTPUT.mcap]``. The default output of a recorder's temporary file
``run.mcap.<pid>.part`` is ``run.mcap``; of any other ``INPUT.mcap`` it is ``INPUT.recovered.mcap``. An existing
output is refused unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from haql_core.cli_errors import cli_main
from mcap.writer import CompressionType, Writer

from haql_ros.mcap_writer import final_path


@dataclass
class RecoveredBag:
    """What :func:`read_intact` found in a (possibly truncated) MCAP file."""

    header: Optional[Header] = None
    schemas: Dict[int, Schema] = field(default_factory=dict)
    channels: Dict[int, Channel] = field(default_factory=dict)
    messages: List[Message] = field(default_factory=list)
    metadata: List[Metadata] = field(default_factory=list)
    chunks: int = 0
    complete: bool = False
    stopped_reason: str = ""


def read_intact(path: Path) -> RecoveredBag:
    """Read every intact record of ``path`` up to the first truncated/corrupt one."""
    bag = RecoveredBag()
    with open(path, "rb") as fh:
        reader = StreamReader(fh, emit_chunks=True)
        try:
            for record in reader.records:
                records = [record]
                if isinstance(record, Chunk):
                    records = breakup_chunk(record, validate_crc=True)
                    bag.chunks += 1
                for r in records:
                    if isinstance(r, Header):
                        bag.header = r
                    elif isinstance(r, Schema):
                        bag.schemas.setdefault(r.id, r)
                    elif isinstance(r, Channel):
                        bag.channels.setdefault(r.id, r)
                    elif isinstance(r, Message):
                        bag.messages.append(r)
                    elif isinstance(r, Metadata):
                        bag.metadata.append(r)
            bag.complete = True
        except Exception as exc:  # noqa: BLE001 - EndOfFile, CRC, decompression: stop at the tail
            bag.stopped_reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    if bag.header is None:
        raise ValueError(f"{path}: not an MCAP file or no intact header")
    return bag


def recover(src: Path, dst: Path) -> RecoveredBag:
    """Write the intact content of ``src`` as a complete MCAP file ``dst``; return what was kept."""
    bag = read_intact(src)
    tmp = dst.with_name(dst.name + ".recovering")
    writer = Writer(str(tmp), compression=CompressionType.ZSTD)
    writer.start(profile=bag.header.profile, library=bag.header.library)
    schema_ids = {old: writer.register_schema(s.name, s.encoding, s.data) for old, s in bag.schemas.items()}
    channel_ids = {}
    for old, ch in bag.channels.items():
        channel_ids[old] = writer.register_channel(
            topic=ch.topic,
            message_encoding=ch.message_encoding,
            schema_id=schema_ids.get(ch.schema_id, 0),
            metadata=dict(ch.metadata),
        )
    kept = 0
    for m in bag.messages:
        if m.channel_id in channel_ids:
            writer.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
            kept += 1
    for md in bag.metadata:
        writer.add_metadata(md.name, dict(md.metadata))
    writer.finish()
    os.replace(tmp, dst)
    return bag


def default_output(src: Path) -> Path:
    """``run.mcap`` for a recorder's ``run.mcap.<pid>.part``, else ``<src>.recovered.mcap``."""
    final = final_path(src)
    if final is not None and not final.exists():
        return final
    return src.with_suffix(".recovered.mcap")


@cli_main("haql-bag-recover")
def main(argv: Optional[List[str]] = None) -> int:
    """Console entry point ``haql-bag-recover``."""
    parser = argparse.ArgumentParser(prog="haql-bag-recover", description=__doc__.splitlines()[0])
    parser.add_argument("input", type=Path)
    parser.add_argument("output", type=Path, nargs="?")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output")
    args = parser.parse_args(argv)
    src: Path = args.input
    dst: Path = args.output or default_output(src)
    if not src.is_file():
        print(f"haql-bag-recover: error: {src}: no such file", file=sys.stderr)
        return 2
    if dst.exists() and not args.overwrite:
        print(f"haql-bag-recover: error: {dst} exists; choose another OUTPUT or pass --overwrite", file=sys.stderr)
        return 2
    try:
        bag = recover(src, dst)
    except ValueError as exc:
        print(f"haql-bag-recover: error: {exc}", file=sys.stderr)
        return 2
    state = "file was complete" if bag.complete else f"stopped at the cut-off tail ({bag.stopped_reason})"
    print(
        f"{src}: {len(bag.messages)} messages on {len(bag.channels)} channels in {bag.chunks} intact "
        f"chunks; {state}; wrote {dst}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
