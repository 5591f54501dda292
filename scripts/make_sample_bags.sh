#!/usr/bin/env bash
# Regenerate the committed sample bags: bags/paper_scenario_1/ and bags/paper_scenario_2/
# (rosbag2 MCAP bags of the simulated ROS loop) and each run's summary.json next to it.
#
#   ./scripts/make_sample_bags.sh            # both scenarios
#   ./scripts/make_sample_bags.sh paper_scenario_2
#
# Each bag is recorded by the demo (`python -m loom_avoid_ros demo --robot-topics`, which runs
# sim, perception_emulator, avoidance and the recorder as processes over DDS, the nodes
# publishing what they publish on a robot), then checked:
# `evaluate` must reproduce the recorded commands and the run's summary, and the bag must stay
# under 2 MB.
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 101) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
unset RMW_IMPLEMENTATION
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
scenarios=("$@")
[ ${#scenarios[@]} -gt 0 ] || scenarios=(paper_scenario_1 paper_scenario_2)
for name in "${scenarios[@]}"; do
  echo "== $name" >&2
  .venv/bin/python -m loom_avoid_ros demo --scenario "$name" --out "$tmp/$name" --robot-topics
  .venv/bin/python - "$tmp/$name" <<'PY'
import json, sys
from pathlib import Path
from loom_avoid_ros.bag.data import RunData, run_parameters
from loom_avoid_ros.bag.evaluate import compare_summaries, evaluate_run
from loom_avoid_ros.bag.read import open_bag
out = Path(sys.argv[1])
bag = open_bag(out / 'bag')
assert bag.closed_cleanly and not bag.problems, bag.problems
counts = {t.name: t.count for t in bag.topics.values()}
steps = json.loads((out / 'summary.json').read_text())['steps']
on_change = ('/avoidance/state', '/ground_truth/collision')   # published when they change
short = {t: c for t, c in counts.items() if t not in on_change and c != steps}
assert not short, f'topics without one message per step ({steps}): {short}'
result = evaluate_run(RunData(bag), run_parameters(bag))
summary = json.loads((out / 'summary.json').read_text())
assert not compare_summaries(result.summary, summary), compare_summaries(result.summary, summary)
assert result.agreement['compared_steps'] == steps and result.agreement['omega']['max'] == 0.0
size = sum(f.stat().st_size for f in (out / 'bag').iterdir())
assert size < 2_000_000, size
print(f'checked {out / "bag"}: {bag.message_count} messages, {size / 1e6:.2f} MB, evaluate '
      'reproduces the commands and the summary')
PY
  rm -rf "bags/$name"
  cp -r "$tmp/$name/bag" "bags/$name"
  cp "$tmp/$name/summary.json" "bags/$name.summary.json"
done
ls -l bags
