"""`tigris-companion bench`: outputs, agreement with `plan`, executors, resume, the report's statistics.

Every bench here is iteration-limited (deterministic), so results can be compared exactly; no test
asserts on timing.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from tigris_companion.bench import ratio, report, workload
from tigris_companion.bench.iros2022 import scenario
from tigris_companion.bench.runner import BenchConfig, run_bench
from tigris_companion.bench.trial import RESULT_FIELDS, TrialSpec, run_trial
from tigris_companion.cli import main
from tigris_companion.errors import ExitCode
from tigris_companion.planning.limit import PlanningLimit
from tigris_companion.planning.plan import run_planner
from tigris_companion.planning.problem import Problem

PLANNERS = ("tigris", "rig-tree", "lawnmower")
DETERMINISTIC = ("seed", "n_centroids", "group", "planner", "reward", "internal_reward", "length_m", "iterations", "tree_size")


def _config(out, trials=2, jobs=1, cluster=None, iterations=4):
    return BenchConfig("iros2022", trials, 3, PLANNERS, PlanningLimit(iterations=iterations), 0.25, out, jobs, cluster)


def _rows(folder):
    with open(folder / "results.csv", newline="") as f:
        return sorted(csv.DictReader(f), key=lambda r: (int(r["seed"]), r["planner"]))


def _anytime(folder):
    with open(folder / "anytime.csv", newline="") as f:
        return sorted((r["seed"], r["planner"], float(r["at"]), r["reward"]) for r in csv.DictReader(f))


def _deterministic(folder):
    return [{k: r[k] for k in DETERMINISTIC} for r in _rows(folder)], _anytime(folder)


@pytest.fixture(scope="module")
def serial_bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    run_bench(_config(out), show_progress=False)
    return out


def test_bench_command_writes_every_output(tmp_path, capsys):
    out = tmp_path / "b"
    code = main(["bench", "--protocol", "iros2022", "--trials", "1", "--planning-iterations", "2", "--planners", "tigris,lawnmower",
                 "--seed", "5", "--out", str(out)])
    assert code == 0
    rows = _rows(out)
    assert [r["planner"] for r in rows] == ["lawnmower", "tigris"]
    assert tuple(rows[0]) == RESULT_FIELDS
    tig = rows[1]
    assert int(tig["iterations"]) == 2 and int(tig["tree_size"]) > 1 and float(tig["reward"]) > 0
    assert float(tig["iterations_per_s"]) > 0 and float(tig["nodes_per_s"]) > 0 and float(tig["peak_memory_mb"]) > 10
    assert rows[0]["iterations_per_s"] == ""  # the lawnmower has no iterations
    assert (out / "anytime.png").read_bytes()[:4] == b"\x89PNG"
    table = (out / "table.md").read_text()
    assert "| planner | n = 1-3 | n = 4-6 | n = 7-9 | n = 10-12 | overall |" in table
    assert "percent difference vs Lawnmower" in table and "iterations/s" in table
    assert "2 planner run(s) now, 0 already done" in capsys.readouterr().out


def test_cpu_clock_limits_planning_by_cpu_time(tmp_path):
    """--clock cpu: the search stops on this process's CPU time; the row says which clock ran."""
    cfg = BenchConfig("iros2022", 1, 0, ("tigris",), PlanningLimit(time_s=0.2), 0.1, tmp_path, clock="cpu")
    run_bench(cfg, show_progress=False)
    (row,) = _rows(tmp_path)
    assert row["clock"] == "cpu" and float(row["planning_time_s"]) >= 0.2 and float(row["cpu_time_s"]) >= 0.2
    assert [float(at) for _, _, at, _ in _anytime(tmp_path)] == [0.1, 0.2]


def test_bench_reward_is_the_plan_commands_reward(serial_bench):
    """A bench trial and `run_planner` on the same scenario, seed and iterations give the same plan."""
    rows = _rows(serial_bench)
    for r in rows:
        problem = Problem.from_mission(scenario(int(r["seed"])).mission())
        plan = run_planner(problem, r["planner"], seed=int(r["seed"]), limit=PlanningLimit(iterations=4))
        assert float(r["reward"]) == plan.reward, r["planner"]
        assert int(r["tree_size"]) == plan.tree_size


def test_frame_evaluator_and_near_loop_reach_the_trial():
    """--evaluator frames makes `reward` (and the anytime curve) the frame evaluator's; --near-loop reaches
    the search: with `fast` the trial is run_planner's plan on a mission that says `near_loop: fast`."""
    from tigris_companion.planning.evaluate import evaluate_frames

    mission = scenario(3).mission()
    fast_mission = mission.model_copy(update={"planner": mission.planner.model_copy(update={"near_loop": "fast"})})
    rows = {}
    for planner in ("tigris", "lawnmower"):
        res = run_trial(TrialSpec("iros2022", 3, planner, PlanningLimit(iterations=8), (4.0, 8.0), near_loop="fast", evaluator="frames"))
        row = rows[planner] = res.row
        assert row["reward"] == row["reward_frames"] != row["reward_pieces"]
        assert row["evaluator"] == "frames" and row["near_loop"] == ("fast" if planner == "tigris" else "")
        problem = Problem.from_mission(fast_mission)
        plan = run_planner(problem, planner, seed=3, limit=PlanningLimit(iterations=8))
        assert row["reward_frames"] == pytest.approx(evaluate_frames(problem, plan.poses_enu), rel=1e-12)
        assert row["reward_frames"] == pytest.approx(plan.frame_reward, rel=1e-12)
        assert row["reward_pieces"] == plan.reward
        assert res.anytime[-1] == (8.0, row["reward_frames"])
    paper = run_trial(TrialSpec("iros2022", 3, "tigris", PlanningLimit(iterations=8), (8.0,), near_loop="paper")).row
    assert paper["tree_size"] == run_planner(Problem.from_mission(mission), "tigris", seed=3, limit=PlanningLimit(iterations=8)).tree_size
    assert paper["tree_size"] != rows["tigris"]["tree_size"]


def test_anytime_checkpoints_are_the_best_path_at_those_iterations(serial_bench):
    """In iteration mode the checkpoint at k iterations is the best path of a k-iteration run."""
    at_k = {(int(s), p, at): float(rew) for s, p, at, rew in _anytime(serial_bench)}
    problem = Problem.from_mission(scenario(3).mission())
    for k in (1, 2, 3, 4):
        plan = run_planner(problem, "tigris", seed=3, limit=PlanningLimit(iterations=k))
        assert at_k[(3, "tigris", float(k))] == plan.reward


@pytest.mark.slow
def test_process_pool_gives_the_same_results(serial_bench, tmp_path):
    run_bench(_config(tmp_path, jobs=2), show_progress=False)
    assert _deterministic(tmp_path) == _deterministic(serial_bench)


@pytest.mark.slow
def test_dask_cluster_gives_the_same_results(serial_bench, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        run_bench(_config(tmp_path, cluster=cluster.scheduler_address), show_progress=False)
    assert _deterministic(tmp_path) == _deterministic(serial_bench)


@pytest.mark.slow
def test_unreachable_cluster_is_a_readable_error(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "tigris_companion.cli", "bench", "--trials", "1", "--planning-iterations", "1",
                           "--out", str(tmp_path / "b"), "--cluster", "tcp://127.0.0.1:9", "--cluster-timeout", "1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == ExitCode.FAILURE
    assert "Traceback" not in proc.stderr and "cluster tcp://127.0.0.1:9" in proc.stderr


def test_interrupted_bench_resumes_without_redoing_trials(serial_bench, tmp_path):
    cfg = _config(tmp_path)
    arrived = []

    def interrupt(result):
        arrived.append(result)
        if len(arrived) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_bench(cfg, show_progress=False, on_result=interrupt)
    assert len(_rows(tmp_path)) == 2
    # A crash mid-write leaves a torn last line: it must be dropped, and that trial redone.
    with open(tmp_path / "results.csv", "a") as f:
        f.write("4,7,7-9,tigr")
    summary = run_bench(cfg, show_progress=False)
    assert (summary.ran, summary.skipped) == (4, 2)
    assert _deterministic(tmp_path) == _deterministic(serial_bench)
    assert run_bench(cfg, show_progress=False).ran == 0  # all done: only the report is rewritten


def test_more_trials_extend_an_existing_bench(serial_bench, tmp_path):
    run_bench(_config(tmp_path, trials=1), show_progress=False)
    summary = run_bench(_config(tmp_path, trials=2), show_progress=False)
    assert (summary.ran, summary.skipped) == (3, 3)
    assert _deterministic(tmp_path) == _deterministic(serial_bench)


def test_other_settings_in_the_same_folder_are_refused(serial_bench, capsys):
    code = main(["bench", "--trials", "2", "--planning-iterations", "9", "--seed", "3", "--out", str(serial_bench)])
    assert code == ExitCode.USAGE
    assert "other settings" in capsys.readouterr().err


def test_unknown_planner_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["bench", "--trials", "1", "--planners", "tigris,a-star"])
    assert info.value.code == ExitCode.USAGE
    assert "a-star" in capsys.readouterr().err


def test_table_statistics_match_scipy():
    """Means, SDs, percent difference and the one-sided Welch p of table.md, on made-up rewards, per evaluator."""
    rng = np.random.default_rng(0)
    by_key = {"reward_pieces": (rng.normal(430, 120, 30), rng.normal(360, 130, 30)),
              "reward_frames": (rng.normal(330, 90, 30), rng.normal(300, 100, 30))}
    rows = []
    for planner, col in (("tigris", 0), ("rig-tree", 1)):
        for k in range(30):
            rows.append({"seed": k, "planner": planner, "group": "1-3" if k < 10 else "4-6", "iterations": 1,
                         "tree_size": 1, "iterations_per_s": 1.0, "nodes_per_s": 1.0, "planning_time_s": 1.0,
                         "wall_time_s": 1.0, "cpu_time_s": 1.0, "peak_memory_mb": 1.0,
                         **{key: float(v[col][k]) for key, v in by_key.items()}})
    table = report.table_md(rows, ["tigris", "rig-tree"], "t")
    sections = table.split("## Speed")[0].split("## Reward under the ")[1:]
    assert [s.split()[0] for s in sections] == ["piece", "frame"]
    for section, (a, b) in zip(sections, by_key.values()):
        p = stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue
        overall = {line.split("|")[1].strip(): line.split("|")[-2].strip() for line in section.splitlines()
                   if line.startswith("| ")}
        assert overall["TIGRIS"] == f"{a.mean():.2f} ± {a.std(ddof=1):.2f}"
        assert overall["percent difference vs RIG-tree"] == f"{100 * (a.mean() - b.mean()) / b.mean():.1f} %"
        assert overall["p (one-sided Welch t, TIGRIS > RIG-tree)"] == (f"{p:.2e}" if p < 1e-3 else f"{p:.4f}")
        assert overall["scenarios"] == "30"
        paired = stats.ttest_rel(a, b, alternative="greater").pvalue
        assert overall["p (one-sided paired t on the same scenarios)"] == (f"{paired:.2e}" if paired < 1e-3 else f"{paired:.4f}")
        assert overall["scenarios where TIGRIS > RIG-tree"] == f"{int(np.sum(a > b))} / 30"


def test_trial_rejects_an_unknown_planner():
    with pytest.raises(ValueError, match="unknown planner"):
        run_trial(TrialSpec("iros2022", 0, "a-star", PlanningLimit(1.0), ()))


def test_workload_repeats_identical_trees(capsys):
    """The fixed workload compares commits on the same trees: every repeat must build the same one."""
    problem = Problem.from_mission(scenario(2).mission())
    runs = [workload.cpu_time_s(problem, "tigris", 2, 8) for _ in range(2)]
    assert runs[0][1:] == runs[1][1:] and runs[0][1] > 1
    workload.main(["--planning-iterations", "3", "--seeds", "2", "--repeats", "1", "--planners", "rig-tree"])
    out = capsys.readouterr().out
    assert "rig-tree seed   2:" in out and "3 iterations" in out


def _bench_folder(folder, time_limit_s, finals, anytime):
    """A bench folder holding TIGRIS rows: finals {seed: reward}, anytime {(seed, at): reward}."""
    folder.mkdir()
    (folder / "bench.json").write_text(json.dumps({"time_limit_s": time_limit_s}))
    with open(folder / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=RESULT_FIELDS, lineterminator="\n")
        w.writeheader()
        for seed, reward in finals.items():
            w.writerow({k: 0 for k in RESULT_FIELDS} | {"seed": seed, "planner": "tigris", "reward": reward})
    with open(folder / "anytime.csv", "w", newline="") as f:
        f.write("seed,planner,at,reward\n")
        for (seed, at), reward in anytime.items():
            f.write(f"{seed},tigris,{at},{reward}\n")


def test_ratio_reports_both_ratios_and_the_curve(tmp_path, capsys):
    _bench_folder(tmp_path / "short", 5.0, {0: 90.0, 1: 80.0}, {})
    _bench_folder(tmp_path / "long", 30.0, {0: 100.0, 1: 100.0},
                  {(0, 1.0): 50.0, (1, 1.0): 70.0, (0, 5.0): 95.0, (1, 5.0): 85.0, (0, 5.5): 96.0, (1, 5.5): 86.0})
    assert ratio.main([str(tmp_path / "short"), str(tmp_path / "long")]) == 0
    out = capsys.readouterr().out
    assert "separate runs: mean 85.00 at 5 s, 100.00 at 30 s: ratio 85.0 %" in out
    assert "at its 5 s checkpoint: ratio 90.0 %" in out
    assert "% of its final mean at: 1 s 60.0, 5 s 90.0" in out and "5.5 s" not in out
