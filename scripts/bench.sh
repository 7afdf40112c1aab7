#!/usr/bin/env bash
# Set up .venv (if needed), install the project, and run the default benchmark:
#   1. the LASA handwriting benchmark (protocol lasa-rollouts-v4) on all 30 shapes;
#   2. the MuJoCo suite: every task on both arms, perfect and none (baseline) teachers,
#      3 seeds each, on both cores, without recordings;
#   3. the static report of both, results/report/report.md;
#   4. the README's tables, printed from these results (scripts/readme_tables.py).
# Results go to results/ (lasa.json, lasa-plots/, suite/*.json, suite.json, report/,
# machine.json: the date, the cores and the load average before and after).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p results
load() { cut -d' ' -f1-3 /proc/loadavg; }
before=$(load)
t0=$(date +%s)
.venv/bin/lmds-bench lasa --json results/lasa.json --plots results/lasa-plots
.venv/bin/lmds-bench suite --out results/suite --json results/suite.json
.venv/bin/lmds-bench report results --out results/report
cat > results/machine.json <<JSON
{"date": "$(date -u +%Y-%m-%dT%H:%MZ)", "cores": $(nproc), "load_before": "$before",
 "load_after": "$(load)", "wall_s": $(( $(date +%s) - t0 ))}
JSON
.venv/bin/python scripts/readme_tables.py results
