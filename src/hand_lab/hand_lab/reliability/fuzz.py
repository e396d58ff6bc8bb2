"""Fuzzing the graph's nodes: hostile messages (:mod:`hand_lab.reliability.messages`) into the carver, tracker,
calibrator and retargeter; does the node survive, and is everything it publishes finite and within limits?

Two ways in, both counted per node in a :class:`FuzzReport`:

* :func:`fuzz_node` builds the node in-process and drives it through the callbacks its executor would call (each
  subscription's and timer's ``callback``, so a guard wrapped around them is exercised too) with its publishers
  captured: thousands of cases in seconds.  An exception that leaves a callback is a *death*: spinning, it would
  have ended the node's process.  Memory is capped meanwhile, so an input that makes the node size a grid from a
  stray voxel fails fast with ``MemoryError`` instead of exhausting the machine.
* :func:`topic_pass` starts the node as its own process and sends the cases over real topics; the process must still
  be running at the end and its outputs (received by a subscriber) must pass the same checks.

What counts as a bad output: a non-finite number in a joint state, pose, marker, voxel cloud or command; a joint
outside the hand model's limits (tracker) or the robot's (retargeter, whose command stamps must also increase
strictly: :attr:`FuzzReport.stamp_regressions`); a voxel outside the carving box; a profile that does not load.
"""

from __future__ import annotations

import contextlib
import resource
import subprocess
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hand_msgs_py import contract
from hand_msgs_py.convert import pointcloud2_to_voxels, stamp_to_ns
from hand_msgs_py.profile import builtin_profile, profile_from_yaml
from hand_msgs_py.skeleton import JOINT_NAMES

from .messages import CameraFuzzer, Case, CloudFuzzer, JointStateFuzzer, hand_clouds, hand_silhouettes, small_rig

NODES = ("carver", "tracker", "calibrator", "retargeter")
#: Extra address space a fuzzed node may take while it is driven in-process (bytes).
MEMORY_HEADROOM = 3 * 2**30
#: How far a tracked joint may sit outside the hand model's limits (rad): the estimate's inelastic stop is exact,
#: the coupled DIPs follow their PIPs.
JOINT_TOL = 0.02
#: How far from the workspace centre a wrist reported as tracked (``tracking_ok`` true) may be (m).
WRIST_RANGE_M = 1.0
MAX_FAILURES = 12


@dataclass
class FuzzReport:
    """What one node did with its fuzz cases."""

    node: str
    cases: int = 0
    deaths: int = 0
    """Exceptions that left a callback (in-process) or a node process that exited (topic pass)."""
    bad_outputs: int = 0
    """Published messages with a non-finite or out-of-limit value."""
    outputs: int = 0
    stamp_regressions: int = 0
    """Consecutive commands whose header stamp did not increase (retargeter)."""
    callback_errors: int = 0
    """Exceptions the node's guard caught (its ``callback_errors`` diagnostics value)."""
    kinds: dict[str, int] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def fail(self, text: str) -> None:
        """Remember the first few failures (the counts are complete)."""
        if len(self.failures) < MAX_FAILURES:
            self.failures.append(text)

    def merge(self, other: FuzzReport) -> None:
        """Add another run of the same node."""
        self.cases += other.cases
        self.deaths += other.deaths
        self.bad_outputs += other.bad_outputs
        self.outputs += other.outputs
        self.stamp_regressions += other.stamp_regressions
        self.callback_errors += other.callback_errors
        for k, v in other.kinds.items():
            self.kinds[k] = self.kinds.get(k, 0) + v
        for f in other.failures:
            self.fail(f)
        self.seconds += other.seconds

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready figures."""
        return {"node": self.node, "cases": self.cases, "deaths": self.deaths, "bad_outputs": self.bad_outputs,
                "outputs": self.outputs, "stamp_regressions": self.stamp_regressions,
                "callback_errors": self.callback_errors, "seconds": round(self.seconds, 2),
                "failures": self.failures}


# ----------------------------------------------------------------------------------------------- output checks

def _finite(values: Any) -> bool:
    a = np.asarray(values, dtype=float)
    return bool(np.all(np.isfinite(a)))


class OutputChecker:
    """Checks one node's published messages; returns a problem description or None."""

    def __init__(self, node: str, robot_limits: tuple[list[str], np.ndarray, np.ndarray] | None = None,
                 box: tuple[np.ndarray, np.ndarray] | None = None, leaf: float = 0.002) -> None:
        self.node = node
        prof = builtin_profile("user1")
        self.lo = {n: prof.joint_limits[n][0] for n in JOINT_NAMES}
        self.hi = {n: prof.joint_limits[n][1] for n in JOINT_NAMES}
        self.robot = robot_limits
        self.box = box
        self.leaf = leaf
        self.last_command_ns: int | None = None
        self.regressions = 0
        self.tracking_ok = False

    def check(self, topic: str, msg: Any) -> str | None:
        """The problem with ``msg`` published on ``topic``, or None."""
        if topic == contract.JOINT_STATES_TOPIC:
            return self._human(msg)
        if topic == contract.TRACKING_OK_TOPIC:
            self.tracking_ok = bool(msg.data)
            return None
        if topic == contract.WRIST_POSE_TOPIC:
            p, o = msg.pose.position, msg.pose.orientation
            pos = np.array([p.x, p.y, p.z])
            q = np.array([o.x, o.y, o.z, o.w])
            if not (_finite(pos) and _finite(q)):
                return f"wrist pose not finite: {pos.tolist()} {q.tolist()}"
            if abs(float(np.linalg.norm(q)) - 1.0) > 1e-3:
                return f"wrist orientation not a unit quaternion: {q.tolist()}"
            far = float(np.linalg.norm(pos - np.asarray(contract.WORKSPACE_CENTRE))) > WRIST_RANGE_M
            if far and self.tracking_ok:
                return f"wrist {pos.round(3).tolist()} m is more than {WRIST_RANGE_M} m from the workspace"
            return None
        if topic == contract.MARKERS_TOPIC:
            pts = [(pt.x, pt.y, pt.z) for m in msg.markers for pt in m.points]
            return None if _finite(pts) else "marker points not finite"
        if topic == contract.ROBOT_COMMANDS_TOPIC:
            return self._command(msg)
        if topic.startswith(contract.VOXELS_TOPIC):
            return self._voxels(msg)
        if topic == contract.USER_MODEL_TOPIC:
            try:
                profile_from_yaml(msg.data, topic)
            except Exception as exc:  # noqa: BLE001 - any failure to load is a bad output
                return f"published profile does not load: {exc}"
        return None

    def _human(self, msg: Any) -> str | None:
        names = list(msg.name)
        q = np.asarray(msg.position, dtype=float)
        if len(names) != len(q) or not set(names) <= set(JOINT_NAMES):
            return f"joint state names/positions do not match ({len(names)} names, {len(q)} positions)"
        if not (_finite(q) and _finite(msg.velocity)):
            return "joint state not finite"
        for n, v in zip(names, q):
            if not (self.lo[n] - JOINT_TOL <= v <= self.hi[n] + JOINT_TOL):
                return f"joint {n} = {v:.4f} rad outside its limits [{self.lo[n]:.4f}, {self.hi[n]:.4f}]"
        return None

    def _command(self, msg: Any) -> str | None:
        st = stamp_to_ns(msg.header.stamp)
        if self.last_command_ns is not None and st <= self.last_command_ns:
            self.regressions += 1
        self.last_command_ns = st
        q = np.asarray(msg.position, dtype=float)
        if not _finite(q):
            return "command not finite"
        if self.robot is not None:
            names, lo, hi = self.robot
            if list(msg.name) != names:
                return f"command joints {list(msg.name)[:3]}... are not the robot's"
            if np.any(q < lo - 1e-9) or np.any(q > hi + 1e-9):
                i = int(np.argmax(np.maximum(lo - q, q - hi)))
                return f"command {names[i]} = {q[i]:.4f} outside [{lo[i]:.4f}, {hi[i]:.4f}]"
        return None

    def _voxels(self, msg: Any) -> str | None:
        try:
            c, s = pointcloud2_to_voxels(msg)
        except Exception as exc:  # noqa: BLE001 - an unreadable output is a bad output
            return f"published voxel cloud does not read back: {exc}"
        if not (_finite(c) and _finite(s)):
            return "voxel cloud not finite"
        if len(s) and not np.allclose(s, self.leaf, rtol=1e-5):
            return f"voxel sizes {float(s.min())}..{float(s.max())} are not the leaf {self.leaf}"
        if self.box is not None and len(c):
            lo, hi = self.box
            if np.any(c < lo - self.leaf) or np.any(c > hi + self.leaf):
                return "voxels outside the carving box"
        return None


# ----------------------------------------------------------------------------------------------- in-process driving

@contextlib.contextmanager
def memory_cap(headroom: int = MEMORY_HEADROOM) -> Iterator[None]:
    """Cap this process's address space at its current size plus ``headroom`` bytes, restored afterwards."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    try:
        vm = int(Path("/proc/self/statm").read_text().split()[0]) * resource.getpagesize()
    except OSError:
        yield
        return
    cap = vm + headroom
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    try:
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    except (ValueError, OSError):
        yield
        return
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _workers(node: Any) -> list[Any]:
    """The node's worker threads (:class:`hand_msgs_py.mailbox.LatestWorker` or alike): attributes with a mailbox
    and the counters ``received``, ``handled``, ``stale_dropped`` and ``errors``."""
    return [v for v in vars(node).values()
            if all(hasattr(v, a) for a in ("mailbox", "received", "handled", "stale_dropped", "errors"))]


class Harness:
    """A node driven through its callbacks: :meth:`deliver` calls the subscription callbacks of a topic, :meth:`tick`
    every timer's callback, and every publisher's messages are collected in :attr:`published`.  A node that hands
    its inputs to worker threads is waited for (:meth:`settle`) so that every case is processed before the next."""

    def __init__(self, node: Any, settle_timeout: float = 10.0) -> None:
        self.node = node
        self.published: list[tuple[str, Any]] = []
        self.workers = _workers(node)
        self.settle_timeout = settle_timeout
        self.errors_seen = 0
        """The largest ``callback_errors`` the node's diagnostics reported."""
        for pub in list(node.publishers):
            pub.publish = self._capture(pub.topic_name)

    def settle(self) -> bool:
        """Wait until every worker has handled or dropped each input offered to it; False on timeout."""
        end = time.monotonic() + self.settle_timeout
        while any(w.handled + w.stale_dropped < w.received for w in self.workers):
            if time.monotonic() > end:
                return False
            time.sleep(0.0005)
        return True

    @property
    def worker_errors(self) -> int:
        """Exceptions the node's worker threads caught."""
        return sum(int(w.errors) for w in self.workers)

    def _capture(self, topic: str) -> Callable[[Any], None]:
        def publish(msg: Any) -> None:
            self.published.append((topic, msg))
            if topic == contract.DIAGNOSTICS_TOPIC:
                self.errors_seen = max(self.errors_seen, _callback_errors([(topic, msg)]))
        return publish

    def subscriptions(self, topic: str) -> list[Any]:
        """The node's subscriptions on ``topic`` (resolved names)."""
        return [s for s in self.node.subscriptions if s.topic_name == topic]

    def deliver(self, topic: str, msg: Any) -> list[BaseException]:
        """Call every callback subscribed to ``topic``; returns the exceptions that left them."""
        out: list[BaseException] = []
        for sub in self.subscriptions(topic):
            try:
                sub.callback(msg)
            except Exception as exc:  # noqa: BLE001 - counted as a death of the node
                out.append(exc)
        return out

    def tick(self) -> list[BaseException]:
        """Call every timer's callback once; returns the exceptions that left them."""
        out: list[BaseException] = []
        for t in list(self.node.timers):
            try:
                t.callback()
            except Exception as exc:  # noqa: BLE001 - counted as a death of the node
                out.append(exc)
        return out

    def call_service(self, suffix: str, request: Any, response: Any) -> Any:
        """Call the node's service whose name ends with ``suffix`` (as the executor would)."""
        srv = next(s for s in self.node.services if s.srv_name.endswith(suffix))
        return srv.callback(request, response)

    def take(self) -> list[tuple[str, Any]]:
        """The messages published since the last call."""
        out, self.published = self.published, []
        return out


def _callback_errors(published: list[tuple[str, Any]]) -> int:
    """The largest ``callback_errors`` value in the published diagnostics (0 when none carries it)."""
    best = 0
    for topic, msg in published:
        if topic != contract.DIAGNOSTICS_TOPIC:
            continue
        for st in msg.status:
            for kv in st.values:
                if kv.key == "callback_errors":
                    with contextlib.suppress(ValueError):
                        best = max(best, int(kv.value))
    return best


@dataclass
class Target:
    """A node under fuzz: how to build it in-process, its process command, its cases and its output checker."""

    node: str
    build: Callable[[Any], Any]
    command: list[str]
    cases: Callable[[], list[Case]]
    setup: list[Case]
    checker: OutputChecker
    outputs: tuple[str, ...]
    inputs: tuple[str, ...]
    start: Callable[[Harness], None] | None = None
    finish: Callable[[Harness], None] | None = None


def _rig_file(workdir: Path) -> Path:
    from hand_msgs_py.camera import save_rig

    path = workdir / "fuzz_rig.yaml"
    if not path.exists():
        save_rig(small_rig(), path)
    return path


def make_target(node: str, seed: int, workdir: Path) -> Target:
    """The fuzz set-up of ``node`` (one of :data:`NODES`) with a seeded RNG; files go to ``workdir``."""
    from rclpy.parameter import Parameter

    from hand_eval.launcher import node_command

    rng = np.random.default_rng([seed, NODES.index(node)])
    if node == "tracker":
        from hand_ukf.node import TrackerNode

        params = {"profile": "user1", "rig_file": str(_rig_file(workdir)), "profile_timeout": 10.0}
        clouds = CloudFuzzer(rng, hand_clouds(30))

        def build(ctx: Any) -> Any:
            return TrackerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
        return Target(node, build, node_command(node) + _ros_args(params), lambda: [clouds.case()], [],
                      OutputChecker(node), (contract.TRACKING_OK_TOPIC, contract.JOINT_STATES_TOPIC,
                                            contract.WRIST_POSE_TOPIC, contract.MARKERS_TOPIC),
                      (contract.VOXELS_TOPIC,))
    if node == "calibrator":
        from std_srvs.srv import Trigger

        from hand_calib.node import CalibratorNode

        params = {"profile_dir": str(workdir / "profiles"), "profile_name": "fuzz", "overwrite": True}
        clouds = CloudFuzzer(rng, hand_clouds(30, motion="calib"))

        def build(ctx: Any) -> Any:
            return CalibratorNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])

        def start(h: Harness) -> None:
            h.call_service("/start", Trigger.Request(), Trigger.Response())

        def finish(h: Harness) -> None:
            h.call_service("/finish", Trigger.Request(), Trigger.Response())
        return Target(node, build, node_command(node) + _ros_args(params), lambda: [clouds.case()], [],
                      OutputChecker(node), (contract.USER_MODEL_TOPIC,), (contract.VOXELS_TOPIC,), start, finish)
    if node == "retargeter":
        from hand_retarget.config import RetargeterNodeConfig
        from hand_retarget.node import RetargeterNode

        cfg = RetargeterNodeConfig().robot_config()
        limits = (list(cfg.joints), np.asarray(cfg.lower, dtype=float), np.asarray(cfg.upper, dtype=float))
        joints = JointStateFuzzer(rng)

        def build(ctx: Any) -> Any:
            return RetargeterNode(context=ctx)
        return Target(node, build, node_command(node), lambda: [joints.case()], [], OutputChecker(node, limits),
                      (contract.ROBOT_COMMANDS_TOPIC,), (contract.JOINT_STATES_TOPIC,))
    if node == "carver":
        from hand_carver.config import CarverConfig
        from hand_carver.node import make_node

        rig = small_rig()
        cams = CameraFuzzer(rng, rig, hand_silhouettes(rig, 10))
        params = {"num_cameras": len(rig)}
        carve = CarverConfig.from_flat(params).carve
        half = 0.5 * np.asarray(carve.workspace_size)
        box = (np.asarray(carve.workspace_centre) - half, np.asarray(carve.workspace_centre) + half)

        def build(ctx: Any) -> Any:
            return make_node(params, context=ctx)
        return Target(node, build, node_command(node) + _ros_args(params), cams.case_set, cams.calibration(),
                      OutputChecker(node, box=box, leaf=carve.leaf_size), (contract.VOXELS_TOPIC,),
                      tuple(f(i) for i in range(len(rig)) for f in (contract.image_topic, contract.camera_info_topic,
                                                                    contract.camera_pose_topic)))
    raise ValueError(f"unknown node {node!r}; expected one of {NODES}")


def _ros_args(params: dict[str, Any]) -> list[str]:
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={str(v).lower() if isinstance(v, bool) else v}"]
    return out


def _check_outputs(report: FuzzReport, checker: OutputChecker, published: list[tuple[str, Any]],
                   outputs: tuple[str, ...], label: str) -> None:
    for topic, msg in published:
        if not any(topic.startswith(t) for t in outputs):
            continue
        report.outputs += 1
        problem = checker.check(topic, msg)
        if problem is not None:
            report.bad_outputs += 1
            report.fail(f"bad output on {topic} after {label}: {problem}")


def fuzz_node(node: str, cases: int, seed: int = 0, workdir: Path | None = None,
              max_seconds: float | None = None, tick_every: int = 5) -> FuzzReport:
    """Drive ``node`` in-process with ``cases`` fuzz cases (fewer if ``max_seconds`` runs out first)."""
    import rclpy
    from rclpy.context import Context

    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="hand_fuzz.")))
        target = make_target(node, seed, workdir)
        report = FuzzReport(node)
        ctx = Context()
        rclpy.init(context=ctx, args=["--ros-args", "--log-level", "fatal"])
        n = None
        try:
            n = target.build(ctx)
            h = Harness(n)
            for case in target.setup:
                _deliver(report, h, case)
            if target.start is not None:
                target.start(h)
            t0 = time.monotonic()
            with memory_cap():
                while report.cases < cases and (max_seconds is None or time.monotonic() - t0 < max_seconds):
                    batch = target.cases()
                    for case in batch:
                        _deliver(report, h, case)
                    if not h.settle():
                        report.fail(f"the node's worker did not catch up within {h.settle_timeout} s")
                    report.cases += 1
                    label = "+".join(sorted({c.kind for c in batch}))
                    report.kinds[label] = report.kinds.get(label, 0) + 1
                    if report.cases % tick_every == 0:
                        for exc in h.tick():
                            _death(report, exc, "a timer")
                    _check_outputs(report, target.checker, h.take(), target.outputs, label)
                if target.finish is not None:
                    try:
                        target.finish(h)
                    except Exception as failed:  # noqa: BLE001 - a service that raises would end the node too
                        _death(report, failed, "the finish service")
                for err in h.tick():
                    _death(report, err, "a timer")
                h.settle()
            published = h.take()
            _check_outputs(report, target.checker, published, target.outputs, "the end")
            report.callback_errors = h.errors_seen + h.worker_errors
            report.seconds = time.monotonic() - t0
            report.stamp_regressions = target.checker.regressions
        finally:
            if n is not None:
                n.destroy_node()
            rclpy.try_shutdown(context=ctx)
    return report


def _deliver(report: FuzzReport, h: Harness, case: Case) -> None:
    for exc in h.deliver(case.topic, case.msg):
        _death(report, exc, f"a {case.kind} message on {case.topic}")


def _death(report: FuzzReport, exc: BaseException, what: str) -> None:
    report.deaths += 1
    report.fail(f"{type(exc).__name__} escaped after {what}: {str(exc)[:200]}")


# ----------------------------------------------------------------------------------------------- over real topics

def quiet_domain(seed: int, probe_s: float = 0.5, tries: int = 8) -> int:
    """A ROS domain id in [120, 230] on which no other participant is seen within ``probe_s`` (other test runs on
    this host pick their domains from the process id, and their nodes must not answer ours)."""
    import rclpy
    from rclpy.context import Context

    rng = np.random.default_rng([seed, 0xD0])
    dom = 120
    for dom in rng.choice(np.arange(120, 231), tries, replace=False):
        ctx = Context()
        rclpy.init(context=ctx, domain_id=int(dom))
        try:
            probe = rclpy.create_node("hand_fuzz_probe", context=ctx)
            time.sleep(probe_s)
            others = [n for n in probe.get_node_names() if n != "hand_fuzz_probe"]
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
        if not others:
            return int(dom)
    return int(dom)


def topic_pass(node: str, cases: int = 60, seed: int = 1, workdir: Path | None = None,
               startup_timeout: float = 60.0, rate_hz: float = 60.0) -> FuzzReport:
    """Start ``node`` as a process, send ``cases`` fuzz cases over real topics, and check it is still running and
    that what it published is sane.  Both ends use a domain of their own (:func:`quiet_domain`)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from hand_eval.launcher import child_env
    from hand_msgs_py.bagio import rclpy_class
    from hand_msgs_py.qos import qos_by_name

    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="hand_fuzz.")))
        target = make_target(node, seed, workdir)
        report = FuzzReport(f"{node} (topics)")
        log = open(workdir / f"{node}.log", "w+", encoding="utf-8")  # noqa: SIM115 - closed by the exit stack
        stack.enter_context(log)
        domain = quiet_domain(seed + int(time.time_ns() % 10**6))
        env = child_env()
        env["ROS_DOMAIN_ID"] = str(domain)
        proc = subprocess.Popen(target.command, stdout=log, stderr=subprocess.STDOUT, env=env)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain)
        t0 = time.monotonic()
        try:
            pub_node = rclpy.create_node("hand_fuzz_sender", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(pub_node)
            got: list[tuple[str, Any]] = []
            pubs: dict[str, Any] = {}
            for topic in target.inputs:
                spec = contract.topic_spec(topic)
                pubs[topic] = pub_node.create_publisher(rclpy_class(spec.msgtype), topic, qos_by_name(spec.qos))
            subs = []
            for topic in target.outputs + (contract.DIAGNOSTICS_TOPIC,):
                spec = contract.topic_spec(topic)
                cls = rclpy_class(spec.msgtype)
                subs.append(pub_node.create_subscription(cls, topic, _collector(got, topic), qos_by_name(spec.qos)))
            end = time.monotonic() + startup_timeout
            while any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < end:
                if proc.poll() is not None:
                    break
                ex.spin_once(timeout_sec=0.05)
            if node == "calibrator":
                _start_calibrator(pub_node, ex)
            period = 1.0 / rate_hz
            for c in target.setup:
                pubs[c.topic].publish(c.msg)
            for _ in range(cases):
                if proc.poll() is not None:
                    break
                batch = target.cases()                   # built now: stamps follow the clock
                for c in batch:
                    pubs[c.topic].publish(c.msg)
                    report.kinds[c.kind] = report.kinds.get(c.kind, 0) + 1
                ex.spin_once(timeout_sec=period)
            report.cases = cases
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            if proc.poll() is not None:
                report.deaths += 1
                log.seek(0)
                tail = log.read().strip().splitlines()[-3:]
                report.fail(f"the {node} process exited with {proc.returncode}: {' | '.join(tail)}")
            _check_outputs(report, target.checker, got, target.outputs, "the topic pass")
            report.callback_errors = _callback_errors(got)
            report.stamp_regressions = target.checker.regressions
            for s in subs:
                pub_node.destroy_subscription(s)
            pub_node.destroy_node()
        finally:
            if proc.poll() is None:
                proc.send_signal(2)
                try:
                    proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            rclpy.try_shutdown(context=ctx)
        report.seconds = time.monotonic() - t0
    return report


def _collector(got: list[tuple[str, Any]], topic: str) -> Callable[[Any], None]:
    """A subscription callback appending ``(topic, msg)`` to ``got``."""
    def cb(msg: Any) -> None:
        got.append((topic, msg))
    return cb


def _start_calibrator(node: Any, ex: Any) -> None:
    """Open a calibration session on the calibrator process (its ``~/start`` service)."""
    from std_srvs.srv import Trigger

    from hand_calib.config import NODE_NAME

    cli = node.create_client(Trigger, f"/{NODE_NAME}/start")
    end = time.monotonic() + 20.0
    while not cli.service_is_ready() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    fut = cli.call_async(Trigger.Request())
    end = time.monotonic() + 10.0
    while not fut.done() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    node.destroy_client(cli)


def summary(reports: list[FuzzReport]) -> dict[str, Any]:
    """The benchmark figures of a set of reports: cases per node and in all, deaths, bad outputs."""
    out: dict[str, Any] = {"fuzz_cases": sum(r.cases for r in reports)}
    for name in NODES:
        out[f"fuzz_cases_{name}"] = sum(r.cases for r in reports if r.node.split(" ")[0] == name)
    out["fuzz_node_deaths"] = sum(r.deaths for r in reports)
    out["fuzz_bad_outputs"] = sum(r.bad_outputs for r in reports)
    return out

