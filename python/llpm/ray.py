"""llpm on a Ray cluster: Ray places and restarts the learner and the actors, Zenoh carries
the data.

``train(config, actors=N)`` (or ``python -m llpm.ray --config FILE --actors N``) starts, as
Ray actors, one learner — ``llpm train`` with one actor of its own, listening for remote actors
over Zenoh — and N actors, each the Rust ``llpm actor`` binary joining the run with its key,
its weights key (``--trust-key``) and, with ``tls_dir``, the TLS files of ``llpm certs`` handed
over as Ray runtime files (each role gets only its own key). The N actors sit in a placement
group (``SPREAD`` across nodes by default), each declaring its resources, with
``max_restarts``: when an actor's worker or node is lost, Ray starts it again (elsewhere if
need be) and it rejoins as the next incarnation of its slot, while ``[actors] take = "all"``
lets every iteration train on whatever the fleet delivered. Nothing flows through Ray but
the start-up facts (run key, weights key, endpoint) and the result.

The ``llpm`` binary must be on every node (``binary=``, ``$LLPM_BIN`` or ``PATH``), as must
this package (``pip install "./python[ray]"``). docs/fleet.md has the recipe and a KubeRay
``RayJob``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

try:
    import ray
    from ray.util.placement_group import placement_group, remove_placement_group
    from ray.util.scheduling_strategies import PlacementGroupSchedulingStrategy
except ImportError as err:  # pragma: no cover - depends on the environment
    raise ImportError('llpm.ray needs Ray: pip install "./python[ray]"') from err

#: Actor ids of the Ray-placed actors start here (the learner's own actor is 0).
ACTOR_ID_BASE = 10
#: The files of each role in an ``llpm certs`` directory.
TLS_FILES = {"learner": ("ca.pem", "learner.pem", "learner.key"), "actor": ("ca.pem", "actor.pem", "actor.key")}


def _binary(binary: str | None) -> str:
    """The ``llpm`` binary on this node: ``binary``, ``$LLPM_BIN`` or the one on ``PATH``."""
    found = binary or os.environ.get("LLPM_BIN") or shutil.which("llpm")
    if not found or not os.access(found, os.X_OK):
        raise FileNotFoundError(
            f"no llpm binary on node {ray.util.get_node_ip_address()}: give binary=, set LLPM_BIN "
            "or put llpm on PATH (cargo install --path .)"
        )
    return found


def _private_tls_dir(role: str) -> str:
    """The TLS files Ray unpacked into this worker's working directory, copied to a private
    directory with the keys readable by this user only (Ray does not keep file modes)."""
    out = tempfile.mkdtemp(prefix=f"llpm-{role}-tls-")
    for name in TLS_FILES[role]:
        shutil.copyfile(name, os.path.join(out, name))
        os.chmod(os.path.join(out, name), 0o600 if name.endswith(".key") else 0o644)
    return out


def _stage_tls(tls_dir: str, role: str) -> dict:
    """A runtime env whose working directory holds only `role`'s files of ``llpm certs``."""
    stage = tempfile.mkdtemp(prefix=f"llpm-ray-{role}-")
    for name in TLS_FILES[role]:
        src = Path(tls_dir) / name
        if not src.is_file():
            raise FileNotFoundError(f"tls_dir {tls_dir}: no {name} (run `llpm certs {tls_dir}`)")
        shutil.copyfile(src, os.path.join(stage, name))
    return {"working_dir": stage}


class _FleetBook:
    """The run's bookkeeping, kept by a Ray actor of its own: how often each slot started."""

    def __init__(self) -> None:
        self.starts: dict[int, int] = {}

    def next_incarnation(self, slot: int) -> int:
        self.starts[slot] = self.starts.get(slot, 0) + 1
        return self.starts[slot] - 1

    def restarts(self) -> dict[int, int]:
        return {slot: n - 1 for slot, n in sorted(self.starts.items())}


class _Learner:
    """``llpm train`` as a Ray actor: listens for remote actors on this node's address."""

    def __init__(self, binary: str | None, run_dir: str, config_text: str | None, args: list[str],
                 port: int, tls: bool, env: dict[str, str]) -> None:
        self.host = ray.util.get_node_ip_address()
        self.run_dir = Path(run_dir)
        self.run_dir.parent.mkdir(parents=True, exist_ok=True)
        scheme = "tls" if tls else "tcp"
        self.endpoint = f"{scheme}/{self.host}:{port}"
        zenoh = f'{{mode="peer",listen=["{self.endpoint}"]'
        if tls:
            d = _private_tls_dir("learner")
            zenoh += (f',tls={{root_ca="{d}/ca.pem",certificate="{d}/learner.pem",'
                      f'key="{d}/learner.key"}}')
        zenoh += "}"
        cmd = [_binary(binary), "train", "--run-dir", str(self.run_dir)]
        if config_text is not None:
            config = Path(tempfile.mkdtemp(prefix="llpm-ray-config-")) / "config.toml"
            config.write_text(config_text)
            cmd += ["--config", str(config)]
        cmd += args + ["--set", f"transport.zenoh={zenoh}"]
        self.log = open(self.run_dir.parent / f"{self.run_dir.name}.learner.log", "ab")
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     env={**os.environ, "CI": "1", **env})

    def start(self, timeout_s: float) -> dict[str, Any]:
        """Waits for the run key and the weights key; returns what an actor needs to join."""
        key, pub = self.run_dir / "run.key", self.run_dir / "weights.pub"
        deadline = time.monotonic() + timeout_s
        while not (key.is_file() and pub.is_file() and pub.read_text().strip()):
            if self.proc.poll() is not None:
                raise RuntimeError(f"llpm train exited with {self.proc.returncode}: {self._tail()}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"llpm train wrote no {key} within {timeout_s} s: {self._tail()}")
            time.sleep(0.1)
        return {"run": key.read_text().strip(), "trust_key": pub.read_text().strip(),
                "endpoint": self.endpoint, "node": self.host}

    def wait(self, timeout_s: float) -> dict[str, Any]:
        """Waits for the run to end; its exit code and ``summary.json``."""
        try:
            code = self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            code = self.proc.wait()
        summary = self.run_dir / "summary.json"
        return {"code": code, "summary": json.loads(summary.read_text()) if summary.is_file() else None,
                "tail": self._tail() if code else ""}

    def stop(self) -> None:
        """Ctrl-C for the learner: it checkpoints and exits."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def _tail(self) -> str:
        self.log.flush()
        text = (self.run_dir.parent / f"{self.run_dir.name}.learner.log").read_text(errors="replace")
        return text[-4000:]


class _Actor:
    """``llpm actor`` as a Ray actor. Its process exits when this worker is gone
    (``--parent-pid``); when it fails while the run goes on, this worker exits too, so that Ray
    restarts the slot. Each start is the slot's next incarnation."""

    def __init__(self, binary: str | None, slot: int, book, join: dict[str, Any], log_dir: str,
                 wait_s: float, tls: bool, env: dict[str, str]) -> None:
        self.slot = slot
        self.incarnation = ray.get(book.next_incarnation.remote(slot))
        self.actor_id = ACTOR_ID_BASE + slot
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        cmd = [_binary(binary), "actor", "--run", join["run"], "--trust-key", join["trust_key"],
               "--zenoh", join["endpoint"], "--id", str(self.actor_id),
               "--incarnation", str(self.incarnation), "--parent-pid", str(os.getpid()),
               "--log-dir", log_dir, "--wait-s", str(wait_s)]
        if tls:
            cmd += ["--tls-dir", _private_tls_dir("actor")]
        log = open(Path(log_dir) / f"actor-{self.actor_id}-{self.incarnation}.log", "ab")
        self.stopping = False
        self.proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                     env={**os.environ, "CI": "1", **env})
        threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self) -> None:
        code = self.proc.wait()
        if code != 0 and not self.stopping:
            # A failed actor process takes its worker down: Ray restarts the slot.
            os._exit(1)

    def info(self) -> dict[str, Any]:
        """Where this slot runs now."""
        return {"slot": self.slot, "actor_id": self.actor_id, "incarnation": self.incarnation,
                "worker_pid": os.getpid(), "process_pid": self.proc.pid,
                "node": ray.util.get_node_ip_address()}

    def stop(self) -> int | None:
        """Ends the actor process (it has usually left with the run already)."""
        self.stopping = True
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        return self.proc.wait()


def train(config: str | None = None, *, actors: int = 2, run_dir: str, env: str | None = None,
          sets: list[str] = (), binary: str | None = None, port: int = 7447,
          tls_dir: str | None = None, actor_resources: dict | None = None,
          learner_resources: dict | None = None, strategy: str = "SPREAD", max_restarts: int = 3,
          actor_log_dir: str | None = None, wait_s: float = 60.0, timeout_s: float = 24 * 3600,
          info_file: str | None = None, process_env: dict[str, str] | None = None) -> dict[str, Any]:
    """Runs one training on the Ray cluster this process is connected to (``ray.init`` is
    called with its defaults if it was not): a learner and ``actors`` Ray-placed actors.

    - ``config``: a run config file (read here, on the driver) or ``env``: a shipped env name;
      ``sets``: ``KEY=VALUE`` overrides, as ``llpm train --set``. The learner keeps one actor
      of its own (``actors.local = 1``, ``actors.actors = 1``) and trains with ``actors.take =
      "all"`` on every batch the fleet delivers; ``sets`` may override both.
    - ``run_dir``: the run directory on the learner's node; ``port``: its Zenoh port on that
      node's address (plain ``tcp/`` without ``tls_dir``, for loopback and trusted networks).
    - ``tls_dir``: an ``llpm certs`` directory on this machine whose CA, learner and actor
      files go to the learner and the actors as Ray runtime files; the certificates must name
      the learner node's address (``llpm certs DIR --san ADDRESS``).
    - ``actor_resources`` (default ``{"CPU": 1}``) per actor, ``learner_resources`` (default
      ``{"CPU": 2}``, the learner and its own actor); ``strategy``: the placement group's
      (``SPREAD``, ``PACK``, ``STRICT_SPREAD``); ``max_restarts`` per actor (-1: forever).
    - ``info_file``: where to write the slots' placement (JSON) once they run.

    Returns the learner's exit code, ``summary.json``, the restarts per slot and the join facts;
    raises ``RuntimeError`` if the training failed.
    """
    if (config is None) == (env is None):
        raise ValueError("give exactly one of config (a file) and env (a shipped env name)")
    if actors < 1:
        raise ValueError(f"actors = {actors}: expected at least 1")
    if not ray.is_initialized():
        ray.init()
    actor_resources = dict(actor_resources or {"CPU": 1})
    learner_resources = dict(learner_resources or {"CPU": 2})
    process_env = dict(process_env or {})
    args = [] if env is None else ["--env", env]
    for s in ["actors.local=1", "actors.actors=1", 'actors.take="all"', *sets]:
        args += ["--set", s]
    config_text = None if config is None else Path(config).read_text()
    tls = tls_dir is not None

    def options(resources: dict, role: str) -> dict:
        opts = {"num_cpus": resources.get("CPU", 0), "num_gpus": resources.get("GPU", 0),
                "resources": {k: v for k, v in resources.items() if k not in ("CPU", "GPU")}}
        if tls:
            opts["runtime_env"] = _stage_tls(tls_dir, role)
        return opts

    book = ray.remote(num_cpus=0)(_FleetBook).remote()
    learner = ray.remote(max_restarts=0, max_concurrency=4)(_Learner).options(
        **options(learner_resources, "learner")).remote(
        binary, str(run_dir), config_text, args, port, tls, process_env)
    pg, slots = None, []
    try:
        join = ray.get(learner.start.remote(600.0))
        pg = placement_group([actor_resources] * actors, strategy=strategy)
        ray.get(pg.ready(), timeout=600)
        log_dir = actor_log_dir or os.path.join(tempfile.gettempdir(), f"llpm-ray-{join['run']}")
        for slot in range(actors):
            strategy_of = PlacementGroupSchedulingStrategy(pg, placement_group_bundle_index=slot)
            slots.append(ray.remote(max_restarts=max_restarts, max_task_retries=-1, max_concurrency=4)(_Actor)
                         .options(**options(actor_resources, "actor"), scheduling_strategy=strategy_of)
                         .remote(binary, slot, book, join, log_dir, wait_s, tls, process_env))
        placed = ray.get([a.info.remote() for a in slots], timeout=600)
        if info_file:
            Path(info_file).write_text(json.dumps({"join": join, "slots": placed}, indent=2) + "\n")
        result = ray.get(learner.wait.remote(timeout_s))
        restarts = ray.get(book.restarts.remote())
    finally:
        for a in slots:
            try:
                ray.get(a.stop.remote(), timeout=30)
            except Exception:  # noqa: BLE001 - a slot being restarted or gone
                pass
            ray.kill(a)
        if pg is not None:
            remove_placement_group(pg)
        try:
            ray.get(learner.stop.remote(), timeout=10)
        except Exception:  # noqa: BLE001
            pass
        ray.kill(learner)
        ray.kill(book)
    if result["code"] != 0:
        raise RuntimeError(f"llpm train exited with {result['code']}:\n{result['tail']}")
    return {"run_dir": str(run_dir), "actors": actors, "join": join, "restarts": restarts,
            "summary": result["summary"]}


def main(argv: list[str] | None = None) -> int:
    """``python -m llpm.ray``: :func:`train` from the command line; prints the result."""
    p = argparse.ArgumentParser(prog="python -m llpm.ray", description=train.__doc__.splitlines()[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--config", help="run config (TOML) on this machine")
    src.add_argument("--env", help="a shipped env name (configs/NAME.toml)")
    p.add_argument("--actors", type=int, default=2)
    p.add_argument("--run-dir", required=True)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--address", help="the Ray cluster (default: RAY_ADDRESS, else auto)")
    p.add_argument("--node-ip-address", help="this machine's address in the cluster")
    p.add_argument("--binary", help="the llpm binary on every node")
    p.add_argument("--port", type=int, default=7447, help="the learner's Zenoh port")
    p.add_argument("--tls-dir", help="an `llpm certs` directory (CA, learner, actor files)")
    p.add_argument("--actor-cpus", type=float, default=1.0)
    p.add_argument("--learner-cpus", type=float, default=2.0)
    p.add_argument("--learner-resource", action="append", default=[], metavar="NAME=N",
                   help="a custom resource the learner's node must have (e.g. head=1)")
    p.add_argument("--strategy", default="SPREAD")
    p.add_argument("--max-restarts", type=int, default=3)
    p.add_argument("--actor-log-dir")
    p.add_argument("--wait-s", type=float, default=60.0)
    p.add_argument("--info-file")
    a = p.parse_args(argv)
    if not ray.is_initialized():
        kwargs = {"address": a.address} if a.address else {}
        if a.node_ip_address:
            kwargs["_node_ip_address"] = a.node_ip_address
        ray.init(log_to_driver=False, **kwargs)
    learner = {"CPU": a.learner_cpus}
    for r in a.learner_resource:
        name, _, n = r.partition("=")
        learner[name] = float(n or 1)
    result = train(a.config, env=a.env, actors=a.actors, run_dir=a.run_dir, sets=a.sets, binary=a.binary,
                   port=a.port, tls_dir=a.tls_dir, actor_resources={"CPU": a.actor_cpus},
                   learner_resources=learner, strategy=a.strategy, max_restarts=a.max_restarts,
                   actor_log_dir=a.actor_log_dir, wait_s=a.wait_s, info_file=a.info_file)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    from llpm.ray import main as _main  # the classes Ray ships are llpm.ray's, not __main__'s

    sys.exit(_main())
