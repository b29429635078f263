#!/usr/bin/env bash
# The cluster tests of `hacesak sweep --slurm`, against a real Slurm (CI brings one up first with
# `scripts/setup/slurm-local.sh up`; any cluster whose default partition runs jobs on this file system works):
#  1. the smoke experiment submitted with --slurm ends with the same metrics.csv (all but the wall clock) and
#     report.md (all but the time spent) as the same experiment run by the local sweep;
#  2. preemption: `scontrol requeue` of a task part-way; its run checkpoints, the task runs again and resumes,
#     and the final metrics equal an uninterrupted run's;
#  3. the time limit: a run longer than its --time finishes over several allocations (SIGUSR1 before the
#     limit, checkpoint, the task requeues itself) with the metrics of an uninterrupted run;
#  4. a run that fails is reported `failed` by --status with the end of its log, and the others finish.
# Slurm holds a requeued job before it may start again (BeginTime, AuthInfo's cred_expire: 120 s by default, 10 s
# on scripts/setup/slurm-local.sh's cluster). The test leaves that to Slurm: a task released earlier is refused by
# its node ("Job credential revoked") and fails.
# usage: [HACESAK_BIN=PATH] scripts/ci/test-slurm.sh [N...]   (the tests to run, default all; prints "slurm tests: passed" and exits 0,
#        or says what failed and exits 1)
set -euo pipefail
cd "$(dirname "$0")/../.."
if ! sinfo -h >/dev/null 2>&1; then
  echo "test-slurm: no Slurm cluster answers (sinfo failed); start one with scripts/setup/slurm-local.sh up" >&2
  exit 1
fi
# HACESAK_BIN: a binary to test instead of building one (CI passes a copy, so that the workspace's test build,
# running at the same time, cannot relink the binary under a running test).
if [ -n "${HACESAK_BIN:-}" ]; then
  bin=$HACESAK_BIN
  [ -x "$bin" ] || { echo "test-slurm: HACESAK_BIN=$bin is not an executable" >&2; exit 1; }
else
  cargo build --release -q -p hacesak
  bin=$PWD/target/release/hacesak
fi
work=$(mktemp -d "${TMPDIR:-/tmp}/hacesak-slurm-test.XXXXXX")
out=""
# On a failure: what failed, the end of the current test's logs and Slurm's accounting of its jobs.
fail() {
  echo "test-slurm: FAILED: $*" >&2
  if [ -n "$out" ] && [ -d "$out/logs" ]; then
    for f in "$out"/logs/*; do echo "--- ${f#"$work"/}" >&2; tail -n 15 "$f" >&2; done
  fi
  [ -n "$out" ] && [ -f "$out/slurm/jobs.tsv" ] && sacct -j "$(cut -f1 "$out/slurm/jobs.tsv" | paste -sd,)" \
    -o JobID,State,ExitCode,Elapsed,Start,End 2>/dev/null >&2 || true
  echo "test-slurm: its files are kept in $work" >&2
  exit 1
}
tests=${*:-1 2 3 4}
want() { [[ " $tests " == *" $1 "* ]]; }
metrics() { cut -d, -f1,2,4- "$1/metrics.csv"; } # without wall_s, the third column

# Waits until no run of the experiment is pending or running (at most $3 seconds, times SLURM_TEST_WAIT_SCALE,
# default 3: CI runs these tests beside the workspace's, which share the cores; the limits only catch a hang).
wait_done() {
  local exp=$1 out=$2 limit=$(($3 * ${SLURM_TEST_WAIT_SCALE:-3})) t0=$SECONDS line
  while :; do
    line=$("$bin" sweep "$exp" --out "$out" --status | grep "^sweep " | tail -1)
    case $line in *pending*|*running*) ;; *) echo "  $line"; return 0 ;; esac
    [ $((SECONDS - t0)) -lt "$limit" ] || fail "$exp: still not done after $limit s: $line"
    sleep 2
  done
}

# Same metrics, run by run, in two sweep folders.
same_runs() {
  local a=$1 b=$2 n=0
  for d in "$a"/*__*/; do
    d=${d%/}
    diff <(metrics "$d") <(metrics "$b/$(basename "$d")") >/dev/null || fail "$(basename "$d"): metrics differ ($a vs $b)"
    n=$((n + 1))
  done
  [ "$n" -gt 0 ] || fail "no runs in $a"
  echo "  $n runs with the same metrics"
}

if want 1; then
echo "1. smoke experiment: --slurm against the local sweep"
out=$work/smoke-slurm
"$bin" sweep experiments/smoke.toml --out "$work/smoke-slurm" --slurm | sed 's/^/  /'
wait_done experiments/smoke.toml "$work/smoke-slurm" 300
"$bin" sweep experiments/smoke.toml --out "$work/smoke-local" >/dev/null
same_runs "$work/smoke-local" "$work/smoke-slurm"
for o in smoke-slurm smoke-local; do "$bin" report "$work/$o" >/dev/null; done
diff <(grep -v '^Training time spent' "$work/smoke-local/report/report.md" | sed "s|$work/smoke-local|X|") \
     <(grep -v '^Training time spent' "$work/smoke-slurm/report/report.md" | sed "s|$work/smoke-slurm|X|") \
  || fail "report.md differs"
echo "  report.md the same"
fi

# One pendulum run of about a minute: checkpoints every 5 episodes, evaluations every 10.
cat > "$work/long.toml" <<'EOF'
name = "long"
variants = ["hac-2l"]
seeds = 1
set = ["hac.horizon=8", "train.eval_every=10", "train.eval_episodes=4", "train.eval_envs=4",
       "train.checkpoint_every=5", "hac.pretrain_episodes=0", "hac.updates_per_episode=40"]
[[task]]
env = "pendulum"
episodes = 140
EOF
run=pendulum__hac-2l__0
if want 2 || want 3; then
"$bin" sweep "$work/long.toml" --out "$work/long-local" >/dev/null
echo "  (the uninterrupted reference run took $(sed -n 's/.*"wall_s": \([0-9.]*\).*/\1/p' "$work/long-local/$run/summary.json") s)"
fi

if want 2; then
echo "2. preemption: scontrol requeue part-way"
out=$work/preempt
"$bin" sweep "$work/long.toml" --out "$out" --slurm | sed 's/^/  /'
job=$(cut -f1 "$out/slurm/jobs.tsv")
t0=$SECONDS
until [ -f "$out/$run/summary.json" ] && grep -qE '"train_episodes": ([2-9][0-9]|1[0-9][0-9])' "$out/$run/summary.json"; do
  [ $((SECONDS - t0)) -lt $((120 * ${SLURM_TEST_WAIT_SCALE:-3})) ] || fail "the run did not get past 20 episodes"
  sleep 0.5
done
scontrol requeue "${job}_0"
wait_done "$work/long.toml" "$out" 300
grep -q "interrupted after" "$out/logs/$run.log" || fail "the requeue did not interrupt the run (log: $out/logs/$run.log)"
same_runs "$work/long-local" "$out"
fi

if want 3; then
echo "3. time limit: --time 1 (minute), SIGUSR1 (and the task's own timer) 20 s before it"
out=$work/timelimit
"$bin" sweep "$work/long.toml" --out "$out" --slurm --time 1 --lead 20 | sed 's/^/  /'
wait_done "$work/long.toml" "$out" 900
requeues=$(grep -c "near the time limit; requeued" "$out"/logs/slurm-*.out || true)
[ "$requeues" -ge 1 ] || fail "the run never reached its time limit (it should span several allocations)"
echo "  finished over $((requeues + 1)) allocations"
same_runs "$work/long-local" "$out"
fi

if want 4; then
echo "4. a failing run is reported and the others finish"
cat > "$work/bad.toml" <<'EOF'
name = "bad"
variants = ["hac-2l"]
seeds = 1
set = ["train.eval_every=5", "train.eval_episodes=3", "train.eval_envs=3", "hac.pretrain_episodes=0",
       "hac.updates_per_episode=10", "hac.horizon=8"]
[[task]]
env = "pendulum"
episodes = 10
[[task]]
env = "point-four-rooms"
episodes = 10
set = ["hac.lr_critic=1e30", "hac.lr_actor=1e30", "hac.batch_size=16", "hac.min_buffer=16"]
EOF
out=$work/bad
"$bin" sweep "$work/bad.toml" --out "$out" --slurm | sed 's/^/  /'
wait_done "$work/bad.toml" "$out" 300
status=$("$bin" sweep "$work/bad.toml" --out "$out" --status)
echo "$status" | sed 's/^/  /'
echo "$status" | grep -qE '^pendulum__hac-2l__0 +finished' || fail "the good run did not finish"
echo "$status" | grep -qE '^point-four-rooms__hac-2l__0 +failed' || fail "the bad run is not reported failed"
echo "$status" | grep -q '    | error:' || fail "no log tail for the failed run"
fi

[ -n "${SLURM_TEST_KEEP:-}" ] && echo "test-slurm: its files are kept in $work (SLURM_TEST_KEEP)" || rm -rf "$work"
echo "slurm tests: passed ($tests)"
