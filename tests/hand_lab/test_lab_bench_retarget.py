"""hand_lab.bench.retarget runs end to end on a short motion and prints its JSON line last."""

from __future__ import annotations

import json

from hand_lab.bench.retarget import main


def test_bench_prints_table_then_json(capsys) -> None:
    assert main(["--hands", "five_finger", "--duration", "1.0", "--fps", "15", "--samples", "20000",
                 "--no-scipy"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("hand_retarget benchmark")
    res = json.loads(lines[-1])
    for key in ("joint_map_ms", "vector_ms", "fingertip_err_mm", "reachable_share", "at_limit_share_vector"):
        assert "five_finger" in res[key], key
    assert res["joint_map_ms"]["five_finger"] > 0 and res["vector_ms"]["five_finger"] > 0
    assert 0.0 <= res["at_limit_share_vector"]["five_finger"] <= 1.0
    assert res["reachable_share"]["five_finger"] > 0.5
    assert res["fingertip_err_mm"]["five_finger"] < 5.0
