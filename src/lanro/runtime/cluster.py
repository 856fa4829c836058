"""The ``--backend ray`` option of collection, evaluation and online training: connecting to a Ray
cluster (the optional ``[ray]`` extra) and sizing work for it.

``address`` follows ``ray.init``: ``"auto"`` joins the cluster this node belongs to (started with
``ray start``), ``"ray://host:10001"`` a remote one, and ``"local"`` (or none) starts a private
single-node instance for this command. Every node must have the toolkit installed; paths handed to
workers (collection output) must be on a filesystem all nodes see.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from types import ModuleType

BACKENDS = ("local", "ray")
LOCAL_ADDRESS = "local"
RESTARTS = 3  # times a dead actor is restarted (and its call retried) before the work fails
CONNECT_TIMEOUT_S = 10.0  # how long an explicit address may take to answer before it counts as unreachable
# The environment of every Ray worker the toolkit starts: one OpenMP thread, no progress bars, and the
# normal CPU priority. Ray starts its workers at niceness 15 by default, so that on a node with any other
# work they barely run: with two busy processes beside it, a 2-core machine took 70 s to import torch in
# each actor and 28 s for 6 random episodes, against 4 s and 1.5 s at niceness 0 (docs/cluster.md).
WORKER_ENV = {"OMP_NUM_THREADS": "1", "LANRO_NO_PROGRESS": "1", "RAY_worker_niceness": "0"}


class ClusterError(RuntimeError):
    """Ray is missing or the cluster cannot be reached; the message says what to do."""


def check_backend(backend: str) -> None:
    """Refuse an unknown backend name."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend {backend!r}: choose one of {', '.join(BACKENDS)}")


def import_ray() -> ModuleType:
    """The ``ray`` module, or a :class:`ClusterError` telling how to install it."""
    try:
        import ray
    except ImportError:
        raise ClusterError("--backend ray needs Ray: pip install 'lanro[ray]' on every node") from None
    return ray


def split_address(address: str) -> tuple[str, int] | None:
    """(host, port) of an explicit ``host:port`` or ``ray://host:port`` address, else None (auto)."""
    text = address.removeprefix("ray://")
    host, _, port = text.rpartition(":")
    if not host or not port.isdigit():
        return None
    return host.strip("[]"), int(port)


ADDRESS_FORMS = (
    f"give auto (the cluster this machine joined), {LOCAL_ADDRESS} (a private instance), HOST:PORT (the "
    "head's port, 6379 by default) or ray://HOST:PORT"
)


def address_value(text: str) -> str:
    """An argparse type for ``--address``: one of the forms Ray can join (checked at parse time)."""
    if text in ("auto", LOCAL_ADDRESS) or split_address(text) is not None:
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not a cluster address: {ADDRESS_FORMS}")


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise ClusterError at once when an explicit address does not accept connections (``ray.init``
    would otherwise retry for minutes), or when ``ray://`` lacks Ray Client's extra."""
    if address.startswith("ray://") and importlib.util.find_spec("grpc") is None:
        raise ClusterError(
            f"--address {address} uses Ray Client, which needs its extra: pip install 'ray[client]'"
        )
    endpoint = split_address(address)
    if address.startswith("ray://") and endpoint is None:
        raise ClusterError(f"--address {address}: write it as ray://HOST:PORT (Ray Client, port 10001)")
    if endpoint is None:
        if address not in ("auto", LOCAL_ADDRESS):
            raise ClusterError(f"--address {address}: {ADDRESS_FORMS}")
        return
    try:
        with socket.create_connection(endpoint, timeout=timeout):
            pass
    except OSError as error:
        raise ClusterError(
            f"no Ray cluster answers at --address {address} ({error.strerror or error}): start one with "
            "'ray start --head' (then --address auto) or use --address local"
        ) from None


@contextmanager
def ray_session(address: str | None, num_cpus: int | None = None) -> Iterator[ModuleType]:
    """Ray, initialised for the duration of the block.

    Joins ``address`` (or starts a private instance with ``num_cpus`` CPUs for ``"local"``/``None``);
    an instance the caller already initialised is used as it is and left running.
    """
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        env = {"env_vars": dict(WORKER_ENV)}
        try:
            if address in (None, LOCAL_ADDRESS):
                ray.init(num_cpus=num_cpus or os.cpu_count(), runtime_env=env, **kwargs)
            else:
                check_reachable(address)
                ray.init(address=address, runtime_env=env, **kwargs)
        except (ConnectionError, RuntimeError) as error:
            if isinstance(error, ClusterError):
                raise
            raise ClusterError(
                f"no Ray cluster at --address {address}: start one with 'ray start --head' "
                f"(then --address auto) or use --address local ({error})"
            ) from None
        started = True
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def cluster_cpus(ray: ModuleType) -> int:
    """CPUs the connected cluster offers (at least one)."""
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def restartable_actor(ray: ModuleType, actor: type):
    """``actor`` as a one-CPU Ray actor class that is restarted, and its calls retried, when its
    process dies."""
    return ray.remote(num_cpus=1, max_restarts=RESTARTS, max_task_retries=RESTARTS)(actor)


def single_threaded_worker() -> None:
    """Call first in an actor: one thread for OpenMP and torch, as every worker process of the
    toolkit uses (several threads per worker oversubscribe the cores)."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
