#!/usr/bin/env python3
"""Checks an MCAP file with the official Python `mcap` reader (python3 -m pip install mcap).

Prints {topic: message count} as JSON on stdout and exits 1, with the reason on stderr, when the
file is unreadable, unfinished (no footer; allowed with --allow-unfinished, then the messages of
all complete chunks are counted) or a count differs from an --expect TOPIC=COUNT.
"""

import argparse
import io
import json
import sys
from collections import Counter


def fail(message):
    print(f"mcap_check: {message}", file=sys.stderr)
    sys.exit(1)


try:
    from mcap.exceptions import EndOfFile
    from mcap.reader import make_reader
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader
except ImportError as err:
    fail(f"the Python mcap package is missing ({err}): python3 -m pip install mcap")


def read_finished(path):
    """Counts through the summary and chunk indexes; None when the file has no summary."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            return None
        counts = Counter(channel.topic for _, channel, _ in reader.iter_messages())
        stats = summary.statistics
        if stats is not None:
            by_topic = Counter()
            for channel_id, n in stats.channel_message_counts.items():
                by_topic[summary.channels[channel_id].topic] += n
            if by_topic != counts:
                fail(f"{path}: statistics {dict(by_topic)} differ from messages {dict(counts)}")
        return counts


def complete_prefix(data):
    """Length of the part of `data` made of whole top-level records (after the 8-byte magic)."""
    end = 8
    while end + 9 <= len(data):
        length = int.from_bytes(data[end + 1 : end + 9], "little")
        if end + 9 + length > len(data):
            break  # a record cut off by a crash
        end += 9 + length
    return min(end, len(data))


def read_linear(path):
    """Counts by reading the whole records in order, as StreamReader does for an unfinished file.

    StreamReader itself reads the complete chunks of an unfinished file but then fails: with
    EndOfFile on a file cut between records, with struct.error or a decompression error on a
    record cut in the middle. So it is given only the whole records, and must end at their end.
    """
    with open(path, "rb") as f:
        data = f.read()
    whole = data[: complete_prefix(data)]
    if len(whole) < len(data):
        cut = len(data) - len(whole)
        print(f"mcap_check: {path}: ignoring a cut-off last record ({cut} bytes)", file=sys.stderr)
    channels = {}
    counts = Counter()
    try:
        for record in StreamReader(io.BytesIO(whole)).records:
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                if record.channel_id not in channels:
                    fail(f"{path}: message on unknown channel {record.channel_id}")
                counts[channels[record.channel_id]] += 1
    except EndOfFile:
        pass  # no footer: the reader wanted a record after the last whole one
    return counts


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("file")
    parser.add_argument("--expect", action="append", default=[], metavar="TOPIC=COUNT")
    parser.add_argument("--allow-unfinished", action="store_true")
    args = parser.parse_args()
    expected = {}
    for item in args.expect:
        topic, sep, count = item.rpartition("=")
        if not sep or not topic or not count.isdigit():
            parser.error(f"--expect takes TOPIC=COUNT, got {item!r}")
        expected[topic] = int(count)

    try:
        counts = read_finished(args.file)
    except Exception as err:  # noqa: BLE001 - whatever the indexed reader fails on
        counts = None
        reason = f"{type(err).__name__}: {err}"
    else:
        reason = "no summary section"
    if counts is None:
        if not args.allow_unfinished:
            fail(f"{args.file}: not a finished MCAP file ({reason}); see --allow-unfinished")
        try:
            counts = read_linear(args.file)
        except Exception as err:  # noqa: BLE001 - any failure on whole records means unreadable
            fail(f"{args.file}: unreadable: {type(err).__name__}: {err}")
        print(f"mcap_check: {args.file}: unfinished ({reason}), read linearly", file=sys.stderr)

    print(json.dumps(dict(counts), sort_keys=True))
    wrong = {t: (n, counts.get(t, 0)) for t, n in expected.items() if counts.get(t, 0) != n}
    if wrong:
        fail(
            f"{args.file}: "
            + ", ".join(f"{t}: expected {n} messages, found {got}" for t, (n, got) in wrong.items())
        )


if __name__ == "__main__":
    main()
