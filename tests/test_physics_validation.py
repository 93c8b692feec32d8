"""Physics validation at small resolution (fsc_torchrl.sim.validation; issue: physics validation).

Each case runs once per module (fixtures) and several tests assert its invariants. The
paper-quality runs are ``python recipes/validate_physics.py case=<name>`` (outputs in
docs/validation/).
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fsc_torchrl.sim import validation as V

REPO = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------------------------
# dam break
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dam_break():
    return V.dam_break(cells_per_a=16, duration_s=0.25)


def test_dam_break_front_speed_below_shallow_water_bound(dam_break):
    c = dam_break["comparison"]
    bound = 2.0 * math.sqrt(dam_break["g"] * 2.0 * dam_break["a"])
    assert c["shallow_water_bound_m_s"] == pytest.approx(bound)
    assert 0.5 * bound < c["max_front_speed_m_s"] < bound
    # nearly incompressible: the speed of sound is >= 10x every particle speed
    assert dam_break["params"]["sound_speed_m_s"] >= 10 * max(dam_break["max_particle_speed"])


def test_dam_break_front_advances_to_a_plausible_distance(dam_break):
    a = dam_break["a"]
    front = np.asarray(dam_break["front"])
    t = np.asarray(dam_break["t"])
    assert t[-1] >= 0.25
    assert front[0] == pytest.approx(a, rel=0.02)
    dx = dam_break["params"]["dx_m"]
    assert np.all(np.diff(front) > -dx), "the front must not retreat by a cell"
    # T = t sqrt(2g/a) = 4.6 at 0.25 s: Martin & Moyce measured Z ~ 5.5-6; inviscid codes run ahead
    z_end = front[-1] / a
    assert 4.5 < z_end < 8.0
    for e in dam_break["comparison"]["front_Z_at_T"]:
        assert abs(e["Z_sim"] - e["Z_martin_moyce_approx"]) < 0.6, e
    height = np.asarray(dam_break["height"])
    assert height[0] == pytest.approx(2 * a, rel=0.02)
    assert height[-1] < 0.6 * height[0]


def test_dam_break_plot(dam_break, tmp_path):
    path = tmp_path / "dam_break.png"
    V.plot_case("dam_break", dam_break, path)
    assert path.stat().st_size > 10_000
    # the JSON form (private snapshot data dropped) plots too
    V.plot_case("dam_break", json.loads(json.dumps(V.to_json(dam_break))), tmp_path / "from_json.png")


# ----------------------------------------------------------------------------------------------
# hydrostatics
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hydrostatic():
    return V.hydrostatic(cells_per_depth=16, duration_s=1.5)


def test_hydrostatic_pressure_profile(hydrostatic):
    fit = hydrostatic["fit"]
    assert fit["slope_rel_error"] < 0.1, fit
    assert fit["max_profile_error_rel"] < 0.15, fit
    # the fitted line meets p = 0 within a cell of the measured free surface
    dx = hydrostatic["params"]["dx_m"]
    assert abs(fit["fitted_surface_m"] - hydrostatic["free_surface_height_m"]) < dx


def test_hydrostatic_mass_conserved_exactly(hydrostatic):
    mass = hydrostatic["total_mass"]
    assert all(m == mass[0] for m in mass)
    assert len(set(hydrostatic["n_active"])) == 1
    par = hydrostatic["params"]
    expected = par["density_kg_m3"] * par["depth_m"] * par["width_m"]  # kg per metre of depth (2D)
    assert mass[0] == pytest.approx(expected, rel=1e-6)


def test_hydrostatic_kinetic_energy_decays(hydrostatic):
    ke = np.asarray(hydrostatic["kinetic_energy"])
    assert ke.max() > 0
    assert ke[-1] < 0.01 * ke.max()
    assert hydrostatic["params"]["sound_speed_m_s"] >= 10 * max(hydrostatic["max_particle_speed"])


def test_hydrostatic_plot(hydrostatic, tmp_path):
    V.plot_case("hydrostatic", hydrostatic, tmp_path / "hydrostatic.png")
    assert (tmp_path / "hydrostatic.png").stat().st_size > 10_000


# ----------------------------------------------------------------------------------------------
# flotation
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def flotation_2d():
    return V.flotation(dims=(2,), density_ratios=(0.3, 0.5, 0.8), cells_per_size=5, duration_s=2.5)


def test_flotation_2d_draft_within_one_cell_and_upright(flotation_2d):
    cases = flotation_2d["cases"]
    assert [c["density_ratio"] for c in cases] == [0.3, 0.5, 0.8]
    for c in cases:
        assert abs(c["draft"] - c["density_ratio"] * c["size"]) < c["dx"], c
        assert c["tilt_max_settled_rad"] < 0.05, c
    drafts = [c["draft"] for c in cases]
    assert drafts == sorted(drafts), "heavier boxes must float deeper"
    assert flotation_2d["checks"]["sound_speed_10x_flow_2d"]["passed"]


def test_flotation_2d_no_fluid_seeps_into_bodies_and_draft_within_half_a_cell(flotation_2d):
    # rigid particles answer compression with the fluid's pressure, so fluid stays out of the
    # boxes and the drafts are far tighter than the one-cell bound
    for c in flotation_2d["cases"]:
        assert c["fluid_in_body_final"] <= 0.02 * c["body_particles"], c
        assert abs(c["draft"] - c["density_ratio"] * c["size"]) < 0.5 * c["dx"], c


def test_flotation_2d_two_phase_coupling_floats_at_the_same_drafts():
    # the two-phase coupling shares the pressure by volume: Archimedes holds as with one field
    res = V.flotation(dims=(2,), density_ratios=(0.3, 0.8), cells_per_size=5, duration_s=2.5,
                      rigid_coupling="two_phase")
    assert res["params"]["rigid_coupling"] == "two_phase"
    for c in res["cases"]:
        assert abs(c["draft"] - c["density_ratio"] * c["size"]) < 0.5 * c["dx"], c
        assert c["tilt_max_settled_rad"] < 0.05, c
        assert c["fluid_in_body_final"] <= 0.02 * c["body_particles"], c
    assert res["all_checks_passed"], res["checks"]


def test_flotation_plot(flotation_2d, tmp_path):
    V.plot_case("flotation", flotation_2d, tmp_path / "flotation.png")
    assert (tmp_path / "flotation.png").stat().st_size > 10_000


def test_flotation_3d_draft_within_one_cell_and_upright():
    # ~50 s with fast_compile on 2 shared cores
    res = V.flotation(dims=(3,), density_ratios=(0.5,), cells_per_size_3d=4, duration_3d_s=1.0,
                      sound_speed_3d_m_s=15.0)
    (c,) = res["cases"]
    assert c["dim"] == 3
    assert abs(c["draft"] - c["density_ratio"] * c["size"]) < c["dx"], c
    assert c["tilt_max_settled_rad"] < 0.05, c
    assert res["checks"]["stable_3d"]["passed"] and res["checks"]["sound_speed_10x_flow_3d"]["passed"]


# ----------------------------------------------------------------------------------------------
# rigidity
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dim, cells, duration", [(2, 6, 0.3), (3, 4, 0.2)])
def test_rigidity_pairwise_distances(dim, cells, duration):
    r = V.rigidity_single_dim(dim=dim, cells_per_size=cells, duration_s=duration,
                              pool_width_size=6.0 if dim == 2 else 4.0)
    assert r["params"]["n_body_particles"] > 50
    assert r["max_error"] < 1e-3
    # the body really tumbled in the fluid, and the fluid braked it
    assert r["total_rotation_rad"] > 0.5
    assert r["max_angle_from_initial_rad"] > 0.4
    omega = r["angular_speed_rad_s"]
    assert omega[-1] < 0.5 * omega[0]
    assert r["checks"][f"stable_{dim}d"]["passed"]


# ----------------------------------------------------------------------------------------------
# buoyant rise
# ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def buoyant_rise():
    # ~40 s: 0.96 and 1.28 cells per ball radius, both couplings; 1.25 is heavier than the fluid
    return V.buoyant_rise(resolutions=(48, 64), density_ratios=(0.16, 0.56, 1.25), duration_s=0.15)


def test_buoyant_rise_checks_and_physics(buoyant_rise):
    assert buoyant_rise["all_checks_passed"], buoyant_rise["checks"]
    assert {"lighter_rises_faster_shared_res48", "light_balls_rise_two_phase_res64", "stable_two_phase_res64",
            "finer_grid_rises_faster_shared", "two_phase_rises_faster_res64"} <= set(buoyant_rise["checks"])
    cases = {(c["coupling"], c["resolution"], c["density_ratio"]): c for c in buoyant_rise["cases"]}
    assert len(cases) == 12
    for coupling in ("shared", "two_phase"):
        for res in (48, 64):
            light, mid, heavy = (cases[coupling, res, r] for r in (0.16, 0.56, 1.25))
            assert light["rise_m"] > mid["rise_m"] > 0.005
            assert heavy["rise_m"] < -0.005 and heavy["mean_rise_speed_m_s"] < 0, heavy  # sinks
            assert not any(c["unstable"] for c in (light, mid, heavy))
            # the ball stands for the fluid it displaces: about pi r^2 (lattice counts at ~1 cell/radius)
            assert light["ball_area_m2"] == pytest.approx(math.pi * 0.02**2, rel=0.25)
    heavy = cases["shared", 64, 1.25]
    assert heavy["terminal_speed_m_s"] < 0 and heavy["ideal_initial_acceleration_m_s2"] < 0
    # the shared coupling's fidelity limit: far slower than the ideal inviscid rise, faster on the finer grid
    c = cases["shared", 64, 0.56]
    assert c["cells_per_radius"] == pytest.approx(1.28)
    assert 0 < c["speed_over_terminal"] < 0.5 and 0 < c["accel_over_ideal"] < 1
    assert c["ideal_initial_acceleration_m_s2"] == pytest.approx(60 * 0.44 / 1.56)
    assert c["terminal_speed_m_s"] == pytest.approx(math.sqrt(math.pi * 0.02 * 60 * 0.44))
    assert c["mean_rise_speed_m_s"] > 1.3 * cases["shared", 48, 0.56]["mean_rise_speed_m_s"]
    # two_phase gives the ball its own momentum: it rises and sinks faster (measured 1.85-5.9x),
    # with an initial acceleration nearer the ideal, never above it
    for res in (48, 64):
        for ratio in (0.56, 1.25):
            two, one = cases["two_phase", res, ratio], cases["shared", res, ratio]
            assert abs(two["mean_rise_speed_m_s"]) > 1.5 * abs(one["mean_rise_speed_m_s"]), (two, one)
            assert one["accel_over_ideal"] < two["accel_over_ideal"] < 1.0
    lines = V.summary_lines("buoyant_rise", buoyant_rise)
    assert sum(line.startswith("buoyant_rise ") for line in lines) == 12
    assert not any("[FAIL]" in line for line in lines)


def test_buoyant_rise_plot(buoyant_rise, tmp_path):
    V.plot_case("buoyant_rise", json.loads(json.dumps(V.to_json(buoyant_rise))), tmp_path / "rise.png")
    assert (tmp_path / "rise.png").stat().st_size > 10_000


# ----------------------------------------------------------------------------------------------
# registry, JSON and the recipe
# ----------------------------------------------------------------------------------------------
def test_registry_and_json_helpers():
    assert set(V.CASES) == {"dam_break", "hydrostatic", "flotation", "rigidity", "buoyant_rise"}
    out = V.to_json({"a": np.float32(1.5), "b": np.arange(3), "_private": 1, "c": [np.bool_(True)],
                     "d": float("nan")})
    assert out == {"a": 1.5, "b": [0, 1, 2], "c": [True], "d": None}
    dt, substeps = V.time_step(0.005, dx=0.001, sound_speed=30.0, flow_speed=2.0, cfl=0.4)
    assert dt * substeps == pytest.approx(0.005)
    assert (30.0 + 2.0) * dt / 0.001 <= 0.4 + 1e-12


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
