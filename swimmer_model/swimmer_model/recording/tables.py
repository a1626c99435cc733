"""A recording as pandas tables, for notebooks: one DataFrame per topic.

    from swimmer_model.recording.tables import topic_frame
    states = topic_frame('run/session.mcap', '/swimmer/state')
    states['body_pose.x'].plot()

Each row is a message; the index t_s is its log time in seconds from the recording's first
message (of any topic, so the tables of one recording share their time axis); the columns
are log_time_ns and publish_time_ns (integer ns, as recorded), then every leaf field
flattened as reader.read_topics names them (body_pose.x, joint_angles[0], links[2].yaw).

Pure: pandas over the reader.
"""

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from swimmer_model.recording.reader import Columns, Recording, read_topics
from swimmer_model.units import NS_PER_S

INDEX = 't_s'
TIMES = {'log_time': 'log_time_ns', 'publish_time': 'publish_time_ns'}  # the columns' units


def topic_frames(
    recording: str | Path | Recording, topics: Sequence[str] | None = None
) -> dict[str, pd.DataFrame]:
    """A DataFrame per topic (topics None: every topic with a ros2msg schema)."""
    if not isinstance(recording, Recording):
        recording = Recording(recording)
    start = recording.start_time()
    return {
        topic: _frame(columns, start) for topic, columns in read_topics(recording, topics).items()
    }


def topic_frame(recording: str | Path | Recording, topic: str) -> pd.DataFrame:
    """The DataFrame of one topic (no rows if it has no messages); RecordingError if it is
    absent or has no ros2msg schema."""
    frame = topic_frames(recording, [topic]).get(topic)
    if frame is None:
        return pd.DataFrame(columns=list(TIMES.values()), index=pd.Index([], name=INDEX))
    return frame


def _frame(columns: Columns, start: int) -> pd.DataFrame:
    frame = pd.DataFrame({TIMES.get(name, name): values for name, values in columns.items()})
    frame.index = pd.Index((columns['log_time'] - start) / NS_PER_S, name=INDEX)
    return frame.astype({name: np.int64 for name in TIMES.values()})
