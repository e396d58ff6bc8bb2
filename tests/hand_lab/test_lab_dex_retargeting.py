"""hand_lab.bench.dex_retargeting: its model conversion and limit counts (no dex-retargeting needed), and a short
side-by-side run where dex-retargeting is importable (its own venv, scripts/compare_env.sh; skipped elsewhere)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hand_lab.bench import dex_retargeting as dex
from hand_retarget.config import load_config
from hand_retarget.errors import RetargetError
from hand_retarget.urdf import KinematicTree, parse_urdf


def _same_kinematics(cfg_name: str) -> None:
    """The URDF written from a config's model has the same links, joints, couplings and forward kinematics."""
    try:
        cfg = load_config(cfg_name)
    except RetargetError as exc:
        pytest.skip(f"{cfg_name} does not load here: {exc}")
    back = parse_urdf(dex.model_to_urdf(cfg.model), "<converted>")
    assert back.links == cfg.model.links
    assert back.root == cfg.model.root
    assert back.actuated == cfg.model.actuated
    assert back.mimic_joints == cfg.model.mimic_joints
    np.testing.assert_allclose(back.limits()[0], cfg.model.limits()[0])
    np.testing.assert_allclose(back.limits()[1], cfg.model.limits()[1])
    q = np.random.default_rng(1).uniform(cfg.lower, cfg.upper, size=(16, len(cfg.joints)))
    r0, p0 = KinematicTree(cfg.model).fk(q)
    r1, p1 = KinematicTree(back).fk(q)
    np.testing.assert_allclose(p1, p0, atol=1e-12)
    np.testing.assert_allclose(r1, r0, atol=1e-12)


def test_model_to_urdf_keeps_a_urdf_hand_with_mimic_joints() -> None:
    _same_kinematics("five_finger")


def test_model_to_urdf_keeps_an_mjcf_hand() -> None:
    """An MJCF hand (quaternion frames, tendon couplings as mimic) converts without losing its kinematics."""
    _same_kinematics("shadow_hand")


def test_model_to_urdf_gives_every_limit_a_velocity_and_quotes_names() -> None:
    cfg = load_config("allegro_like")
    text = dex.model_to_urdf(cfg.model)
    assert text.count("<limit ") == len(cfg.model.actuated) + len(cfg.model.mimic_joints)
    assert all('velocity="' in line for line in text.splitlines() if "<limit " in line)
    model = dataclasses.replace(cfg.model, name='a "quoted" & <odd> name')
    assert parse_urdf(dex.model_to_urdf(model)).name == model.name


def test_urdf_with_points_appends_only_the_missing_fixed_points() -> None:
    """A URDF hand whose config adds points keeps its own file's joints; the points come after, fixed where the
    config puts them."""
    cfg = load_config("five_finger")
    text = Path(cfg.urdf_path).read_text(encoding="utf-8")
    assert dex.urdf_with_points(text, cfg.model) is None
    model = cfg.model.with_points({"index_pad": ("index_tip", (0.001, -0.002, 0.003))})
    out = dex.urdf_with_points(text, model)
    assert out is not None
    back = parse_urdf(out, "<with points>")
    assert back.links == model.links and back.actuated == model.actuated
    q = np.random.default_rng(2).uniform(cfg.lower, cfg.upper, size=(8, len(cfg.joints)))
    np.testing.assert_allclose(KinematicTree(back).fk(q)[1], KinematicTree(model).fk(q)[1], atol=1e-12)
    with pytest.raises(dex.DexHandError, match="not a fixed point"):
        dex.urdf_with_points('<robot name="r"><link name="palm"/></robot>', model)


def test_common_scale() -> None:
    cfg = load_config("five_finger")
    assert dex.common_scale(cfg) == pytest.approx(0.93)
    pairs = (dataclasses.replace(cfg.pairs[0], scale=2.0), *cfg.pairs[1:])
    assert dex.common_scale(cfg.replace(pairs=pairs)) is None


def test_position_and_rate_violations_count_coupled_joints() -> None:
    cfg = load_config("five_finger")
    mid = 0.5 * (cfg.lower + cfg.upper)
    q = np.stack([mid, mid, mid])
    assert dex.position_violations(cfg, q) == {"count": 0, "coupled": 0, "share": 0.0, "excess": 0.0}
    pip = cfg.joints.index("index_pip")
    q[1, pip] = cfg.upper[pip] + 1e-3
    pv = dex.position_violations(cfg, q)
    assert pv["count"] >= 1 and pv["excess"] == pytest.approx(1e-3, abs=1e-9)
    coupled = [j for j in cfg.model.mimic_joints if cfg.model.joints[j].mimic.joint == "index_pip"]
    assert pv["coupled"] == pv["count"] - 1 == sum(
        (m := cfg.model.joints[j].mimic).multiplier * q[1, pip] + m.offset > cfg.model.joints[j].upper + 1e-9
        for j in coupled)
    dt = 1.0 / 30.0
    steps = np.stack([mid, mid + 0.5 * cfg.v_max * dt, mid + 2.5 * cfg.v_max * dt])
    assert dex.rate_violations(cfg, steps, dt) == len(cfg.joints)


def test_side_by_side_run_on_a_short_motion(capsys: pytest.CaptureFixture[str]) -> None:
    """Both retargeters on the same targets: the JSON line carries both sides' figures and agreeing kinematics."""
    pytest.importorskip("dex_retargeting")
    assert dex.main(["--hands", "five_finger", "--duration", "1.0", "--fps", "15", "--samples", "2000"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("dex-retargeting ")
    res = json.loads(lines[-1])
    assert res["dex_hands_compared"] == 1 and res["dex_hands_skipped"] == []
    assert res["dex_model_five_finger"] == "urdf"
    assert res["dex_fk_mismatch_mm_five_finger"] < 1e-3
    for key in ("tip_err_mm", "dex_tip_err_mm", "dex_tip_err_mm_filtered", "vector_ms", "dex_vector_ms",
                "accel_rad_s2", "dex_accel_rad_s2", "dex_accel_rad_s2_filtered"):
        assert res[f"{key}_five_finger"] > 0, key
    assert res["limit_violations_five_finger"] == 0
    assert res["dex_tip_err_mm_five_finger"] < 20.0


def test_without_dex_retargeting_main_says_how_to_get_it(capsys: pytest.CaptureFixture[str]) -> None:
    try:
        import dex_retargeting  # type: ignore[import-not-found]  # noqa: F401
    except ImportError:
        assert dex.main(["--hands", "five_finger"]) == 2
        assert "scripts/compare_env.sh" in capsys.readouterr().err
    else:
        pytest.skip("dex-retargeting is installed here")
