"""One replay of a bag through a launched graph, written once for ``hand-eval`` and the lab's graph benchmark.

A :class:`ReplaySession` starts the graph's processes (:class:`hand_eval.launcher.Launcher`), waits until every
subscription that matters exists (the images' consumer and, when recording, the recorder on images and outputs; the
tracker on the voxels -- not the player's own voxel probe: the tracker subscribes only once its estimator is built,
seconds after its publishers exist on a loaded machine, and a cloud published before that is lost; and the player's
own probes on the joint states and commands, matched with their publishers), plays the bag
(:class:`hand_eval.player_node.BagPlayer`, lock-step or at a rate), waits for the last set's command, and stops
everything.  What it returns (:class:`ReplayResult`) is what both callers score: the player's statistics, the arrival
time of every output per stamp, optionally CPU per process and every /diagnostics status, and every process's exit
status.  ``stop_after_s`` ends a looping real-rate run after that long; :attr:`ReplaySession.launcher` is the running
graph (a fault test kills a node through it).

:func:`replay_overrides` states once the parameters a replay gives the graph: reliable images, the tracker's
wall-clock watchdog held off, the bag's camera count, and the bag's rig as the tracker's ``rig_file`` (so the
silhouette observation is ready before the first set instead of waiting for camera_info that comes with it).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from hand_msgs_py import contract as C
from hand_msgs_py.camera import Rig, save_rig

from .errors import LaunchError, NodeDiedError, PlayerError
from .launcher import Launcher, NodeSpec, child_env, describe_exit
from .player import Frame, PlayerConfig, PlayStats

#: pipeline stages whose output stamps are timed, in order, with the topic that marks each
STAGES: tuple[tuple[str, str], ...] = (("carve", C.VOXELS_TOPIC), ("track", C.JOINT_STATES_TOPIC),
                                       ("retarget", C.ROBOT_COMMANDS_TOPIC))
#: the outputs whose arrival the player records per stamp (latency and drop accounting)
PROBES: tuple[tuple[str, str], ...] = ((C.VOXELS_TOPIC, C.POINTCLOUD_MSGTYPE),
                                       (C.JOINT_STATES_TOPIC, C.JOINT_STATE_MSGTYPE),
                                       (C.ROBOT_COMMANDS_TOPIC, C.JOINT_STATE_MSGTYPE))
#: parameter overrides of every replay (before a caller's own): lose no image to best-effort QoS, and hold off the
#: tracker's wall-clock input watchdog: in a replay the player, not a camera, sets the gaps between sets (a loaded
#: machine makes them > 0.5 s), and a watchdog "tracking lost" makes the retargeter hold every input
REPLAY_OVERRIDES = ("carver.image_qos=reliable", "tracker.sensor_timeout=30.0")
CLK_TCK = os.sysconf("SC_CLK_TCK")
#: the camera frames that make a set: raw images, or compressed ones (``carver.image_transport=compressed``)
TRIGGER_TYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")


def replay_overrides(nodes: Sequence[str], n_cameras: int, rig: Rig | None, rig_dir: Path,
                     watchdog_off: bool = True, live: bool = False) -> list[str]:
    """``NODE.PARAM=VALUE`` overrides of a replay for the graph nodes ``nodes``; writes ``rig_dir/rig.yaml``.

    ``watchdog_off`` False leaves the tracker's input watchdog as configured (a replay at the bag's own rate).
    """
    sets = [s for s in REPLAY_OVERRIDES if s.split(".", 1)[0] in nodes
            and (watchdog_off or not s.startswith("tracker.sensor_timeout"))]
    sets += [f"{node}.num_cameras={n_cameras}" for node in ("carver", "tracker") if node in nodes]
    if rig is not None and "tracker" in nodes:
        rig_dir.mkdir(parents=True, exist_ok=True)
        path = rig_dir / "rig.yaml"
        save_rig(rig, path, overwrite=True)
        sets.append(f"tracker.rig_file={path}")
    return sets


def apply_overrides(specs: Sequence[NodeSpec], sets: Sequence[str]) -> None:
    """Append ``-p PARAM:=VALUE`` to the spec of each ``NODE.PARAM=VALUE``; LaunchError for a node not launched."""
    for item in sets:
        key, sep, value = item.partition("=")
        node, dot, param = key.partition(".")
        if not sep or not dot or not param:
            raise LaunchError(f"--set expects NODE.PARAM=VALUE, got '{item}'")
        hit = [s for s in specs if s.name == node]
        if not hit:
            raise LaunchError(f"--set {item}: node '{node}' is not launched ({', '.join(s.name for s in specs)})")
        hit[0].argv += ["-p", f"{param}:={value}"]


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process and its reaped children, in seconds (0 if it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


@dataclass
class ReplayResult:
    """What one replay produced: play statistics, output arrivals, CPU per process (%) and exit statuses."""

    stats: PlayStats
    arrivals: dict[str, dict[int, list[float]]]
    exit_codes: dict[str, int]
    cpu_percent: dict[str, float] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)
    """CPU seconds (user + system) of each process over the play (``player``: this process)."""
    diagnostics: dict[str, list[tuple[float, dict[str, str]]]] = field(default_factory=dict)
    """Status name -> (wall time, key -> value) of every /diagnostics status received (``diagnostics`` set)."""
    restarts: dict[str, int] = field(default_factory=dict)
    """Restarts per process (nodes with the ``restart`` exit policy)."""


@dataclass
class ReplaySession:
    """The graph ``specs`` and one bag to play through it with ``player`` settings (see the module docstring).

    ``log`` receives the processes' output and the player's messages; ``where`` names it in error messages (a path,
    or a function returning the log's tail).  ``settle_s`` waits that long after the graph is ready before playing;
    ``drain_s`` is how long to wait for the last set's command; ``measure_cpu`` fills
    :attr:`ReplayResult.cpu_percent` and ``cpu_s`` (each process, and ``player`` for this one); ``diagnostics``
    records every /diagnostics status, and after the drain waits up to ``final_diagnostics_s`` for a status of each
    name in ``final_diagnostics`` (that reported during the replay) received after the last output, so its counters
    cover every input; ``stop_after_s`` stops playing after that many wall seconds (a looping run);
    ``domain_id`` runs the graph and the player in that ROS domain instead of the inherited ``ROS_DOMAIN_ID``, so
    that no other graph on the machine (another replay, a test's publishers) shares its topics.
    """

    bag: Path
    specs: list[NodeSpec]
    player: PlayerConfig
    log: TextIO
    where: Callable[[], str] = lambda: ""
    startup_timeout: float = 90.0
    shutdown_timeout: float = 5.0
    dds_profile: bool = True
    node_name: str = "hand_eval_player"
    settle_s: float = 0.0
    drain_s: float = 0.5
    measure_cpu: bool = False
    ack_joint_states: bool = True
    progress: Callable[[Frame], None] | None = None
    diagnostics: bool = False
    final_diagnostics: Sequence[str] = ()
    final_diagnostics_s: float = 2.5
    stop_after_s: float | None = None
    domain_id: int | None = None
    launcher: Launcher | None = field(default=None, init=False, repr=False)

    @property
    def recording(self) -> bool:
        """Whether a ``recorder`` process is part of the graph (its subscriptions are then waited for)."""
        return any(s.name == "recorder" for s in self.specs)

    @property
    def tracking(self) -> bool:
        """Whether the graph has a tracker (its voxel subscription is then waited for)."""
        return any(s.name == "tracker" for s in self.specs)

    def run(self, stop: threading.Event | None = None) -> ReplayResult:
        """Start the graph, play the bag through it, stop it; NodeDiedError when a process dies meanwhile."""
        import rclpy
        from rclpy.context import Context

        from .player_node import BagPlayer

        stop = stop or threading.Event()
        env = child_env(dds_profile=self.dds_profile)
        if self.domain_id is not None:
            if not 0 <= self.domain_id <= 232:
                raise ValueError(f"domain_id must be in [0, 232], got {self.domain_id}")
            env["ROS_DOMAIN_ID"] = str(self.domain_id)
        launcher = Launcher(self.specs, env, sigint_timeout=self.shutdown_timeout, sigterm_timeout=2.0, out=self.log)
        self.launcher = launcher
        ctx = Context()
        if self.domain_id is not None:
            rclpy.init(context=ctx, domain_id=self.domain_id)
        else:
            rclpy.init(context=ctx)
        player = None
        codes: dict[str, int] = {}
        try:
            launcher.start()

            def on_frame(frame: Frame) -> None:
                if frame.is_set:
                    launcher.poll()
                    if launcher.failed is not None:
                        stop.set()
                if self.progress is not None:
                    self.progress(frame)

            player = BagPlayer(self.bag, self.player, exclude=[C.TF_STATIC_TOPIC], ack_topic=C.ROBOT_COMMANDS_TOPIC,
                               trigger_types=TRIGGER_TYPES,
                               ack_type=C.JOINT_STATE_MSGTYPE, context=ctx, progress=on_frame,
                               extra_acks=[(C.JOINT_STATES_TOPIC, C.JOINT_STATE_MSGTYPE)]
                               if self.ack_joint_states else [],
                               probes=list(PROBES), node_name=self.node_name,
                               log=self._player_log)
            diags = self._record_diagnostics(player) if self.diagnostics else {}
            self._wait_graph(player, launcher)
            if self.settle_s > 0:
                time.sleep(self.settle_s)
            pids = launcher.pids() if self.measure_cpu else {}
            cpu0 = {n: cpu_seconds(p) for n, p in pids.items()}
            me0 = time.process_time()
            timer = threading.Timer(self.stop_after_s, stop.set) if self.stop_after_s else None
            if timer is not None:
                timer.daemon = True
                timer.start()
            try:
                stats = player.play(stop)
            finally:
                if timer is not None:
                    timer.cancel()
            self._dead(launcher, "during the replay")
            self._drain(player)
            self._final_diagnostics(player, diags)
            cpu: dict[str, float] = {}
            cpu_s: dict[str, float] = {}
            if self.measure_cpu and stats.wall_s > 0:
                cpu_s = {n: cpu_seconds(p) - cpu0[n] for n, p in pids.items() if p in launcher.pids().values()}
                cpu_s["player"] = time.process_time() - me0
                cpu = {n: v / stats.wall_s * 100.0 for n, v in cpu_s.items()}
            self._dead(launcher, "during the replay")
            arrivals = player.arrivals
            restarts = dict(launcher.restarts)
        finally:
            codes = launcher.shutdown()
            if player is not None:
                player.close()
            rclpy.try_shutdown(context=ctx)
        return ReplayResult(stats, arrivals, dict(codes), cpu, cpu_s, diags, restarts)

    # ------------------------------------------------------------------ steps
    @staticmethod
    def _record_diagnostics(player: Any) -> dict[str, list[tuple[float, dict[str, str]]]]:
        """Subscribe the player's node to /diagnostics; the returned dict fills as statuses arrive."""
        from diagnostic_msgs.msg import DiagnosticArray

        from hand_msgs_py.qos import reliable_qos

        out: dict[str, list[tuple[float, dict[str, str]]]] = {}

        def cb(msg: DiagnosticArray) -> None:
            now = time.time()
            for st in msg.status:
                out.setdefault(st.name, []).append((now, {kv.key: kv.value for kv in st.values}))

        player.node.create_subscription(DiagnosticArray, C.DIAGNOSTICS_TOPIC, cb, reliable_qos(100))
        return out

    def _final_diagnostics(self, player: Any, diags: dict[str, list[tuple[float, dict[str, str]]]]) -> None:
        """Wait (up to ``final_diagnostics_s``) until each status in ``final_diagnostics`` that was reported at all was
        received after the last output arrival: its counters then include every input the graph got."""
        names = [n for n in self.final_diagnostics if diags.get(n)] if self.diagnostics else []
        if not names:
            return
        last = max((max(times) for seen in list(player.arrivals.values()) for times in list(seen.values()) if times),
                   default=0.0)
        end = time.monotonic() + self.final_diagnostics_s
        while time.monotonic() < end:
            if all(diags[n][-1][0] > last for n in names):
                return
            time.sleep(0.05)

    def _player_log(self, line: str) -> None:
        self.log.write(f"[player] {line}\n")

    def _dead(self, launcher: Launcher, when: str) -> None:
        """NodeDiedError naming the process that died (and where its output went)."""
        launcher.poll()
        ev = launcher.failed
        if ev is not None:
            hint = self.where()
            raise NodeDiedError(f"graph process '{ev.name}' died {when} ({describe_exit(ev.returncode)})"
                                + (f"; {hint}" if hint else ""))

    def _observed_outputs(self) -> list[str]:
        """Output topics whose probe must be matched with the graph's publisher before playing: the tracker's joint
        states and the retargeter's commands (at a rate there is no lock-step ack to wait for, and a probe matched
        late under load missed the first seconds of commands the graph did send)."""
        names = {s.name for s in self.specs}
        return ([C.JOINT_STATES_TOPIC] if "tracker" in names else []) + (
            [C.ROBOT_COMMANDS_TOPIC] if "retargeter" in names else [])

    def _wait_graph(self, player: Any, launcher: Launcher) -> None:
        """Wait for the images' consumer (and the recorder), the ack publishers and the tracker's voxel subscription;
        a process that dies meanwhile ends the wait at once (NodeDiedError)."""
        node = player.node
        consumers = 2 if self.recording else 1
        waiting = [""]

        def missing() -> str:
            """What the graph still lacks ("" when it is ready)."""
            if any(sub.get_publisher_count() < 1 for sub in player.ack_subs):
                return f"a publisher on {C.ROBOT_COMMANDS_TOPIC} (and {C.JOINT_STATES_TOPIC})"
            for topic in self._observed_outputs():
                sub = player.probe_subs.get(topic)
                if sub is not None and sub.get_publisher_count() < 1:
                    return f"the probe on {topic} matched with its publisher"
            if self.recording:
                for topic in (C.ROBOT_COMMANDS_TOPIC, C.JOINT_STATES_TOPIC, C.WRIST_POSE_TOPIC, *player.triggers):
                    if not any(i.node_name == "recorder" for i in node.get_subscriptions_info_by_topic(topic)):
                        return f"the recorder on {topic}"
            if self.tracking and not any(i.node_name not in ("recorder", node.get_name())   # not our own probe
                                         for i in node.get_subscriptions_info_by_topic(C.VOXELS_TOPIC)):
                return f"the tracker on {C.VOXELS_TOPIC}"
            first = player.triggers[0] if player.triggers else None          # the graph's consumer of images
            if first is not None and player.pubs[first].get_subscription_count() < consumers:
                return f"{consumers} subscriber(s) on {first}"
            return ""

        def ready() -> bool:
            self._dead(launcher, "during start-up")
            waiting[0] = missing()
            return not waiting[0]

        try:
            player.wait_for_graph(min_trigger_subs=0, ack_publishers=0, timeout_s=self.startup_timeout, extra=ready)
        except PlayerError:
            hint = self.where()
            raise LaunchError(f"the graph did not come up within {self.startup_timeout:.0f} s: still waiting for "
                              f"{waiting[0]}" + (f"; {hint}" if hint else "")) from None

    def _drain(self, player: Any) -> None:
        """Wait up to ``drain_s`` for the command of the last sent set, then (recording) a little for the recorder."""
        last = max(player.core.stats.sent_wall, default=None)
        end = time.monotonic() + self.drain_s
        cmds = player.arrivals.get(C.ROBOT_COMMANDS_TOPIC, {})
        while last is not None and last not in cmds and time.monotonic() < end:
            time.sleep(0.02)
        if self.recording:
            time.sleep(min(0.3, self.drain_s))
