#!/bin/sh
# The issue-14 runs as they ran, on the code of f508102 (later commits change only docs and tests),
# one after another, two workers each, on the CPU clock, the machine shared (load 4-9 on 2 cores).
# A bench resumes in its folder, so a second command with a larger --trials added seeds.
set -x
B="nice -n 10 .venv/bin/tigris-companion bench --clock cpu --jobs 2"
R=docs/benchmark-results/issue14
$B --protocol iros2022 --trials 40 --time-limit 5 --near-loop paper --out $R/iros2022-5s-paper
$B --protocol ia-tigris --trials 20 --time-limit 10 --near-loop paper --out $R/ia-tigris-10s-paper
$B --protocol iros2022 --trials 20 --time-limit 5 --near-loop fast --planners tigris,rig-tree --out $R/iros2022-5s-fast
$B --protocol iros2022 --trials 4 --time-limit 30 --near-loop paper --planners tigris --anytime-step 1 --out $R/iros2022-30s-paper
$B --protocol iros2022 --trials 40 --time-limit 5 --near-loop fast --planners tigris,rig-tree --out $R/iros2022-5s-fast
$B --protocol iros2022 --trials 10 --time-limit 30 --near-loop paper --planners tigris --anytime-step 1 --out $R/iros2022-30s-paper
$B --protocol iros2022 --trials 100 --time-limit 5 --near-loop paper --out $R/iros2022-5s-paper
$B --protocol ia-tigris --trials 50 --time-limit 10 --near-loop paper --out $R/ia-tigris-10s-paper
$B --protocol ia-tigris --trials 100 --time-limit 10 --near-loop paper --out $R/ia-tigris-10s-paper
# at the integration of this session (main after the merges; the planner code of f508102 plus the
# detector's optional false-alarm argument, which the paper's sensor form leaves unchanged), with the
# survey planner now among the defaults:
$B --protocol iros2022 --trials 200 --time-limit 5 --near-loop paper --out $R/iros2022-5s-paper
# branch anytime, after the start-footprint fix (90088d8), one worker, nice 0 (at nice 10 the machine's
# load starved it), for the 5 s / 30 s ratio (docs/performance.md):
.venv/bin/tigris-companion bench --clock cpu --jobs 1 --protocol iros2022 --trials 10 --time-limit 30 --near-loop paper --planners tigris --anytime-step 1 --out $R/iros2022-30s-start-footprint
.venv/bin/tigris-companion bench --clock cpu --jobs 1 --protocol iros2022 --trials 10 --time-limit 5 --near-loop paper --planners tigris --anytime-step 1 --out $R/iros2022-5s-start-footprint
