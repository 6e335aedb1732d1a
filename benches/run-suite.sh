#!/usr/bin/env bash
# The FORTUNE latency and scale suite (issue 7), from a clean clone:
#
#   benches/run-suite.sh [OUT.json]      # default results/bench/suite.json
#
# Builds in the `suite` profile (release without line tables, into
# target/suite), in one cargo call, only the packages it runs (benches, the
# IPC bench, the services, the injector and `fortune`), then runs
#   target/suite/fortune-bench plan --json
#   target/suite/fortune-bench forecast --json
#   target/suite/fortune-bench-ipc --json                         (ipc)
#   fortune-bench-ipc --payloads alert --modes waitset --runs 7 --pin 0,0   (ipc_same_cpu)
#   fortune-bench-ipc --payloads alert --modes waitset --runs 7 --pin 0,1   (ipc_cross_cpu)
#   target/suite/fortune bench alerts --json --presets s3 --rates 100,1000,5000 --duration-s 15
#   the criterion benches adjust (module_c_decision) and forecast     (criterion)
# and merges their JSON objects into ONE file with the keys "date",
# "machine", "plan", "forecast", "ipc", "ipc_same_cpu", "ipc_cross_cpu",
# "alerts", "criterion" (a part that failed is null, with the reason under
# "messages"), plus "timings_s". The tables of every part go to stderr.
# `benches/suite-table.py` turns the file into the README's table.
# Needs: cargo, python3 (stdlib).
#
# Extra arguments for the parts (for a quick check, not for the figures):
#   FORTUNE_BENCH_PLAN_ARGS="--sizes 20 --repeats 1" FORTUNE_BENCH_FORECAST_ARGS="--runs 20"
#   FORTUNE_BENCH_ALERTS_ARGS="--presets s1 --rates 100 --duration-s 5"
#   FORTUNE_BENCH_IPC_RUNS=3  FORTUNE_SUITE_CRITERION=0 (skip criterion)
#
# Exit status: 0 when every part that exists succeeded, 1 when a part
# failed (the file is still written), 2 on a bad argument, and the build's
# status when the build fails.
set -u -o pipefail

if [ $# -gt 1 ] || [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then
    sed -n '2,29p' "$0" | sed 's/^# \{0,1\}//'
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

# A clean clone has no suite build yet: only then is the suite's time the
# clean-clone figure.
if [ -d "$root/target/suite/deps" ]; then echo false; else echo true; fi >"$tmp/clean"
# The packages the parts run, not the whole workspace (no tests, no
# monitor; `fortune` brings the web view and the lab with it).
packages=(-p fortune-benches -p fortune-bench-ipc -p fortune -p fortune-services -p fortune-inject)
# One cargo invocation for the binaries and the criterion benches: a later
# `cargo bench` resolves features without the other packages and compiled
# tract, iceoryx2 and the rest a second time (6 of the 20.6 min the first
# clean-clone run took). Its JSON messages name the bench executables.
# The two benches by name, not `--benches`: that also builds every
# package's library and binaries as test harnesses (`bench = true` is
# their default), 73 s of CPU the suite never runs (`cargo build
# --timings`, 2026-12-22).
benches=(--bench adjust --bench forecast)
echo "== build: cargo build --profile suite --bins ${benches[*]} ${packages[*]}" >&2
t0=$(now)
cargo build --profile suite --bins "${benches[@]}" "${packages[@]}" --message-format=json-render-diagnostics >"$tmp/build.jsonl"
status=$?
echo "$(now) $t0" | awk '{printf "%.1f\n", $1 - $2}' >"$tmp/build.time"
if [ $status -ne 0 ]; then
    echo "run-suite: the suite build failed (exit $status)" >&2
    exit $status
fi
bin="$root/target/suite"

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

run_part ipc "$bin/fortune-bench-ipc" --json
# The blocking alert hop, pinned to one CPU and to two, median of runs in
# which iceoryx2 and the socket alternate (issue 14).
runs=${FORTUNE_BENCH_IPC_RUNS:-7}
run_part ipc_same_cpu "$bin/fortune-bench-ipc" --json --payloads alert --modes waitset --runs "$runs" --pin 0,0
run_part ipc_cross_cpu "$bin/fortune-bench-ipc" --json --payloads alert --modes waitset --runs "$runs" --pin 0,1

# 20 s per rate keeps the suite, build included, within its 15-minute
# budget; `fortune bench alerts` alone defaults to 30 s. 100 and 1 000/s
# are the latency goals, 5 000/s the throughput goal.
# shellcheck disable=SC2086
run_part alerts "$bin/fortune" bench alerts --json ${FORTUNE_BENCH_ALERTS_ARGS:---presets s3 --rates 100,1000,5000 --duration-s 15}

# Criterion's own figures (Module C decision, forecast inference), run from
# the executables built above, into target/criterion; fresh ones only, so
# the old estimates go first.
if [ "${FORTUNE_SUITE_CRITERION:-1}" != 0 ]; then
    echo "== criterion: the adjust and forecast benches of fortune-benches" >&2
    t0=$(now)
    crit="$root/target/criterion"
    rm -rf "$crit/module_c_decision_s3" "$crit/module_c_backlog_s3" "$crit/forecast_inference"
    rc=0
    for name in adjust forecast; do
        exe=$(python3 -c '
import json, sys
for line in open(sys.argv[1]):
    m = json.loads(line)
    t = m.get("target") or {}
    if m.get("reason") == "compiler-artifact" and "bench" in t.get("kind", []) and t.get("name") == sys.argv[2] and m.get("executable"):
        print(m["executable"])
' "$tmp/build.jsonl" "$name" | tail -n 1)
        if [ -z "$exe" ]; then
            echo "run-suite: the build named no executable for the $name bench" >&2
            rc=1
            continue
        fi
        # The adjust bench's one-decision group, and of its backlog group
        # the default mode against one after the other (the whole group,
        # with the prefetch, cost 37 s of a 15.3-minute suite).
        filter=()
        [ "$name" = adjust ] && filter=('module_c_decision|batch8_alone|batch8_lookahead')
        CRITERION_HOME="$crit" "$exe" --bench --noplot "${filter[@]}" >&2 || rc=$?
    done
    echo $rc >"$tmp/criterion.rc"
    echo "$(now) $t0" | awk '{printf "%.1f\n", $1 - $2}' >"$tmp/criterion.time"
    echo "$crit" >"$tmp/criterion.dir"
else
    echo "skipped (FORTUNE_SUITE_CRITERION=0)" >"$tmp/criterion.missing"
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

suite = {"date": read("date"), "machine": machine(), "clean_build": read("clean") == "true"}
messages, timings, failed = {}, {}, []
timings["build"] = float(read("build.time") or "nan")
def criterion(root):
    """Criterion's estimates per benchmark: {group/function: {median_ns, ...}}."""
    found = {}
    for group in ["module_c_decision_s3", "module_c_backlog_s3", "forecast_inference"]:
        base = os.path.join(root, group)
        for dirpath, _, files in os.walk(base):
            if "estimates.json" in files and os.path.basename(dirpath) == "new":
                name = os.path.relpath(os.path.dirname(dirpath), root)
                with open(os.path.join(dirpath, "estimates.json")) as f:
                    e = json.load(f)
                found[name] = {
                    "median_ns": e["median"]["point_estimate"],
                    "median_ci95_ns": [e["median"]["confidence_interval"]["lower_bound"],
                                       e["median"]["confidence_interval"]["upper_bound"]],
                    "mean_ns": e["mean"]["point_estimate"],
                }
    return dict(sorted(found.items()))

PARTS = ["plan", "forecast", "ipc", "ipc_same_cpu", "ipc_cross_cpu", "alerts", "criterion"]
for part in PARTS:
    missing = read(part + ".missing")
    if missing is not None:
        suite[part] = None
        messages[part] = missing
        continue
    rc, text = read(part + ".rc"), read(part + ".json")
    timings[part] = float(read(part + ".time") or "nan")
    if part == "criterion" and rc == "0":
        text = json.dumps(criterion(read("criterion.dir")))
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
for part in PARTS:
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
