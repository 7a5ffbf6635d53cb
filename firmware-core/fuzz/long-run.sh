#!/usr/bin/env bash
# A long run of the `step` fuzz target, recorded in long-run.json (the figures the README quotes).
#
#   firmware-core/fuzz/long-run.sh [RUNS] [MAX_SECONDS]   # run, then record
#   firmware-core/fuzz/long-run.sh --record LOG...        # record a run made by hand (fuzz-*.log)
#
# JOBS=N runs N jobs side by side (libFuzzer's -jobs; each runs RUNS), and the record sums them;
# at low priority: the development machine is shared.
set -euo pipefail
cd "$(dirname "$0")"

record() {
  python3 - "$@" <<'EOF'
import json, re, subprocess, sys
jobs = []
crashed = None
for log in sys.argv[1:]:
    text = open(log, errors="replace").read()
    stats = dict(re.findall(r"^stat::(\w+):\s*(\d+)", text, re.M))
    done = re.findall(r"^Done (\d+) runs in (\d+) second", text, re.M)
    crashed = crashed or re.search(r"^==\d+== ERROR: libFuzzer: (.*)$|^SUMMARY: libFuzzer: (.*)$", text, re.M)
    if not stats:
        sys.exit(f"{log}: no final stats (was the run made with -print_final_stats=1?)")
    jobs.append((stats, int(done[-1][1]) if done else None))
commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
out = {
    "target": "step",
    "commit": commit,
    "jobs": len(jobs),
    "executions": sum(int(s["number_of_executed_units"]) for s, _ in jobs),
    "seconds": max((t for _, t in jobs if t is not None), default=None),
    "exec_per_sec": sum(int(s["average_exec_per_sec"]) for s, _ in jobs),
    "new_units": sum(int(s["new_units_added"]) for s, _ in jobs),
    "peak_rss_mb": max(int(s["peak_rss_mb"]) for s, _ in jobs),
    "result": "finding: " + next(g for g in crashed.groups() if g) if crashed else "no finding",
}
json.dump(out, open("long-run.json", "w"), indent=2)
open("long-run.json", "a").write("\n")
print(json.dumps(out))
EOF
}

if [ "${1:-}" = "--record" ]; then
  shift
  record "$@"
  exit
fi
runs=${1:-10000000}
seconds=${2:-0}
jobs=${JOBS:-1}
rm -f fuzz-*.log
nice -n 15 cargo +nightly fuzz run step -- -jobs="$jobs" -workers="$jobs" -runs="$runs" \
  -max_total_time="$seconds" -print_final_stats=1 || true
record fuzz-*.log
