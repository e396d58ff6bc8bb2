"""A stand-in graph process for the launcher tests: logs its start, exits on SIGINT, or misbehaves on request.

    eval_dummy_node.py NAME LOGFILE [--exit-after S] [--code N] [--ignore-int] [--ignore-term] [--env-var V]
"""

import argparse
import os
import signal
import sys
import time

p = argparse.ArgumentParser()
p.add_argument("name")
p.add_argument("log")
p.add_argument("--exit-after", type=float, default=None)
p.add_argument("--code", type=int, default=0)
p.add_argument("--ignore-int", action="store_true")
p.add_argument("--ignore-term", action="store_true")
a, rest = p.parse_known_args()


def record(event: str) -> None:
    with open(a.log, "a") as fh:
        fh.write(f"{a.name} {os.getpid()} {event}\n")


def on_signal(signum, _frame):
    record(f"signal {signal.Signals(signum).name}")
    if signum == signal.SIGINT and a.ignore_int:
        return
    if signum == signal.SIGTERM and a.ignore_term:
        return
    record("exit 0")
    sys.exit(0)


signal.signal(signal.SIGINT, on_signal)
signal.signal(signal.SIGTERM, on_signal)
record(f"start range={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')} peers={os.environ.get('ROS_STATIC_PEERS', '')} "
       f"args={' '.join(rest)}")
print(f"hello from {a.name}", flush=True)
t0 = time.monotonic()
while True:
    if a.exit_after is not None and time.monotonic() - t0 >= a.exit_after:
        record(f"exit {a.code}")
        sys.exit(a.code)
    time.sleep(0.02)
