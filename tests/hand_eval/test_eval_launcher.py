"""Launcher: start, bounded stop (SIGINT -> SIGTERM -> SIGKILL), exit policies, environment, CLI, no orphans."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hand_eval.errors import LaunchError
from hand_eval.launcher import Launcher, NodeSpec, child_env, default_dds_profile, graph_specs, ros_args

DUMMY = str(Path(__file__).with_name("eval_dummy_node.py"))


def spec(name: str, log: Path, *extra: str, on_exit: str = "shutdown") -> NodeSpec:
    return NodeSpec(name, [sys.executable, DUMMY, name, str(log), *extra], on_exit)


def events(log: Path) -> list[str]:
    return log.read_text().splitlines() if log.exists() else []


def wait_for(cond, timeout: float = 10.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.02)
    return cond()


def started(log: Path, n: int) -> bool:
    return sum(" start " in e for e in events(log)) >= n


def test_start_and_clean_stop_with_sigint(tmp_path: Path) -> None:
    log = tmp_path / "log"
    out = io.StringIO()
    la = Launcher([spec("a", log), spec("b", log)], env=child_env(), out=out)
    la.start()
    assert wait_for(lambda: started(log, 2))
    assert wait_for(lambda: "hello from a" in out.getvalue() and "hello from b" in out.getvalue())
    t0 = time.monotonic()
    codes = la.shutdown()
    assert time.monotonic() - t0 < 3.0
    assert codes == {"a": 0, "b": 0}
    assert "[a] hello from a" in out.getvalue()
    ev = events(log)
    assert any(e.startswith("a ") and "signal SIGINT" in e for e in ev)
    assert all("range=SYSTEM_DEFAULT" in e for e in ev if " start " in e)   # the loopback profile confines it


def test_stubborn_child_escalates_to_sigkill_within_bound(tmp_path: Path) -> None:
    log = tmp_path / "log"
    out = io.StringIO()
    la = Launcher([spec("stubborn", log, "--ignore-int", "--ignore-term"), spec("polite", log)],
                  sigint_timeout=0.5, sigterm_timeout=0.5, out=out)
    la.start()
    assert wait_for(lambda: started(log, 2))
    t0 = time.monotonic()
    codes = la.shutdown()
    took = time.monotonic() - t0
    assert took < 0.5 + 0.5 + 2.0, took
    assert codes["stubborn"] == -signal.SIGKILL
    assert codes["polite"] == 0
    ev = events(log)
    assert any("stubborn" in e and "SIGTERM" in e for e in ev)
    assert "sending SIGKILL" in out.getvalue()


def test_shutdown_policy_reports_exit_code_and_stops_others(tmp_path: Path) -> None:
    log = tmp_path / "log"
    out = io.StringIO()
    la = Launcher([spec("crasher", log, "--exit-after", "0.3", "--code", "7"), spec("other", log)], out=out)
    la.start()
    code = la.spin(threading.Event(), period=0.05)
    assert code == 3
    text = out.getvalue()
    assert "crasher" in text and "exit code 7" in text and "stopping the graph" in text
    assert la.exit_codes["crasher"] == 7
    assert la.exit_codes["other"] == 0
    assert not la.children


def test_restart_policy_gives_up_after_max_restarts(tmp_path: Path) -> None:
    log = tmp_path / "log"
    out = io.StringIO()
    la = Launcher([spec("flaky", log, "--exit-after", "0.1", "--code", "1", on_exit="restart"), spec("steady", log)],
                  max_restarts=2, restart_backoff=0.05, out=out)
    la.start()
    code = la.spin(threading.Event(), period=0.05)
    assert code == 3
    starts = [e for e in events(log) if e.startswith("flaky ") and " start " in e]
    assert len(starts) == 3  # first run + 2 restarts
    assert "restarting (2/2)" in out.getvalue() and "exceeded --max-restarts=2" in out.getvalue()


def test_ignore_policy_keeps_the_rest_running(tmp_path: Path) -> None:
    log = tmp_path / "log"
    out = io.StringIO()
    la = Launcher([spec("quitter", log, "--exit-after", "0.1", "--code", "2", on_exit="ignore"), spec("stay", log)],
                  out=out)
    la.start()
    stop = threading.Event()
    th = threading.Thread(target=lambda: (wait_for(lambda: "quitter" in la.exit_codes), time.sleep(0.3), stop.set()))
    th.start()
    code = la.spin(stop, period=0.05)
    th.join()
    assert code == 0
    assert la.exit_codes == {"quitter": 2, "stay": 0}
    assert "ignored; the rest keep running" in out.getvalue()


def test_multi_host_env_and_specs(tmp_path: Path) -> None:
    env = child_env(True, "SYSTEM_DEFAULT", "10.0.0.2;hostb", base={"ROS_DOMAIN_ID": "42"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert env["ROS_STATIC_PEERS"] == "10.0.0.2;hostb" and env["ROS_DOMAIN_ID"] == "42"
    assert Path(env["FASTDDS_DEFAULT_PROFILES_FILE"]).name == "fastdds_multihost.xml"
    env = child_env(False, base={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "x"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT" and "ROS_STATIC_PEERS" not in env
    assert Path(env["FASTDDS_DEFAULT_PROFILES_FILE"]).name == "fastdds.xml"
    env = child_env(False, base={}, dds_profile=False)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "FASTDDS_DEFAULT_PROFILES_FILE" not in env
    # a parent that applied the loopback profile: --multi-host lifts it; a user's own profile is kept
    env = child_env(True, base={"FASTDDS_DEFAULT_PROFILES_FILE": str(default_dds_profile()),
                                "FASTRTPS_DEFAULT_PROFILES_FILE": str(default_dds_profile())})
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).name == "fastdds_multihost.xml"
    env = child_env(False, base={"FASTDDS_DEFAULT_PROFILES_FILE": "/etc/my_dds.xml"})
    assert env["FASTDDS_DEFAULT_PROFILES_FILE"] == "/etc/my_dds.xml"
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    with pytest.raises(LaunchError, match="discovery range"):
        child_env(True, "EVERYWHERE")
    pf = tmp_path / "graph.yaml"
    pf.write_text("/**:\n  ros__parameters: {}\n")
    specs = graph_specs(("carver", "tracker"), pf, namespace="ev", use_sim_time=True,
                        on_exit_node={"tracker": "restart"})
    assert [s.name for s in specs] == ["carver", "tracker"]
    assert specs[1].on_exit == "restart" and specs[0].on_exit == "shutdown"
    tail = specs[0].argv[-7:]
    assert tail == ros_args(pf, "ev", True) == ["--ros-args", "--params-file", str(pf), "-r", "__ns:=/ev",
                                                  "-p", "use_sim_time:=true"]
    with pytest.raises(LaunchError, match="unknown node"):
        graph_specs(("painter",), pf)
    with pytest.raises(LaunchError, match="not launched"):
        graph_specs(("carver",), pf, on_exit_node={"tracker": "ignore"})
    with pytest.raises(LaunchError, match="exit policy"):
        NodeSpec("x", ["true"], "explode")


def _cli(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hand_eval.launcher", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, **kw)


def test_cli_sigterm_stops_graph_and_multi_host_flag(tmp_path: Path) -> None:
    log = tmp_path / "log"
    cmd_a = f"{sys.executable} {DUMMY} a {log}"
    cmd_b = f"{sys.executable} {DUMMY} b {log}"
    proc = _cli("--nodes", "", "--exec", f"a={cmd_a}", "--exec", f"b={cmd_b}", "--multi-host",
                "--static-peers", "192.168.7.7")
    assert wait_for(lambda: started(log, 2))
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=15)
    assert proc.returncode == 0, out
    assert time.monotonic() - t0 < 5.0
    assert "received SIGTERM" in out and "a stopped: exit code 0" in out
    assert all("range=SUBNET peers=192.168.7.7" in e for e in events(log) if " start " in e)


def test_cli_child_crash_exits_nonzero_and_dry_run(tmp_path: Path) -> None:
    log = tmp_path / "log"
    proc = _cli("--nodes", "", "--exec", f"bad={sys.executable} {DUMMY} bad {log} --exit-after 0.2 --code 5",
                "--exec", f"good={sys.executable} {DUMMY} good {log}")
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 3
    assert "bad" in out and "exit code 5" in out
    dry = subprocess.run([sys.executable, "-m", "hand_eval.launcher", "--dry-run", "--with-calibrator"],
                         capture_output=True, text=True, timeout=30)
    assert dry.returncode == 0, dry.stderr
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT" in dry.stdout and "fastdds.xml" in dry.stdout
    for n in ("carver", "tracker", "retargeter", "calibrator"):
        assert f"{n} [shutdown]:" in dry.stdout
    assert dry.stdout.count("--params-file") == 4
    bad = subprocess.run([sys.executable, "-m", "hand_eval.launcher", "--nodes", "painter"],
                         capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "unknown node 'painter'" in bad.stderr and "Traceback" not in bad.stderr


def test_launcher_killed_leaves_no_orphans(tmp_path: Path) -> None:
    log = tmp_path / "log"
    proc = _cli("--nodes", "", "--exec", f"a={sys.executable} {DUMMY} a {log}")
    assert wait_for(lambda: started(log, 1))
    pid = int(next(e for e in events(log) if " start " in e).split()[1])
    proc.kill()
    proc.communicate(timeout=10)

    def gone() -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        return False

    assert wait_for(gone, 5.0)


@pytest.mark.node
def test_real_graph_starts_and_stops_cleanly() -> None:
    """hand-launch with the real carver, tracker and retargeter: all come up, SIGINT stops them with exit 0."""
    proc = _cli("--use-sim-time")
    lines: list[str] = []

    def reader() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    up = ("]: carving ", ("]: tracking with profile", "waiting for the camera rig"), "]: retargeting to")
    ok = wait_for(lambda: all(any(any(x in ln for x in ((u,) if isinstance(u, str) else u)) for ln in lines)
                              for u in up), 60.0)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=20)
    th.join(5)
    text = "".join(lines)
    assert ok, text[-3000:]
    assert proc.returncode == 0, text[-3000:]
    assert time.monotonic() - t0 < 5.0 + 3.0 + 2.0
    for n in ("carver", "tracker", "retargeter"):
        assert f"{n} stopped: exit code 0" in text, text[-3000:]
