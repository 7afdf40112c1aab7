#!/usr/bin/env bash
# Mutation testing with mutmut 3 (configured in pyproject.toml, [tool.mutmut]; see
# docs/testing.md). Mutates one target at a time and prints the score of each.
#   bash scripts/mutation.sh                 # every target
#   bash scripts/mutation.sh rotations teacher   # some targets (names below)
#   JOBS=2 bash scripts/mutation.sh          # parallel mutants (default 1: shared machine)
# Each mutant runs only the fast tests that reach the mutated function (mutmut records
# which tests call which function in one pass over the test files listed in
# pyproject.toml), stops at the first failure (-x) and has a timeout of 5 x the
# recorded test time + 10 s. Results are kept in mutants/ (git-ignored); a second run
# re-tests only what changed. `.venv/bin/mutmut show NAME` prints a mutant's diff.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  bash scripts/setup.sh '.[dev]'
fi
if ! .venv/bin/python -c "import mutmut, sys; sys.exit(not mutmut.__version__.startswith('3.'))" \
  2>/dev/null; then
  .venv/bin/python -m pip install -q "mutmut>=3.3,<4"
fi
export MUJOCO_GL=${MUJOCO_GL:-disable}
export HYPOTHESIS_PROFILE=mutation  # tests/conftest.py: fewer examples, no shrinking

# target name -> mutant-name globs (module.x_function / module.xǁClassǁmethod)
declare -A GLOBS=(
  [gpmds]="lmds.gpmds.* lmds._gp.* lmds._modulation.* lmds._gpmds_io.*"  # GP-MDS and its parts
  [rollout]="lmds.rollout.*"
  [metrics]="lmds.metrics.*"
  [rotations]="lmds.rotations.*"
  [reach_tracker]="envs.tasks.reach_obstacle_v1.xǁReachTrackerǁ*"
  [polish_tracker]="envs.tasks.polish_v1.xǁPolishTrackerǁ* envs.tasks.polish_v1.x__wrap*"
  [lasa_tracker]="envs.tasks.lasa_arm_v1.xǁLasaTrackerǁ*"
  [episode_rules]="envs.tasks.env.x_arm_obstacle_contact* envs.tasks.env.x_slow_time* envs.tasks.env.x_may_stall* envs.tasks.env.x_episode_end*"
  [teacher]="envs.teaching.teacher.*"
)
ORDER=(rotations rollout metrics gpmds reach_tracker polish_tracker lasa_tracker episode_rules teacher)
if [ "$#" -gt 0 ]; then
  ORDER=("$@")
fi
for name in "${ORDER[@]}"; do
  if [ -z "${GLOBS[$name]:-}" ]; then
    echo "unknown target $name; available: ${!GLOBS[*]}" >&2
    exit 2
  fi
done

mkdir -p mutants
for name in "${ORDER[@]}"; do
  echo "mutating $name (log: mutants/run-$name.log)"
  # shellcheck disable=SC2086  # the globs are split into arguments on purpose
  if ! .venv/bin/mutmut run --max-children "${JOBS:-1}" ${GLOBS[$name]} \
    >"mutants/run-$name.log" 2>&1; then
    echo "mutmut failed on $name; see mutants/run-$name.log" >&2
  fi
done

.venv/bin/python scripts/mutation_score.py "${ORDER[@]}"
