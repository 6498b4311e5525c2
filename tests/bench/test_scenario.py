"""The iros2022 scenario protocol and `tigris-companion scenario`."""

from __future__ import annotations

import numpy as np
from scipy import stats

from tigris_companion.belief.grid import BeliefGrid
from tigris_companion.bench import ablation, iros2022
from tigris_companion.cli import main
from tigris_companion.config import load_mission


def test_scenario_is_a_mission_with_the_papers_stated_parameters():
    """The paper states: 5000 x 5000 m, 50 m cells, budget 6000 m, pitch 65 deg, 1-12 centroids."""
    s = iros2022.scenario(11)
    m = s.mission()
    area = m.area_en_m
    assert np.ptp(area[:, 0]) == 5000.0 and np.ptp(area[:, 1]) == 5000.0
    assert m.grid.cell_size_m == 50.0 and m.vehicle.budget_m == 6000.0
    assert m.camera.pitch_from_nadir_deg == 65.0
    assert 1 <= s.n_centroids <= 12 and len(m.prior.gaussians) == s.n_centroids
    for g in m.prior.gaussians:
        assert iros2022.PEAK[0] <= g.peak <= iros2022.PEAK[1]
        assert iros2022.SIGMA_M[0] <= g.sigma_m <= iros2022.SIGMA_M[1]
    assert m.planner.seed == 11
    assert BeliefGrid.from_mission(m).geometry.shape == (100, 100)


def test_same_seed_same_file_and_seeds_are_independent():
    assert iros2022.scenario(4).text == iros2022.scenario(4).text
    assert iros2022.scenario(4).text != iros2022.scenario(5).text


def test_centroid_count_is_uniform_over_1_to_12():
    """Chi-squared goodness of fit at fixed seeds 0..1199 (100 expected per count)."""
    counts = np.bincount([iros2022.draw_gaussians(seed)[1] for seed in range(1200)], minlength=13)[1:]
    assert counts.sum() == 1200
    assert stats.chisquare(counts).pvalue > 0.001


def test_groups_follow_table_one():
    assert [iros2022.group_of(n) for n in (1, 3, 4, 6, 7, 9, 10, 12)] == ["1-3", "1-3", "4-6", "4-6", "7-9", "7-9", "10-12", "10-12"]


def test_scenario_command_writes_a_loadable_mission(tmp_path, capsys):
    out = tmp_path / "s" / "scenario.yaml"
    assert main(["scenario", "--protocol", "iros2022", "--seed", "7", "--out", str(out)]) == 0
    assert out.read_text() == iros2022.scenario(7).text
    assert load_mission(out).name == "iros2022-seed-7"
    assert "scenario 7" in capsys.readouterr().out


def test_prior_ranges_can_be_replaced_keeping_the_rest_of_the_draw():
    """A sensitivity study changes only the sigmas and the background: same counts, centres and peaks."""
    for seed in range(30):
        base, n = iros2022.draw_gaussians(seed)
        narrow, n2 = iros2022.draw_gaussians(seed, sigma_m=(200.0, 300.0))
        assert n2 == n
        assert [g["center_en_m"] for g in narrow] == [g["center_en_m"] for g in base]
        assert [g["peak"] for g in narrow] == [g["peak"] for g in base]
        assert all(200.0 <= g["sigma_m"] <= 300.0 for g in narrow)
    prior = iros2022.scenario(3, sigma_m=(200.0, 300.0), background=1e-6).mission().prior
    assert prior.background_probability == 1e-6


def test_ablation_runs_the_chosen_variants_against_rig_tree(capsys):
    assert ablation.main(["--trials", "4", "--max-centroids", "12", "--planning-time", "0.05", "--variants", "tigris",
                          "--sigma-m", "200", "300", "--background", "1e-6"]) == 0
    out = capsys.readouterr().out
    assert "4 scenarios" in out and "sigma 200-300 m, background 1e-06" in out
    assert "| rig-tree |" in out and "| tigris |" in out and "| informed+node |" not in out


def test_ia_tigris_scenarios_draw_inside_the_authors_ranges():
    """ia-tigris/ia-tigris src/ipp_metrics/config/mc_test_random.yaml: 4-20 targets, sigma 2-15 cells,
    confidence 0.05-0.5, budget 15000, drone_speed 50, planning_time 10; a random start per trial."""
    from tigris_companion.bench import ia_tigris

    counts, starts = set(), set()
    for seed in range(40):
        m = ia_tigris.scenario(seed).mission()
        g = m.prior.gaussians
        counts.add(len(g))
        assert 4 <= len(g) <= 20
        assert all(2 * 50.0 <= x.sigma_m <= 15 * 50.0 and 0.05 <= x.peak <= 0.5 for x in g)
        assert m.vehicle.budget_m == 15000.0 and m.vehicle.airspeed_m_s == 50.0 and m.planner.planning_time_s == 10.0
        s = m.vehicle.start
        assert max(abs(s.east_m), abs(s.north_m)) <= 2000.0
        starts.add((s.east_m, s.north_m))
        assert ia_tigris.group_of(len(g)) in {f"{lo}-{hi}" for lo, hi in ia_tigris.GROUPS}
    assert len(counts) > 8 and len(starts) == 40
    assert ia_tigris.scenario(7).text == ia_tigris.scenario(7).text
