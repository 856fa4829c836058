"""The on-disk contract in one place: LeRobot v3.0 paths, feature keys and their arrow types.

Every other module (writer, reader, validation, exports) takes names and types from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import pyarrow as pa

from lanro.env.language import INSTRUCTION_LENGTH

CODEBASE_VERSION = "v3.0"
LANRO_FORMAT_VERSION = 3  # 2: per-episode method and source_episode, relabel columns; 3: file hashes, seal
HASHED_FORMAT_VERSION = 3  # from this version meta/lanro.json records every file's hash and a seal
READABLE_FORMAT_VERSIONS = (2, 3)
FPS = 25
ROBOT_TYPE = "panda"

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
LANRO_META_PATH = "meta/lanro.json"
LANRO_EPISODES_PATH = "meta/lanro_episodes.parquet"
CHUNKS_SIZE = 1000
FRAMES_PER_FILE = 500_000

# Per-frame features (LeRobot keys). "next.*" describe the outcome of the frame's action.
STATE = "observation.state"
NEXT_STATE = "next.observation.state"
ACTION = "action"
REWARD = "next.reward"
DONE = "next.done"  # terminated (a true end of the task), never set by the 50-step time limit
TRUNCATED = "next.truncated"
SUCCESS = "next.success"
INSTRUCTION = "observation.instruction"  # tokens of the frame's task string
WRONG_CONTACT = "next.wrong_object_contact"
HINDSIGHT = "next.hindsight"  # the expert signal fired on this transition
HINDSIGHT_INSTRUCTION = "next.hindsight_instruction"  # its tokens (zeros elsewhere)
IMAGE_PREFIX = "observation.images."
# What the environment said after each action (datasets collected before these columns existed lack
# them): bit i of ACHIEVED_OBJECTS is set when object i's instruction holds (it is touched and the scene
# undisturbed), WRONG_OBJECT is the index of a wrongly touched object (-1 for none). The "held" reward
# rule of relabelling needs them (docs/relabelling.md).
ACHIEVED_OBJECTS = "next.achieved_objects"
WRONG_OBJECT = "next.wrong_object"
OBJECT_FEATURES = (ACHIEVED_OBJECTS, WRONG_OBJECT)
# Provenance of relabelled transitions (only in datasets written by lanro-relabel).
RELABEL_METHOD = "relabel.method"  # index into METHODS
RELABEL_SOURCE_EPISODE = "relabel.source_episode"  # episode of the parent dataset, -1 for originals
RELABEL_SOURCE_STEP = "relabel.source_step"  # frame of that episode, -1 for originals
RELABEL_FEATURES = (RELABEL_METHOD, RELABEL_SOURCE_EPISODE, RELABEL_SOURCE_STEP)
ORIGINAL = "original"
METHODS = (ORIGINAL, "heir", "hipss")  # how an episode came to be; codes are positions in this tuple

TIMESTAMP, FRAME_INDEX, EPISODE_INDEX, INDEX, TASK_INDEX = (
    "timestamp",
    "frame_index",
    "episode_index",
    "index",
    "task_index",
)
DEFAULT_FEATURES: dict[str, dict] = {
    TIMESTAMP: {"dtype": "float32", "shape": [1], "names": None},
    FRAME_INDEX: {"dtype": "int64", "shape": [1], "names": None},
    EPISODE_INDEX: {"dtype": "int64", "shape": [1], "names": None},
    INDEX: {"dtype": "int64", "shape": [1], "names": None},
    TASK_INDEX: {"dtype": "int64", "shape": [1], "names": None},
}
IMAGE_TYPE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
ARROW_SCALARS = {"float32": pa.float32(), "int64": pa.int64(), "bool": pa.bool_()}

# Per-episode facts (meta/lanro_episodes.parquet), one row per episode in episode order.
EPISODE_COLUMNS = (
    "episode_index",
    "seed",
    "mode",
    "length",
    "success",
    "hindsight_step",
    "wrong_contact_step",
    "method",
    "source_episode",
)
EPISODE_TEXT_COLUMNS = ("mode", "method")


@dataclass(frozen=True)
class Shapes:
    """The sizes that fix a dataset's features."""

    state: int
    action: int
    instruction: int = INSTRUCTION_LENGTH
    images: tuple[tuple[str, int, int], ...] = ()  # (camera name, height, width)
    relabel: bool = False  # whether frames carry the relabel provenance columns
    objects: bool = False  # whether frames carry the achieved and wrong objects (OBJECT_FEATURES)


def frame_features(shapes: Shapes) -> dict[str, dict]:
    """LeRobot ``features`` of info.json for these sizes, user features first, then the defaults."""
    vector = {"dtype": "float32", "names": None}
    flag = {"dtype": "bool", "shape": [1], "names": None}
    tokens = {"dtype": "int64", "shape": [shapes.instruction], "names": None}
    features: dict[str, dict] = {
        STATE: {**vector, "shape": [shapes.state]},
        ACTION: {
            "dtype": "float32",
            "shape": [shapes.action],
            "names": ["dx", "dy", "dz", "grip"][: shapes.action],
        },
        REWARD: {"dtype": "float32", "shape": [1], "names": None},
        DONE: dict(flag),
        TRUNCATED: dict(flag),
        SUCCESS: dict(flag),
        NEXT_STATE: {**vector, "shape": [shapes.state]},
        INSTRUCTION: dict(tokens),
        WRONG_CONTACT: dict(flag),
        HINDSIGHT: dict(flag),
        HINDSIGHT_INSTRUCTION: dict(tokens),
    }
    if shapes.objects:
        features[ACHIEVED_OBJECTS] = {"dtype": "int64", "shape": [1], "names": None}
        features[WRONG_OBJECT] = {"dtype": "int64", "shape": [1], "names": None}
    if shapes.relabel:
        features[RELABEL_METHOD] = {"dtype": "int64", "shape": [1], "names": list(METHODS)}
        features[RELABEL_SOURCE_EPISODE] = {"dtype": "int64", "shape": [1], "names": None}
        features[RELABEL_SOURCE_STEP] = {"dtype": "int64", "shape": [1], "names": None}
    for name, height, width in shapes.images:
        features[IMAGE_PREFIX + name] = {
            "dtype": "image",
            "shape": [height, width, 3],
            "names": ["height", "width", "channels"],
        }
    return {**features, **DEFAULT_FEATURES}


def arrow_type(feature: dict) -> pa.DataType:
    """The arrow column type LeRobot expects: scalars for shape [1], fixed-size lists for vectors."""
    if feature["dtype"] == "image":
        return IMAGE_TYPE
    scalar = ARROW_SCALARS[feature["dtype"]]
    shape = list(feature["shape"])
    return scalar if shape == [1] else pa.list_(scalar, shape[0])


def data_schema(features: dict[str, dict]) -> pa.Schema:
    """Arrow schema of the data parquet files, columns in feature order."""
    return pa.schema([pa.field(name, arrow_type(feature)) for name, feature in features.items()])


def shapes_from_features(features: dict[str, dict]) -> Shapes:
    """Recover the :class:`Shapes` a features dict was built from."""
    images = tuple(
        (name[len(IMAGE_PREFIX) :], f["shape"][0], f["shape"][1])
        for name, f in features.items()
        if name.startswith(IMAGE_PREFIX)
    )
    return Shapes(
        state=features[STATE]["shape"][0],
        action=features[ACTION]["shape"][0],
        instruction=features[INSTRUCTION]["shape"][0],
        images=images,
        relabel=RELABEL_METHOD in features,
        objects=ACHIEVED_OBJECTS in features,
    )
