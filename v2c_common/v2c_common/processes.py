"""Start package executables in their own processes the way ``ros2 run`` resolves them, and stop
them cleanly. Used by ``v2c-demo`` and the tests.

``ros2 run PKG EXE`` runs ``<prefix>/lib/PKG/EXE`` where ``<prefix>`` is the ament index entry of
``PKG`` (``share/ament_index/resource_index/packages/PKG`` under a path in ``AMENT_PREFIX_PATH``).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

PROFILE_ENV_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""Fast DDS 2.14 (Jazzy) reads the first; newer releases the second. v2c sets both."""


def profile_env(udp_only: bool = False) -> dict[str, str]:
    """The environment variables that make Fast DDS load v2c's profile."""
    return dict.fromkeys(PROFILE_ENV_VARS, str(fastdds_profile(udp_only)))


def fastdds_profile(udp_only: bool = False) -> Path:
    """Path of a Fast DDS profile shipped with v2c_common: large shared-memory segments (default),
    or UDPv4 only (``udp_only``, for nodes on several hosts or network namespaces)."""
    return Path(__file__).resolve().parent / "config" / ("fastdds_udp.xml" if udp_only else "fastdds.xml")


def default_ament_prefix() -> str:
    """``AMENT_PREFIX_PATH`` from the environment, else the running interpreter's prefix
    (a pip/venv install puts the ament index markers under ``sys.prefix``)."""
    return os.environ.get("AMENT_PREFIX_PATH") or sys.prefix


def ros_env(
    domain_id: int | None = None, localhost_only: bool = True, extra: Mapping[str, str] | None = None
) -> dict[str, str]:
    """An environment for v2c processes: the Fast DDS profile, an ament prefix path, the domain id
    and (by default) discovery restricted to this host."""
    env = dict(os.environ)
    env.setdefault("AMENT_PREFIX_PATH", default_ament_prefix())
    env.update(profile_env())
    env["RMW_IMPLEMENTATION"] = env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    if localhost_only:
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update(extra)
    return env


def resolve_executable(package: str, executable: str, ament_prefix_path: str | None = None) -> Path:
    """``<prefix>/lib/<package>/<executable>`` as ``ros2 run`` finds it.

    Raises:
        LookupError: the package is not in the ament index, or has no such executable.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = ament_prefix_path or default_ament_prefix()
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as e:
        raise LookupError(
            f"package {package!r} not found in AMENT_PREFIX_PATH={os.environ['AMENT_PREFIX_PATH']}"
        ) from e
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved
    exe = Path(prefix) / "lib" / package / executable
    if not (exe.is_file() and os.access(exe, os.X_OK)):
        raise LookupError(f"package {package!r} has no executable {executable!r} (looked for {exe})")
    return exe


class NodeProcess:
    """A package executable running in its own process group.

    Args:
        package: ament package name, e.g. ``v2c_translator``.
        executable: executable name in ``lib/<package>/``, e.g. ``translator``.
        args: extra command-line arguments (``--ros-args ...`` included if wanted).
        env: the environment (see :func:`ros_env`).
        log_path: file that receives stdout and stderr; a pipe if ``None``.
        wrapper: command prefix that execs the executable, e.g. ``("ip", "netns", "exec", "ns1")``.
    """

    def __init__(
        self,
        package: str,
        executable: str,
        args: Sequence[str] = (),
        env: Mapping[str, str] | None = None,
        log_path: str | Path | None = None,
        wrapper: Sequence[str] = (),
    ):
        env = dict(env) if env is not None else ros_env()
        self.path = resolve_executable(package, executable, env.get("AMENT_PREFIX_PATH"))
        self.log_path = Path(log_path) if log_path else None
        out = open(self.log_path, "wb") if self.log_path else subprocess.PIPE  # noqa: SIM115 - closed in stop()
        self._out = out if self.log_path else None
        self.proc = subprocess.Popen(
            [*wrapper, str(self.path), *args], env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def running(self) -> bool:
        """True while the process has not exited."""
        return self.proc.poll() is None

    def output(self) -> str:
        """What the process wrote so far (log file) or in total (pipe, after it stopped)."""
        if self.log_path and self.log_path.exists():
            return self.log_path.read_text(errors="replace")
        if self.proc.stdout and self.proc.poll() is not None:
            return self.proc.stdout.read().decode(errors="replace")
        return ""

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT to the process group, then SIGTERM, then SIGKILL; returns the exit code."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        rc = self.proc.wait()
        if self._out:
            self._out.close()
        return rc

    def kill(self) -> int:
        """SIGKILL to the process group at once (a crash: no cleanup runs); returns the exit code."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.proc.pid, signal.SIGKILL)
        return self.stop()

    def wait_for_output(self, text: str, timeout: float = 30.0) -> bool:
        """Wait until ``text`` appears in the log file (needs ``log_path``) or the process exits."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if not self.running():
                return text in self.output()
            time.sleep(0.05)
        return False

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
