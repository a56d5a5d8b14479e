"""Reading chaindyn's MCAP logs back as numpy arrays."""

from dataclasses import dataclass, field
from os import PathLike
from typing import Dict, Optional, Union

import numpy as np

from ._chaindyn import _read_log


@dataclass
class Log:
    """The channels of a log.

    ``channels[topic][field]`` is a float64 array of shape ``(K,)`` or ``(K, width)`` with one
    row per message: ``log_time`` (s, the simulated time), ``{x, y, z[, w]}`` objects as
    vectors (``force`` → ``(K, 3)``, ``pose.orientation`` → ``(K, 4)``), number lists as rows
    (``position`` → ``(K, N)``), and ``/tf``'s transforms keyed by frame
    (``transforms.arm1/panda_link3.translation``). ``schemas[topic]`` names each topic's
    schema; ``metadata["chaindyn"]`` holds the scenario text, version and git revision.

    ``recovered`` is ``None`` for a finished log. For an unfinished one (the ``.partial`` of a
    run that was killed, or whose disk filled up: no summary, index or footer) it says why the
    reading stopped; the channels then hold every message of the file's complete chunks.
    """

    channels: Dict[str, Dict[str, np.ndarray]]
    schemas: Dict[str, str] = field(default_factory=dict)
    metadata: Dict[str, Dict[str, str]] = field(default_factory=dict)
    recovered: Optional[str] = None

    def __getitem__(self, topic: str) -> Dict[str, np.ndarray]:
        return self.channels[topic]

    def __contains__(self, topic: str) -> bool:
        return topic in self.channels

    @property
    def topics(self):
        return sorted(self.channels)


def read_log(path: Union[str, "PathLike[str]"]) -> Log:
    """Read an MCAP log written by ``chaindyn simulate``, finished or not: an unfinished
    ``run.mcap.partial`` is read front to back up to its last complete chunk, with
    ``Log.recovered`` saying so (``chaindyn recover`` turns it into a finished file). Raises
    ``ValueError`` for a file that is missing or not an MCAP log."""
    channels, schemas, metadata, recovered = _read_log(str(path))
    return Log(channels, schemas, metadata, recovered)
