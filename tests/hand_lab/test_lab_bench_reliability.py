"""The reliability benchmark runs and prints its figures as the JSON last line (a reduced smoke run: a few fuzz cases
per node, the independent bag reader, the graph's sockets)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hand_lab.bench.reliability import main


def test_unknown_stage_is_refused(capsys) -> None:
    assert main(["--stages", "fuzz,nonsense"]) == 2
    assert "nonsense" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.node
def test_quick_run_prints_the_figures() -> None:
    res = subprocess.run([sys.executable, "-m", "hand_lab.bench.reliability", "--quick", "--stages",
                          "fuzz,interop,sockets", "--fuzz-cases", "25", "--topic-cases", "8"],
                         capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    fig = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("fuzz_cases", "fuzz_node_deaths", "fuzz_bad_outputs", "command_stamp_regressions",
                "bags_checked", "crc_failures", "split_files_without_tf_static", "sockets_off_loopback"):
        assert key in fig, key
    assert all(fig[f"fuzz_cases_{n}"] == 33 for n in ("carver", "tracker", "calibrator", "retargeter"))
    assert fig["fuzz_node_deaths"] == 0 and fig["command_stamp_regressions"] == 0
    assert fig["crc_failures"] == 0 and fig["split_files_without_tf_static"] == 0 and fig["bags_checked"] >= 6
    assert fig["sockets_off_loopback"] == 0 and fig["sockets_checked"] > 0
