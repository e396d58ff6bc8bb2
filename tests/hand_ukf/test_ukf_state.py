"""State layout, DOF sets, joint limits on sigma points and estimate, and parameter validation."""

from __future__ import annotations

import numpy as np
import pytest

from hand_msgs_py.profile import builtin_profile
from hand_msgs_py.skeleton import JOINT_INDEX, JOINT_NAMES
from hand_ukf.config import NODE_NAME, ObservationParams, TrackerConfig, TrackerNodeConfig, node_params
from hand_ukf.errors import ConfigError, DofSetError
from hand_ukf.sigma import MerweSigmaPoints
from hand_ukf.state import StateLayout
from hand_ukf.ukf import UKF

PROFILE = builtin_profile("user1")


@pytest.mark.parametrize("spec,n", [("default", 66), ("thesis", 45), ("full", 93)])
def test_ukf_dof_sets(spec: str, n: int) -> None:
    lay = StateLayout.from_profile(spec, PROFILE)
    assert lay.n == n
    q, w = lay.to_pose(np.zeros(n), base_wrist=[0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    assert q.shape == (29,) and w.shape == (6,)
    if spec == "thesis":
        assert np.allclose(w[:3], [0.1, 0.2, 0.3])  # position held at its base value


def test_ukf_custom_dof_set_and_refusals() -> None:
    lay = StateLayout.from_profile(["wrist_yaw", "index_pip"], PROFILE)
    assert lay.names == ("wrist_yaw", "index_pip")
    with pytest.raises(DofSetError, match="index_dip"):
        StateLayout.from_profile(["index_dip"], PROFILE)
    with pytest.raises(DofSetError, match="unknown DOF set"):
        StateLayout.from_profile("everything", PROFILE)


def test_ukf_dip_coupling_and_velocities() -> None:
    lay = StateLayout.from_profile("default", PROFILE)
    x = np.zeros(lay.n)
    k = lay.names.index("middle_pip")
    x[k] = 0.9
    x[lay.k + k] = 0.3
    q, _ = lay.to_pose(x)
    dq, _ = lay.velocities(x)
    assert q[JOINT_INDEX["middle_dip"]] == pytest.approx(0.6)
    assert dq[JOINT_INDEX["middle_dip"]] == pytest.approx(0.2)
    assert dq[JOINT_INDEX["middle_pip"]] == pytest.approx(0.3)


def test_ukf_joint_limits_clip_sigma_points_and_estimate() -> None:
    lay = StateLayout.from_profile("default", PROFILE)
    lo, hi = lay.lower, lay.upper
    ukf = UKF(MerweSigmaPoints(lay.n, 0.5), residual_x=lay.residual, x_mean_fn=lay.mean, constrain=lay.constrain)
    x = np.zeros(lay.n)
    j = lay.names.index("index_pip")
    x[j] = hi[j - len(lay.globals_)] - 0.01       # just below 110 deg
    x[lay.k + j] = 5.0                            # flexing fast
    ukf.reset(x, np.eye(lay.n) * 0.05)
    sig = ukf.sigma_points()
    pos = sig[:, len(lay.globals_):lay.k]
    assert np.all(pos >= lo - 1e-12) and np.all(pos <= hi + 1e-12)
    assert np.any(np.isclose(pos[:, j - len(lay.globals_)], hi[j - len(lay.globals_)]))
    F = np.eye(lay.n)
    F[j, lay.k + j] = 0.1
    ukf.predict_linear(F, np.eye(lay.n) * 1e-4)
    assert ukf.x[j] == pytest.approx(hi[j - len(lay.globals_)])   # clipped at the bound
    assert ukf.x[lay.k + j] == pytest.approx(5.0)                  # plain constrain: velocity left free


def test_ukf_stop_at_limits_zeroes_only_rates_into_the_bound() -> None:
    """The estimate's inelastic stop: a joint at its upper bound keeps no flexing rate, one moving away keeps its
    rate, a joint inside its range is untouched; with it a pegged joint can reopen under the prediction."""
    lay = StateLayout.from_profile("default", PROFILE)
    g = len(lay.globals_)
    j, i, m = (lay.names.index(n) for n in ("index_pip", "ring_pip", "middle_pip"))
    x = np.zeros(lay.n)
    x[j], x[lay.k + j], x[2 * lay.k + j] = lay.upper[j - g] + 0.2, 5.0, 40.0     # past the bound, pushing in
    x[i], x[lay.k + i], x[2 * lay.k + i] = lay.upper[i - g], -2.0, -10.0          # at the bound, leaving it
    x[m], x[lay.k + m] = 0.5, 3.0                                                 # inside the range
    out = lay.stop_at_limits(x[None])[0]
    assert out[j] == pytest.approx(lay.upper[j - g]) and out[lay.k + j] == 0.0 and out[2 * lay.k + j] == 0.0
    assert out[lay.k + i] == -2.0 and out[2 * lay.k + i] == -10.0
    assert out[m] == 0.5 and out[lay.k + m] == 3.0
    ukf = UKF(MerweSigmaPoints(lay.n, 0.5), residual_x=lay.residual, x_mean_fn=lay.mean, constrain=lay.constrain,
              constrain_x=lay.stop_at_limits)
    x = np.zeros(lay.n)
    x[j], x[lay.k + j] = lay.upper[j - g] - 0.01, 5.0
    ukf.reset(x, np.eye(lay.n) * 0.05)
    F = np.eye(lay.n)
    F[j, lay.k + j] = 0.1
    ukf.predict_linear(F, np.eye(lay.n) * 1e-4)
    assert ukf.x[j] == pytest.approx(lay.upper[j - g]) and ukf.x[lay.k + j] == 0.0


def test_ukf_config_defaults_documented_and_ranges_refused() -> None:
    cfg = TrackerConfig()
    assert isinstance(cfg, ObservationParams)                  # one set of observation parameters, inherited
    specs = node_params()
    names = [s.name for s in specs]
    assert len(names) == len(set(names)) and all("." not in n for n in names)          # flat, each once
    assert names == list(TrackerNodeConfig().__dataclass_fields__) + list(cfg.to_dict())
    assert all(s.description for s in specs)
    by_name = {s.name: s for s in specs}
    assert by_name["alpha"].range_text() == "(0, 1]" and by_name["model_samples"].range_text() == "[20, 5000]"
    assert by_name["jump_back"].range_text() == "[0, 3600]" and by_name["dof_set"].kind == "string"
    assert by_name["observation"].choices == ("silhouette", "ours", "thesis")
    assert by_name["q_joints"].kind == "float_array" and by_name["q_joints"].default == [0.01, 0.3, 30.0]
    for name, bad in [("alpha", 0.0), ("alpha", 1.5), ("frequency", -1.0), ("sensor_timeout", float("nan")),
                      ("q_joints", (1.0, -1.0, 1.0)), ("q_joints", (1.0, 1.0)), ("p0_rotation", (0.0, 1.0, 1.0)),
                      ("model_samples", 5), ("observation", "magic"), ("dof_set", "nope"), ("nis_window", 0),
                      ("sigma_model", 0.0), ("grid_cell", 0.5), ("kappa", -100.0), ("voxel_samples", 2.5),
                      ("alpha", True), ("surface", 3), ("jump_back", -1.0)]:
        with pytest.raises(ConfigError, match=name):
            TrackerConfig(**{name: bad})
    with pytest.raises(ConfigError, match="unknown parameter"):
        TrackerConfig.from_dict({"alhpa": 0.1})
    with pytest.raises(ConfigError, match="num_cameras"):
        TrackerNodeConfig(num_cameras=0)
    assert TrackerConfig.from_dict({"dof_set": ["wrist_yaw", "index_pip"]}).dof_set == ("wrist_yaw", "index_pip")
    assert TrackerConfig(dof_set="wrist_yaw, index_pip").dof_set == ("wrist_yaw", "index_pip")   # the ROS form
    assert TrackerConfig(model_samples=200.0).model_samples == 200 and TrackerConfig(alpha=1).alpha == 1.0
    assert NODE_NAME == "hand_ukf_tracker" and len(JOINT_NAMES) == 29


def test_ukf_config_built_from_flat_parameters() -> None:
    """The node's path: flat ROS values -> range-checked build -> the same config as direct construction."""
    from hand_msgs_py.params import ParamError, build, flat_values

    cfg = build(TrackerConfig, {"alpha": 0.2, "q_joints": [0.01, 0.3, 10.0], "dof_set": "thesis"})
    assert cfg == TrackerConfig(alpha=0.2, q_joints=(0.01, 0.3, 10.0), dof_set="thesis")
    assert build(TrackerConfig, flat_values(cfg)) == cfg
    with pytest.raises(ParamError, match="alpha"):
        build(TrackerConfig, {"alpha": 2.0})


def test_ukf_rationed_samples_cover_every_link() -> None:
    """Ours: every link gets at least min_per_link fixed samples (capsules or a calibrated surface); the thesis's
    random sample bunches on the palm and starves small links."""
    from hand_msgs_py.profile import SurfaceModel
    from hand_msgs_py.skeleton import LINK_NAMES
    from hand_ukf.model import capsule_model, thesis_samples
    from hand_ukf.observation import build_observation

    def samples(profile, **params):
        obs = build_observation(profile, lay, ObservationParams(observation="ours", **params))
        return obs.term("model_to_voxels").samples

    lay = StateLayout.from_profile("default", PROFILE)
    ours = samples(PROFILE, min_per_link=10)
    counts = np.bincount(ours.link, minlength=len(LINK_NAMES))
    assert counts.min() >= 10
    again = samples(PROFILE, min_per_link=10)
    assert np.array_equal(again.local, ours.local)                          # fixed locations
    ids, _ = thesis_samples(capsule_model(PROFILE), 400)
    th = np.bincount(ids, minlength=len(LINK_NAMES))
    assert th[0] > 0.3 * 400 and th.min() < 10                               # palm-heavy, small links starved
    prof = PROFILE.copy()
    rng = np.random.default_rng(0)
    link = np.repeat(np.arange(len(LINK_NAMES)), [5000] + [200] * (len(LINK_NAMES) - 1))
    prof.surface = SurfaceModel(rng.normal(0, 0.01, (len(link), 3)), link, 0.002)
    surf = samples(prof, min_per_link=8, surface="profile")
    sc = np.bincount(surf.link, minlength=len(LINK_NAMES))
    assert sc.min() >= 8 and sc[0] < 0.5 * len(surf.link)


def test_ukf_params_file_matches_defaults(repo_root) -> None:
    """config/tracker.yaml lists every parameter the node declares with its default (it cannot drift)."""
    import yaml

    doc = yaml.safe_load((repo_root / "src/hand_ukf/config/tracker.yaml").read_text())
    (section,) = [v for k, v in doc.items() if k.rsplit("/", 1)[-1] == NODE_NAME]
    params = section["ros__parameters"]
    for spec in node_params():
        assert params[spec.name] == spec.default, spec.name
