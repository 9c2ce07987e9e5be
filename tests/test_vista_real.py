"""The paper's task on the real VISTA 2.0.6 simulator, and avlib's simulator checked against it.

Everything that touches VISTA is skipped, with the reason, unless the optional extra is installed
(``make vista``). One small analytic road trace (recorded at 200x320, 4.5 s at 20 m/s) is shared by the module;
both simulators synthesize from it at 400x640.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from avlib.envs.vista_real.compat import available
from avlib.envs.vista_real.metrics import psnr, ssim

VISTA_OK, WHY_NOT = available()
needs_vista = pytest.mark.skipif(not VISTA_OK, reason=f"real VISTA not usable here: {WHY_NOT}")
ENV_ID = "avlib/VistaRealLaneObstacle-v0"


# -- without VISTA --------------------------------------------------------------------------------------------
def test_numpy_shim_is_applied_only_through_import_vista() -> None:
    code = ("import numpy as np, avlib, avlib.envs.vista_real.compat as c, avlib.envs.vista_real.env\n"
            "assert 'int' not in np.__dict__ and 'infty' not in np.__dict__\n"
            "c._numpy_shim(); assert np.int is int and np.infty == np.inf\n"
            "assert (np.fromstring(b'\\x01\\x02', dtype=np.uint8) == [1, 2]).all()\n"
            "assert (np.fromstring('1 2', sep=' ') == [1.0, 2.0]).all()\n")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_psnr_and_ssim_known_values() -> None:
    a = np.full((20, 30, 3), 100, np.uint8)
    b = a.copy()
    b[..., 0] = 110  # MSE = 100 / 3
    assert psnr(a, a) == math.inf and ssim(a, a) == pytest.approx(1.0)
    assert psnr(a, b) == pytest.approx(10 * math.log10(255**2 / (100 / 3)))
    c1 = (0.01 * 255) ** 2  # flat images: SSIM is the luminance term alone, averaged over the 3 channels
    assert ssim(a, b) == pytest.approx((2 + (2 * 100 * 110 + c1) / (100**2 + 110**2 + c1)) / 3)
    rng = np.random.default_rng(0)
    img = np.broadcast_to(np.linspace(40, 200, 60)[None, :, None], (40, 60, 3)).astype(np.uint8)
    noisy = np.clip(img + rng.normal(0, 25, img.shape), 0, 255).astype(np.uint8)
    assert 0.0 < ssim(img, noisy) < 0.5
    with pytest.raises(ValueError, match="shape"):
        psnr(a, a[:10])


@pytest.mark.skipif(VISTA_OK, reason="VISTA is installed here")
def test_clear_error_without_vista(tmp_path: Path) -> None:
    from avlib.envs.vista_real.compat import VistaUnavailableError, import_vista

    with pytest.raises(VistaUnavailableError, match="make vista"):
        import_vista()


# -- with VISTA -----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def road(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An 8 s, 200x320 drive down a straight textured road at 20 m/s (starts need 65 m and 5 s of road ahead);
    caches redirected to a temp folder."""
    if not VISTA_OK:
        pytest.skip(f"real VISTA not usable here: {WHY_NOT}")
    from road_trace import write_road_trace

    from avlib import paths

    root = tmp_path_factory.mktemp("vista_real")
    saved, paths.DATA = paths.DATA, root / "data"
    try:
        yield write_road_trace(root / "road", seconds=8.0, size=(200, 320), speed=20.0)
    finally:
        paths.DATA = saved


@pytest.fixture(scope="module")
def env(road: Path):
    from avlib.envs.vista_real.env import VistaRealLaneObstacleEnv

    e = VistaRealLaneObstacleEnv(trace_paths=[road], render_mode="rgb_array")
    yield e
    e.close()


@needs_vista
def test_mesh_pack_loads_in_vista_meshlib(tmp_path: Path) -> None:
    from vista.entities.sensors.MeshLib import MeshLib

    from avlib.envs.vista_real.meshes import PAINTS, SHAPES, write_mesh_pack

    pack = write_mesh_pack(tmp_path / "pack")
    for shape in SHAPES:
        assert (pack / shape.name / f"{shape.name}.obj").is_file()
        assert all((pack / shape.name / f"{shape.name}{c}.png").is_file() for c in PAINTS)
    lib = MeshLib(str(pack))
    assert lib.n_tmeshes == len(SHAPES)
    for mesh in lib.tmeshes.values():
        assert mesh["mesh_dim"] == pytest.approx([2.0, 5.0], abs=0.02)  # avlib's 5 m x 2 m car
    lib.reset(2)
    assert len(lib.agents_meshes) == 2


@needs_vista
def test_env_passes_check_env_and_registers(env, road: Path) -> None:
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (70, 310, 3)
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(ENV_ID, entry_point="avlib.envs.vista_real.env:VistaRealLaneObstacleEnv", max_episode_steps=1000)
    made = gymnasium.make(ENV_ID, trace_paths=[road], obs="vit")
    assert made.observation_space.shape == (144, 144, 3)
    obs, _ = made.reset(seed=1)
    assert obs.shape == (144, 144, 3) and obs.dtype == np.uint8 and obs.std() > 5
    made.close()


@needs_vista
def test_same_seed_same_episode(env) -> None:
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=7)
        frames, infos = [obs], [info]
        for k in (0.01, -0.01, 0.0):
            obs, _, _, _, info = env.step(np.array([k], np.float32))
            frames.append(obs)
            infos.append(info)
        runs.append((frames, infos))
    for a, b in zip(runs[0][0], runs[1][0], strict=True):
        np.testing.assert_array_equal(a, b)
    assert runs[0][1] == runs[1][1]
    _, info = env.reset(seed=8)
    assert info["obstacle_distance_m"] != runs[0][1][0]["obstacle_distance_m"]


@needs_vista
def test_episode_rewards_and_terminations(env) -> None:
    obs, info = env.reset(seed=0)
    assert {"terminal", "completion", "distance_m", "lateral_m", "yaw_rad"} <= set(info)
    assert 50.0 - 3.0 <= info["obstacle_distance_m"] <= 60.0 + 3.0
    assert env.render().shape == (400, 640, 3)
    rewards = []
    for _ in range(40):  # steady left turn: leaves the 4 m lane, under the 130 degree rotation limit
        _, r, term, trunc, info = env.step(np.array([0.05], np.float32))
        rewards.append(r)
        if term or trunc:
            break
    assert term and info["terminal"] == "out_of_lane" and rewards[-1] == 0.0
    assert all(0.0 < r <= 1.0 for r in rewards[:-1]) and rewards[0] > rewards[-2]
    assert info["lateral_m"] < -2.0 and info["distance_m"] > 0.0 and 0.0 < info["completion"] < 1.0
    env.reset(seed=0)
    _, r, term, _, info = env.step(np.array([0.1], np.float32))
    assert term and info["terminal"] == "max_rotation" and r == 0.0
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(np.array([0.0], np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], np.float32))


@needs_vista
def test_obstacle_penalty_then_crash(road: Path) -> None:
    from avlib.envs.vista_real.env import VistaRealLaneObstacleEnv

    env = VistaRealLaneObstacleEnv(trace_paths=[road], obstacle_distance_m=(7.0, 7.5), obstacle_lateral_m=(0.0, 0.0))
    try:
        env.reset(seed=3)
        rewards, info = [], {}
        for _ in range(15):
            _, r, term, _, info = env.step(np.array([0.0], np.float32))
            rewards.append(r)
            if term:
                break
        assert info["terminal"] == "crash" and rewards[-1] == 0.0
        assert rewards[0] < 1.0 - 1e-6  # the 5 m buffer already overlaps the car ahead: eq. 5 penalty
        assert min(rewards[:-1]) < 0.0
    finally:
        env.close()


@pytest.fixture(scope="module")
def grid(road: Path) -> list[dict]:
    from avlib.bench.vista_compare import fidelity_grid

    table, _ = fidelity_grid(road, lateral=(-1.5, 0.0, 1.5), yaw_deg=(-10.0, 10.0))
    return table


@needs_vista
def test_vista_conventions_explain_its_views(grid: list[dict]) -> None:
    # The per-pixel model of VISTA's FIXED_PLANE conventions, and avlib's `vista` convention, reproduce VISTA.
    for name in ("model", "vista"):
        assert min(r[f"psnr_{name}_real"] for r in grid) >= 30.0
        assert min(r[f"ssim_{name}_real"] for r in grid) >= 0.9
    assert all(r["black_real"] < 0.2 for r in grid)


@needs_vista
@pytest.mark.xfail(strict=True, reason="the exact convention synthesizes with the calibrated pinhole geometry; VISTA "
                   "2.0.6 uses the image centre as principal point, depth/1.1, the rig quaternion as a roll, half-pixel "
                   "offsets and yaw about the pitched camera axis (the `vista` convention)")
def test_exact_views_within_30db_of_vista(grid: list[dict]) -> None:
    assert min(r["psnr_exact_real"] for r in grid) >= 30.0


@needs_vista
def test_vista_convention_matches_vista_on_a_foreign_trace(tmp_path_factory: pytest.TempPathFactory) -> None:
    """A 600x960 trace written from VISTA's format (not by avlib), principal point off-centre: over the whole
    25-offset grid avlib's `vista` convention stays within 30 dB of VISTA's own renderer."""
    from vista_fixtures import write_foreign_trace

    from avlib import paths
    from avlib.bench.vista_compare import fidelity_grid

    root = tmp_path_factory.mktemp("foreign")
    saved, paths.DATA = paths.DATA, root / "data"
    try:
        table, _ = fidelity_grid(write_foreign_trace(root / "foreign", seconds=1.0))
    finally:
        paths.DATA = saved
    assert len(table) == 25
    assert min(r["psnr_vista_real"] for r in table) >= 30.0
    assert min(r["psnr_vista_real"] for r in table) > max(r["psnr_exact_real"] for r in table)


@needs_vista
def test_same_actions_same_poses(road: Path) -> None:
    from avlib.bench.vista_compare import drive

    rows, summary = drive(road, seconds=1.5, seed=0)
    assert summary["steps"] == 45 and summary["end"] == "time"
    assert summary["max_position_error_m"] < 0.01 and summary["max_yaw_error_rad"] < 1e-3
    assert summary["same_frame_fraction"] > 0.95
    assert max(abs(r["vista_lateral_m"]) for r in rows) > 0.001  # the sequence did steer


@needs_vista
def test_curved_drive_differs_only_by_vistas_wheel_base(tmp_path: Path) -> None:
    from road_trace import write_road_trace

    from avlib.bench.vista_compare import drive

    curve = write_road_trace(tmp_path / "curve", seconds=6.0, size=(60, 96), speed=10.0, curvature=0.03)
    _, shipped = drive(curve, seconds=4.0, seed=1)
    _, fixed = drive(curve, seconds=4.0, seed=1, vista_wheel_base=2.78)
    # VISTA integrates with 2.8 m but steers with 2.78 m: 0.7 % less turn, centimetres over a 4 s curve ...
    assert shipped["max_position_error_m"] > 0.01
    # ... which moves its recorded path the same way, so the lane offset (what the task uses) still agrees,
    assert shipped["max_lateral_to_path_error_m"] < 0.01
    # and with the car's wheel base everywhere the two simulators agree to well under a millimetre.
    assert fixed["max_position_error_m"] < 1e-3 and fixed["max_yaw_error_rad"] < 1e-5
