#!/usr/bin/env bash
# The FORTUNE latency and scale suite (issue 7), from a clean clone:
#
#   benches/run-suite.sh [OUT.json]      # default results/bench/suite.json
#
# Builds the workspace once in release, then runs
#   target/release/fortune-bench plan --json
#   target/release/fortune-bench forecast --json
#   target/release/fortune-bench-ipc --json        (only if that binary was built)
#   target/release/fortune bench alerts --json     (only if that subcommand exists)
# and merges their JSON objects into ONE file with the keys "date",
# "machine", "plan", "forecast", "ipc", "alerts" (a part that is missing or
# failed is null, with the reason under "messages"), plus "timings_s".
# The tables of every part go to stderr. Needs: cargo, python3 (stdlib).
#
# Extra arguments for the parts (for a quick check, not for the figures):
#   FORTUNE_BENCH_PLAN_ARGS="--sizes 20 --repeats 1" FORTUNE_BENCH_FORECAST_ARGS="--runs 20"
#
# Exit status: 0 when every part that exists succeeded, 1 when a part
# failed (the file is still written), 2 on a bad argument, and the build's
# status when the build fails.
set -u -o pipefail

if [ $# -gt 1 ] || [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then
    sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//'
    [ $# -gt 1 ] && exit 2
    exit 0
fi

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$root/results/bench/suite.json}"
case "$out" in
    /*) ;;
    *) out="$(pwd)/$out" ;;
esac
cd "$root" || exit 2
mkdir -p "$(dirname "$out")" || exit 2
command -v python3 >/dev/null || { echo "run-suite: python3 is needed to merge the JSON" >&2; exit 2; }

tmp="$(mktemp -d "${TMPDIR:-/tmp}/fortune-suite.XXXXXX")" || exit 2
trap 'rm -rf "$tmp"' EXIT
suite_start=$(date +%s.%N)
date -u +%Y-%m-%dT%H:%M:%SZ >"$tmp/date"

now() { date +%s.%N; }

echo "== build: cargo build --release --workspace" >&2
t0=$(now)
cargo build --release --workspace
status=$?
echo "$(now) $t0" | awk '{printf "%.1f\n", $1 - $2}' >"$tmp/build.time"
if [ $status -ne 0 ]; then
    echo "run-suite: the release build failed (exit $status)" >&2
    exit $status
fi

bin="$root/target/release"

# run_part NAME CMD...: stdout → $tmp/NAME.json, exit status → $tmp/NAME.rc,
# elapsed seconds → $tmp/NAME.time; stderr (the tables) passes through.
run_part() {
    local name=$1
    shift
    echo "== $name: $*" >&2
    local t0
    t0=$(now)
    "$@" >"$tmp/$name.json"
    echo $? >"$tmp/$name.rc"
    echo "$(now) $t0" | awk '{printf "%.1f\n", $1 - $2}' >"$tmp/$name.time"
}

# shellcheck disable=SC2086 # the extra arguments are meant to be split
run_part plan "$bin/fortune-bench" plan --json ${FORTUNE_BENCH_PLAN_ARGS:-}
# shellcheck disable=SC2086
run_part forecast "$bin/fortune-bench" forecast --json ${FORTUNE_BENCH_FORECAST_ARGS:-}

if [ -x "$bin/fortune-bench-ipc" ]; then
    run_part ipc "$bin/fortune-bench-ipc" --json
else
    echo "target/release/fortune-bench-ipc was not built (IPC benchmark not in this tree)" >"$tmp/ipc.missing"
    echo "== ipc: skipped, $(cat "$tmp/ipc.missing")" >&2
fi

if [ -x "$bin/fortune" ] && "$bin/fortune" bench alerts --help >/dev/null 2>&1; then
    # 20 s per rate (6 runs) keeps the suite, build included, within its
    # 15-minute budget; `fortune bench alerts` alone defaults to 30 s.
    # shellcheck disable=SC2086
    run_part alerts "$bin/fortune" bench alerts --json ${FORTUNE_BENCH_ALERTS_ARGS:---duration-s 20}
else
    echo "'target/release/fortune bench alerts' does not exist (alert benchmark not in this tree)" >"$tmp/alerts.missing"
    echo "== alerts: skipped, $(cat "$tmp/alerts.missing")" >&2
fi

echo "$(now) $suite_start" | awk '{printf "%.1f\n", $1 - $2}' >"$tmp/suite.time"

python3 - "$tmp" "$out" <<'PY'
import json, os, platform, sys

tmp, out = sys.argv[1], sys.argv[2]

def read(name):
    p = os.path.join(tmp, name)
    if not os.path.exists(p):
        return None
    with open(p, encoding="utf-8", errors="replace") as f:
        return f.read().strip()

def machine():
    cpu = None
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    return {"nproc": os.cpu_count(), "cpu_model": cpu, "kernel": platform.release(),
            "load_average_at_end": load}

suite = {"date": read("date"), "machine": machine()}
messages, timings, failed = {}, {}, []
timings["build"] = float(read("build.time") or "nan")
for part in ["plan", "forecast", "ipc", "alerts"]:
    missing = read(part + ".missing")
    if missing is not None:
        suite[part] = None
        messages[part] = missing
        continue
    rc, text = read(part + ".rc"), read(part + ".json")
    timings[part] = float(read(part + ".time") or "nan")
    if rc != "0":
        suite[part] = None
        messages[part] = "failed with exit status %s" % rc
        failed.append(part)
        continue
    try:
        value = json.loads(text)
    except (TypeError, ValueError) as e:
        suite[part] = None
        messages[part] = "printed no JSON object on stdout (%s)" % e
        failed.append(part)
        continue
    suite[part] = value
    if part == "plan" and isinstance(value, dict) and isinstance(value.get("machine"), dict):
        # The benchmark's own view (nproc, CPU, load at its start) is the richer one.
        suite["machine"] = dict(value["machine"], load_average_at_end=suite["machine"]["load_average_at_end"])
timings["suite"] = float(read("suite.time") or "nan")
suite["timings_s"] = timings
suite["messages"] = messages
with open(out, "w") as f:
    json.dump(suite, f, indent=2)
    f.write("\n")

print("\nsuite written to %s (%.0f s in all, build %.0f s)" % (out, timings["suite"], timings["build"]), file=sys.stderr)
for part in ["plan", "forecast", "ipc", "alerts"]:
    state = "ok" if suite[part] is not None else "null: " + messages.get(part, "")
    print("  %-8s %s" % (part, state), file=sys.stderr)
for part in ["plan", "forecast"]:
    t = (suite.get(part) or {}).get("targets") if isinstance(suite.get(part), dict) else None
    if not t:
        continue
    for k, v in t.items():
        met = v.get("met") if isinstance(v, dict) else v
        print("  target %-48s %s" % (k, {True: "met", False: "MISSED", None: "not measured"}.get(met, met)), file=sys.stderr)
sys.exit(1 if failed else 0)
PY
