"""Reading chaindyn's MCAP logs back as numpy arrays."""

from dataclasses import dataclass, field
from os import PathLike
from typing import Dict, Iterator, List, Optional, Union

import numpy as np

from ._chaindyn import _read_log


@dataclass(repr=False)
class Log:
    """The channels of a log.

    ``channels[topic][field]`` is an array of shape ``(K,)`` or ``(K, width)`` with one row
    per message, for every field of the topic's messages (docs/logs.md lists them):
    numbers as float64 — ``log_time`` (s, the simulated time), ``{x, y, z[, w]}`` objects as
    vectors (``force`` → ``(K, 3)``, ``pose.orientation`` → ``(K, 4)``), number lists as rows
    (``position`` → ``(K, N)``), booleans as 0/1 — and strings as numpy string arrays
    (``<U…``: ``frame_id`` → ``(K,)``, a joint state's ``name`` → ``(K, N)``, a grasp's
    ``binding`` and ``contact``), or as object arrays of ``str`` when their lengths differ so
    much that a fixed width would take more than four times the text. ``/tf``'s transforms
    are keyed by frame (``transforms.arm1/panda_link3.translation``). A field keeps the kind
    and width of its first message; messages where they differ are skipped for that field.
    ``schemas[topic]`` names each topic's schema; ``metadata["chaindyn"]`` holds the scenario
    text, version and git revision.

    ``recovered`` is ``None`` for a finished log (its summary and footer agree with its data).
    For an unfinished one (the ``.partial`` of a run that was killed, or whose disk filled up:
    no summary, index or footer) or a damaged one (bytes changed or cut, a compression bomb)
    it says where and why the reading stopped; the channels then hold every message of the
    file's complete chunks before that point.

    A ``Log`` reads like a mapping of topics: ``log.topics`` / ``log.keys()`` (sorted),
    ``log["/internal_wrench"]`` (a dict of fields), ``"/limits" in log``, ``len(log)``, and
    ``iter(log)``; ``log.messages(topic)`` is a topic's message count. Its ``repr`` lists the
    topics with their message counts and fields, not the data.
    """

    channels: Dict[str, Dict[str, np.ndarray]]
    schemas: Dict[str, str] = field(default_factory=dict)
    metadata: Dict[str, Dict[str, str]] = field(default_factory=dict)
    recovered: Optional[str] = None

    def __getitem__(self, topic: str) -> Dict[str, np.ndarray]:
        try:
            return self.channels[topic]
        except KeyError:
            raise KeyError(f"{topic!r}: the log has no such topic; it has {', '.join(self.topics)}") from None

    def __contains__(self, topic: object) -> bool:
        return topic in self.channels

    def __iter__(self) -> Iterator[str]:
        return iter(self.topics)

    def __len__(self) -> int:
        return len(self.channels)

    @property
    def topics(self) -> List[str]:
        """The topics, sorted."""
        return sorted(self.channels)

    def keys(self) -> List[str]:
        """The topics, sorted (as ``topics``)."""
        return self.topics

    def messages(self, topic: str) -> int:
        """How many messages ``topic`` has (the length of its ``log_time``)."""
        fields = self[topic]
        t = fields.get("log_time")
        if t is not None:
            return int(np.shape(t)[0])
        return int(min((np.shape(v)[0] for v in fields.values()), default=0))

    def __repr__(self) -> str:
        lines = [f"Log({len(self.channels)} topics" + (f", recovered: {self.recovered}" if self.recovered else "") + ")"]
        for topic in self.topics:
            names = [k for k in self.channels[topic] if k != "log_time"]
            shown = ", ".join(names[:6]) + (f", … ({len(names)} fields)" if len(names) > 6 else "")
            n = self.messages(topic)
            lines.append(f"  {topic}: {n} message{'' if n == 1 else 's'} [{shown}]")
        return "\n".join(lines)


def read_log(path: Union[str, "PathLike[str]"]) -> Log:
    """Read an MCAP log written by ``chaindyn simulate``, finished or not: an unfinished
    ``run.mcap.partial`` is read front to back up to its last complete chunk, with
    ``Log.recovered`` saying so (``chaindyn recover`` turns it into a finished file); a damaged
    file likewise up to the damage. The file is streamed: memory is that of the rows read and
    one chunk (strings take their own length and 8 bytes each, within the file's reading
    budget). Raises ``ValueError`` for a file that is missing or not an MCAP log, and
    ``MemoryError`` for columns that numpy cannot allocate."""
    channels, schemas, metadata, recovered = _read_log(str(path))
    return Log(channels, schemas, metadata, recovered)
