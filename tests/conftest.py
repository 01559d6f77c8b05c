"""Shared test fixtures: a fresh ROS domain per test, localhost-only discovery, the Fast DDS
profile, and package executables started the way `ros2 run` resolves them; a tiny frames corpus
builder for the translator tests."""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
IIT_V2C_DEV = SHARED / "iit_v2c" / "annotations_dev.txt"

_domains = itertools.count((os.getpid() * 7) % 90)


def _next_domain() -> int:
    """Domain ids 1..100, distinct for consecutive tests and spread across pytest processes."""
    return 1 + next(_domains) % 100


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> int:
    """A fresh ROS_DOMAIN_ID for this test, with localhost-only discovery and v2c's Fast DDS
    profile in the environment (inherited by every process the test starts)."""
    from v2c_common.processes import profile_env

    domain = _next_domain()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for var, value in profile_env().items():
        monkeypatch.setenv(var, value)
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.environ.get("AMENT_PREFIX_PATH") or sys.prefix)
    return domain


@pytest.fixture
def probe(ros_domain: int) -> Iterator:
    """A GraphProbe (private rclpy context + node) on the test's domain."""
    from v2c_bringup.graph import GraphProbe

    with GraphProbe(ros_domain, "test_probe") as p:
        yield p


@pytest.fixture
def start_node(ros_domain: int, tmp_path: Path) -> Iterator:
    """Start ``lib/<pkg>/<exe>`` as found through the ament index, in its own process group; every
    process started is stopped (SIGINT to the group) when the test ends.

    Usage: ``proc = start_node("v2c_executor", "executor", "--ros-args", "-p", "x:=1")``.
    """
    from v2c_common.processes import NodeProcess, ros_env

    procs: list[NodeProcess] = []

    def _start(package: str, executable: str, *args: str, env_extra: dict[str, str] | None = None) -> NodeProcess:
        log = tmp_path / f"{executable}-{len(procs)}.log"
        proc = NodeProcess(package, executable, args, env=ros_env(ros_domain, extra=env_extra), log_path=log)
        procs.append(proc)
        return proc

    yield _start
    for proc in procs:
        proc.stop()


@pytest.fixture(scope="session")
def iit_v2c_dev() -> Path:
    """The real IIT-V2C development annotations (shared/, read-only)."""
    if not IIT_V2C_DEV.exists():
        pytest.fail(f"{IIT_V2C_DEV} is missing: the shared IIT-V2C annotations are part of the test setup")
    return IIT_V2C_DEV


def _frames_corpus(
    root: Path, commands: Sequence[str], tag: str, n_frames: int, frame: Callable[[int, int], np.ndarray]
) -> Path:
    """Write one frames-folder video per command (``videos/P01_cam01_P01_<tag><i>/NNNNNN.png``,
    frame j of video i drawn by ``frame(i, j)``, BGR uint8) and the same clips, one per video and
    labelled with its command, as the train, val and test splits. Returns ``root``."""
    import cv2

    from v2c_common.annotations import Annotation, write_annotations

    recs = []
    for i, cmd in enumerate(commands):
        vid = root / "videos" / f"P01_cam01_P01_{tag}{i}"
        vid.mkdir(parents=True)
        for j in range(n_frames):
            cv2.imwrite(str(vid / f"{j:06d}.png"), frame(i, j))
        recs.append(Annotation(f"{vid.name}_1", 0, n_frames - 1, cmd))
    for split in ("train", "val", "test"):
        write_annotations(root / f"{split}.txt", recs)
    return root


@pytest.fixture(scope="session")
def frames_corpus() -> Callable[..., Path]:
    """The tiny frames-corpus builder: ``frames_corpus(root, commands, tag, n_frames, frame)``."""
    return _frames_corpus
