#!/usr/bin/env bash
# A long run of the `step` fuzz target, recorded in long-run.json (the figures the README quotes).
#
#   firmware-core/fuzz/long-run.sh [RUNS] [MAX_SECONDS]   # run, then record
#   firmware-core/fuzz/long-run.sh --record LOG           # record a run made by hand (fuzz-0.log)
#
# One job (-jobs=1), at low priority: the development machine is shared.
set -euo pipefail
cd "$(dirname "$0")"

record() {
  local log=$1
  python3 - "$log" <<'EOF'
import json, re, subprocess, sys
text = open(sys.argv[1], errors="replace").read()
stats = dict(re.findall(r"^stat::(\w+):\s*(\d+)", text, re.M))
done = re.findall(r"^Done (\d+) runs in (\d+) second", text, re.M)
crashed = re.search(r"^==\d+== ERROR: libFuzzer: (.*)$|^SUMMARY: libFuzzer: (.*)$", text, re.M)
if not stats:
    sys.exit(f"{sys.argv[1]}: no final stats (was the run made with -print_final_stats=1?)")
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
out = {
    "target": "step",
    "commit": commit,
    "executions": int(stats["number_of_executed_units"]),
    "seconds": int(done[-1][1]) if done else None,
    "exec_per_sec": int(stats["average_exec_per_sec"]),
    "new_units": int(stats["new_units_added"]),
    "peak_rss_mb": int(stats["peak_rss_mb"]),
    "result": "finding: " + next(g for g in crashed.groups() if g) if crashed else "no finding",
}
json.dump(out, open("long-run.json", "w"), indent=2)
open("long-run.json", "a").write("\n")
print(json.dumps(out))
EOF
}

if [ "${1:-}" = "--record" ]; then
  record "$2"
  exit
fi
runs=${1:-10000000}
seconds=${2:-0}
nice -n 15 cargo +nightly fuzz run step -- -jobs=1 -runs="$runs" -max_total_time="$seconds" \
  -print_final_stats=1 || true
record fuzz-0.log
