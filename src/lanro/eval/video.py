"""Headless MP4 videos of policy episodes, the instruction written on every frame (needs PyAV:
``pip install -e '.[video]'``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from lanro.env import LanroEnv
from lanro.runtime.rollout import rollout

VIDEO_FPS = 25


def caption(frame: np.ndarray, text: str) -> np.ndarray:
    """The frame with ``text`` on a dark band at the top."""
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle([0, 0, image.width, 14], fill=(0, 0, 0))
    draw.text((3, 2), text, fill=(255, 255, 255))
    return np.asarray(image)


def write_mp4(path: Path, frames: list[np.ndarray], fps: int = VIDEO_FPS) -> None:
    """Encode (H, W, 3) uint8 frames as H.264 MP4 (written to a temporary file, then renamed)."""
    try:
        import av
    except ImportError:
        raise ValueError("--video needs PyAV: pip install -e '.[video]'") from None
    height, width = frames[0].shape[:2]
    tmp = path.with_suffix(".tmp.mp4")
    with av.open(str(tmp), mode="w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.width, stream.height = width - width % 2, height - height % 2
        stream.pix_fmt = "yuv420p"
        for frame in frames:
            video_frame = av.VideoFrame.from_ndarray(frame[: stream.height, : stream.width], format="rgb24")
            for packet in stream.encode(video_frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    tmp.replace(path)


def record_videos(env: LanroEnv, policy, seeds: list[int], directory: Path) -> list[Path]:
    """One MP4 per seed: every step's frame plus the final one, captioned with instruction and outcome."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for number, seed in enumerate(seeds):
        record = rollout(env, policy, seed, camera="front")
        outcome = "success" if record.is_success else "failure"
        frames = [caption(f, record.instruction) for f in record.images["front"]]
        frames.append(caption(env.render_frame(), f"{record.instruction}: {outcome}"))
        path = directory / f"episode-{number:03d}-{outcome}.mp4"
        write_mp4(path, frames)
        paths.append(path)
    return paths
