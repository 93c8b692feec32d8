"""Physics validation at small resolution (fsc_torchrl.validation; issue: physics validation).

Each case runs once per module (fixtures). Tests assert the case's own ``passed`` verdicts (with
the thresholds the case sets) and, separately, the physical quantities it measured against
references and thresholds written here. The paper-quality runs are
``python recipes/validate_physics.py case=<name>`` (outputs in docs/validation/).
"""

import inspect
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fsc_torchrl import validation as V
from fsc_torchrl.validation.common import time_step
from fsc_torchrl.validation.references import MARTIN_MOYCE_FRONT

REPO = Path(__file__).resolve().parents[1]
G = 9.81  # m/s^2
RHO_WATER = 1000.0  # kg/m^3 (kg/m^2 in 2D)


def assert_checks_pass(result, expected_names=()):
    failed = {k: c for k, c in result["checks"].items() if not c["passed"]}
    assert not failed, failed
    assert result["all_checks_passed"]
    assert set(expected_names) <= set(result["checks"])


def sound_speed(params):
    return math.sqrt(params["bulk_modulus_pa"] / params["density_kg_m3"])


# ----------------------------------------------------------------------------------------------
# dam break
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dam_break():
    return V.dam_break.run(cells_per_a=16, duration_s=0.25)


def test_dam_break_checks(dam_break):
    assert_checks_pass(dam_break, {"front_speed_below_bound", "front_monotonic", "sound_speed_10x_flow", "stable"})


def test_dam_break_front_against_ritter_and_martin_moyce(dam_break):
    a, t = 0.05715, np.asarray(dam_break["t"])  # m: Martin & Moyce's column width
    front = np.asarray(dam_break["front"])
    assert t[-1] >= 0.25
    assert front[0] == pytest.approx(a, rel=0.02)
    # front speed: least-squares slopes over 0.02 s windows, below Ritter's shallow-water bound
    # 2 sqrt(g 2a) but of its order
    bound = 2.0 * math.sqrt(G * 2.0 * a)
    w = int(round(0.02 / (t[1] - t[0]))) + 1
    speed = max(np.polyfit(t[i:i + w], front[i:i + w], 1)[0] for i in range(len(t) - w + 1))
    assert 0.5 * bound < speed < bound
    assert dam_break["comparison"]["shallow_water_bound_m_s"] == pytest.approx(bound)
    dx = a / 16
    assert np.all(np.diff(front) > -dx), "the front must not retreat by a cell"
    # Z = x/a at T = t sqrt(2g/a): within 0.6 of Martin & Moyce's readings (inviscid codes run ahead)
    T, Z = t * math.sqrt(2 * G / a), front / a
    mm_t, mm_z = np.array(MARTIN_MOYCE_FRONT).T
    for at in (1.0, 2.0, 3.0):
        assert abs(np.interp(at, T, Z) - np.interp(at, mm_t, mm_z)) < 0.6, at
    # T = 4.6 at 0.25 s: Martin & Moyce measured Z ~ 5.5-6
    assert 4.5 < Z[-1] < 8.0
    height = np.asarray(dam_break["height"])
    assert height[0] == pytest.approx(2 * a, rel=0.02)
    assert height[-1] < 0.6 * height[0]
    # nearly incompressible: the speed of sound is >= 10x every particle speed
    assert sound_speed(dam_break["params"]) >= 10 * max(dam_break["max_particle_speed"])


def test_dam_break_params_hold_every_argument(dam_break):
    par = dam_break["params"]
    assert set(inspect.signature(V.dam_break.run).parameters) <= set(par)
    assert par["cells_per_a"] == 16 and par["duration_s"] == 0.25 and par["dx_m"] == pytest.approx(0.05715 / 16)


def test_dam_break_plot(dam_break, tmp_path):
    path = tmp_path / "dam_break.png"
    V.plot_case("dam_break", dam_break, path)
    assert path.stat().st_size > 10_000
    # the JSON form (private snapshot data dropped) plots too
    V.plot_case("dam_break", json.loads(json.dumps(V.to_json(dam_break))), tmp_path / "from_json.png")


# ----------------------------------------------------------------------------------------------
# hydrostatics
# ----------------------------------------------------------------------------------------------
DEPTH, WIDTH = 0.1, 0.2  # m


@pytest.fixture(scope="module")
def hydrostatic():
    return V.hydrostatic.run(cells_per_depth=16, duration_s=1.5, depth_m=DEPTH, width_m=WIDTH)


def test_hydrostatic_checks(hydrostatic):
    assert_checks_pass(hydrostatic, {"pressure_slope", "pressure_profile", "mass_conserved",
                                     "kinetic_energy_decays", "sound_speed_10x_flow", "stable"})


def test_hydrostatic_pressure_is_rho_g_depth(hydrostatic):
    prof = hydrostatic["profile"]
    y, p = np.asarray(prof["y_m"]), np.asarray(prof["pressure_pa"])
    fit = np.asarray(prof["fitted"], dtype=bool)
    H = hydrostatic["free_surface_height_m"]
    dx = DEPTH / 16
    assert abs(H - DEPTH) < dx  # the column settles by far less than a cell
    slope, intercept = np.polyfit(y[fit], p[fit], 1)
    assert abs(-slope - RHO_WATER * G) < 0.1 * RHO_WATER * G, slope
    assert np.max(np.abs(p[fit] - RHO_WATER * G * (H - y[fit]))) < 0.15 * RHO_WATER * G * H
    # the fitted line meets p = 0 within a cell of the measured free surface
    assert abs(-intercept / slope - H) < dx


def test_hydrostatic_mass_conserved_exactly_and_motion_dies_out(hydrostatic):
    mass = hydrostatic["total_mass"]
    assert all(m == mass[0] for m in mass)
    assert len(set(hydrostatic["n_active"])) == 1
    assert mass[0] == pytest.approx(RHO_WATER * DEPTH * WIDTH, rel=1e-6)  # kg per metre of depth (2D)
    ke = np.asarray(hydrostatic["kinetic_energy"])
    assert ke.max() > 0
    assert ke[-1] < 0.01 * ke.max()
    assert sound_speed(hydrostatic["params"]) >= 10 * max(hydrostatic["max_particle_speed"])


def test_hydrostatic_plot(hydrostatic, tmp_path):
    V.plot_case("hydrostatic", hydrostatic, tmp_path / "hydrostatic.png")
    assert (tmp_path / "hydrostatic.png").stat().st_size > 10_000


# ----------------------------------------------------------------------------------------------
# flotation
# ----------------------------------------------------------------------------------------------
SIZE = 0.04  # m, box height


def assert_archimedes(cases, ratios, cells, draft_cells, max_tilt=0.05):
    """Each box floats upright at draft = ratio x size (its weight equals that of the water it
    displaces) within ``draft_cells`` cells, heavier boxes deeper."""
    dx = SIZE / cells
    assert [c["density_ratio"] for c in cases] == list(ratios)
    for c, ratio in zip(cases, ratios):
        assert abs(c["draft"] - ratio * SIZE) < draft_cells * dx, c
        assert c["tilt_max_settled_rad"] < max_tilt, c
    drafts = [c["draft"] for c in cases]
    assert drafts == sorted(drafts), "heavier boxes must float deeper"


@pytest.fixture(scope="module")
def flotation_2d():
    return V.flotation.run(dims=(2,), density_ratios=(0.3, 0.5, 0.8), cells_per_size=5, duration_s=2.5, size_m=SIZE)


def test_flotation_2d_checks(flotation_2d):
    assert_checks_pass(flotation_2d, {"draft_within_one_cell_2d", "upright_2d", "sound_speed_10x_flow_2d",
                                      "stable_2d"})


def test_flotation_2d_archimedes(flotation_2d):
    # rigid particles answer compression with the fluid's pressure, so fluid stays out of the
    # boxes and the drafts are far tighter than the one-cell bound
    assert_archimedes(flotation_2d["cases"], (0.3, 0.5, 0.8), cells=5, draft_cells=0.5)
    for c in flotation_2d["cases"]:
        assert c["fluid_in_body_final"] <= 0.02 * c["body_particles"], c


def test_flotation_2d_two_phase_coupling_floats_at_the_same_drafts():
    # the two-phase coupling shares the pressure by volume: Archimedes holds as with one field
    res = V.flotation.run(dims=(2,), density_ratios=(0.3, 0.8), cells_per_size=5, duration_s=2.5, size_m=SIZE,
                          rigid_coupling="two_phase")
    assert res["params"]["rigid_coupling"] == "two_phase"
    assert res["runs"][0]["params"]["rigid_coupling"] == "two_phase"
    assert_checks_pass(res)
    assert_archimedes(res["cases"], (0.3, 0.8), cells=5, draft_cells=0.5)
    for c in res["cases"]:
        assert c["fluid_in_body_final"] <= 0.02 * c["body_particles"], c


def test_flotation_plot(flotation_2d, tmp_path):
    V.plot_case("flotation", flotation_2d, tmp_path / "flotation.png")
    assert (tmp_path / "flotation.png").stat().st_size > 10_000


def test_flotation_3d_archimedes():
    # 0.6 s of simulated time (~40 s on 2 shared cores): the box has settled (draft 0.0231 for
    # the ideal 0.02, within a cell; measured 2026-12-17), 1.0 s cost twice as much
    res = V.flotation.run(dims=(3,), density_ratios=(0.5,), cells_per_size_3d=4, duration_3d_s=0.6,
                          sound_speed_3d_m_s=15.0, size_m=SIZE)
    assert res["cases"][0]["dim"] == 3
    assert_checks_pass(res, {"draft_within_one_cell_3d", "upright_3d", "stable_3d", "sound_speed_10x_flow_3d"})
    c = res["cases"][0]
    assert abs(c["draft"] - 0.5 * SIZE) < SIZE / 4, c
    assert c["tilt_max_settled_rad"] < 0.05, c


# ----------------------------------------------------------------------------------------------
# rigidity
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dim, cells, duration", [(2, 6, 0.3), (3, 4, 0.2)])
def test_rigidity_pairwise_distances(dim, cells, duration):
    r = V.rigidity.run_single_dim(dim=dim, cells_per_size=cells, duration_s=duration,
                                  pool_width_size=6.0 if dim == 2 else 4.0)
    assert_checks_pass(r, {f"rigid_{dim}d", f"rotated_{dim}d", f"stable_{dim}d"})
    assert r["params"]["n_body_particles"] > 50
    # every pairwise distance within 1e-3 of its initial value (float32 positions)
    assert max(r["max_rel_distance_error"]) < 1e-3
    # the body really tumbled in the fluid, and the fluid braked it
    assert r["accumulated_rotation_rad"][-1] > 0.5
    assert max(r["angle_from_initial_rad"]) > 0.4
    omega = r["angular_speed_rad_s"]
    assert omega[0] == pytest.approx(30.0, rel=1e-4)  # the default spin (rad/s)
    assert omega[-1] < 0.5 * omega[0]


# ----------------------------------------------------------------------------------------------
# buoyant rise
# ----------------------------------------------------------------------------------------------
RADIUS, G_RISE = 0.02, 60.0  # m, m/s^2: the case's ball and gravity


def ideal_cylinder(ratio, drag_coefficient=1.0):
    """(a0, v_t) of an inviscid 2D cylinder of added-mass coefficient 1 rising from rest."""
    a0 = G_RISE * (1 - ratio) / (1 + ratio)
    v_t = math.copysign(math.sqrt(math.pi * RADIUS * G_RISE * abs(1 - ratio) / drag_coefficient), 1 - ratio)
    return a0, v_t


@pytest.fixture(scope="module")
def buoyant_rise():
    # ~40 s: 0.96 and 1.28 cells per ball radius, both couplings; 1.25 is heavier than the fluid
    return V.buoyant_rise.run(resolutions=(48, 64), density_ratios=(0.16, 0.56, 1.25), duration_s=0.15,
                              radius_m=RADIUS, gravity_m_s2=G_RISE)


def test_buoyant_rise_checks(buoyant_rise):
    assert_checks_pass(buoyant_rise, {"lighter_rises_faster_shared_res48", "light_balls_rise_two_phase_res64",
                                      "stable_two_phase_res64", "finer_grid_rises_faster_shared",
                                      "two_phase_rises_faster_res64"})
    lines = V.summary_lines("buoyant_rise", buoyant_rise)
    assert sum(line.startswith("buoyant_rise ") for line in lines) == 12
    assert not any("[FAIL]" in line for line in lines)


def test_buoyant_rise_against_the_ideal_cylinder(buoyant_rise):
    cases = {(c["coupling"], c["resolution"], c["density_ratio"]): c for c in buoyant_rise["cases"]}
    assert len(cases) == 12
    for (coupling, res, ratio), c in cases.items():
        a0, v_t = ideal_cylinder(ratio)
        assert c["ideal_initial_acceleration_m_s2"] == pytest.approx(a0)
        assert c["terminal_speed_m_s"] == pytest.approx(v_t)
        assert not c["unstable"], c
        # the ball stands for the fluid it displaces: about pi r^2 (lattice counts at ~1 cell/radius)
        assert c["ball_area_m2"] == pytest.approx(math.pi * RADIUS**2, rel=0.25)
        # slower than the ideal inviscid rise or sink, in the right direction, never faster
        assert 0 < c["mean_rise_speed_m_s"] / v_t < 1, c
        assert 0 < c["initial_acceleration_m_s2"] / a0 < 1, c
    for coupling in ("shared", "two_phase"):
        for res in (48, 64):
            light, mid, heavy = (cases[coupling, res, r] for r in (0.16, 0.56, 1.25))
            assert light["rise_m"] > mid["rise_m"] > 0.005
            assert heavy["rise_m"] < -0.005  # sinks
    # the shared coupling's fidelity limit: far slower than the ideal, faster on the finer grid
    c = cases["shared", 64, 0.56]
    assert c["cells_per_radius"] == pytest.approx(1.28)
    assert c["mean_rise_speed_m_s"] < 0.5 * ideal_cylinder(0.56)[1]
    assert c["mean_rise_speed_m_s"] > 1.3 * cases["shared", 48, 0.56]["mean_rise_speed_m_s"]
    # two_phase gives the ball its own momentum: it rises and sinks faster (measured 1.85-5.9x),
    # with an initial acceleration nearer the ideal
    for res in (48, 64):
        for ratio in (0.56, 1.25):
            two, one = cases["two_phase", res, ratio], cases["shared", res, ratio]
            assert abs(two["mean_rise_speed_m_s"]) > 1.5 * abs(one["mean_rise_speed_m_s"]), (two, one)
            assert one["initial_acceleration_m_s2"] / one["ideal_initial_acceleration_m_s2"] \
                < two["initial_acceleration_m_s2"] / two["ideal_initial_acceleration_m_s2"]


def test_buoyant_rise_plot(buoyant_rise, tmp_path):
    V.plot_case("buoyant_rise", json.loads(json.dumps(V.to_json(buoyant_rise))), tmp_path / "rise.png")
    assert (tmp_path / "rise.png").stat().st_size > 10_000


# ----------------------------------------------------------------------------------------------
# registry, JSON and the recipe
# ----------------------------------------------------------------------------------------------
def test_registry_and_json_helpers():
    assert list(V.CASES) == ["dam_break", "hydrostatic", "flotation", "rigidity", "buoyant_rise"]
    for name, case in V.CASES.items():
        assert case.name == name and case.run is getattr(V, name).run
    with pytest.raises(ValueError, match="unknown validation case 'nope'; valid: .*dam_break"):
        V.get_case("nope")
    with pytest.raises(ValueError, match="unknown validation case"):
        V.plot_case("nope", {}, "unused.png")
    out = V.to_json({"a": np.float32(1.5), "b": np.arange(3), "_private": 1, "c": [np.bool_(True)],
                     "d": float("nan")})
    assert out == {"a": 1.5, "b": [0, 1, 2], "c": [True], "d": None}
    dt, substeps = time_step(0.005, dx=0.001, sound_speed=30.0, flow_speed=2.0, cfl=0.4)
    assert dt * substeps == pytest.approx(0.005)
    assert (30.0 + 2.0) * dt / 0.001 <= 0.4 + 1e-12


def test_simulator_knows_nothing_of_validation():
    for path in (REPO / "fsc_torchrl" / "sim").glob("*.py"):
        text = path.read_text()
        assert "validation import" not in text and "import validation" not in text, path
    assert not (REPO / "fsc_torchrl" / "sim" / "validation.py").exists()


def test_recipe_end_to_end(tmp_path):
    cmd = [sys.executable, str(REPO / "recipes" / "validate_physics.py"), "case=rigidity", f"out_dir={tmp_path}",
           "case.dims=[2]", "case.cells_per_size=4", "case.duration_s=0.05", "fast_compile=true"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = json.loads((tmp_path / "rigidity.json").read_text())
    assert data["case"] == "rigidity" and data["params"]["cells_per_size"] == 4
    assert data["runs"][0]["max_error"] < 1e-3
    assert (tmp_path / "rigidity.png").stat().st_size > 10_000
    assert "rigidity 2D: max relative pairwise distance error" in proc.stdout
    # Hydra neither changed directory nor left its own files behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rigidity.json", "rigidity.png"]
