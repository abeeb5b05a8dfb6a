#!/usr/bin/env bash
# CLI: corpus runs. daa detect --manifest over three shards as local processes, one of them
# killed mid-run (SIGKILL, while an input is half written) and rerun: the rerun skips what
# was complete and finishes the rest; no partial output is ever taken for a result. Then
# daa eval --manifest per shard and --merge: the merged table, JSON and every detections
# file (less its timings) equal a single-process run's. Bad --shard values exit 2 naming value and range.
# usage: bash test_shard.sh DAA_BINARY DATA_DIR
set -euo pipefail
daa="$1"
. "$(dirname "$0")/lib.sh"
cd "$work"
export DAA_BACKEND=reference
unset SLURM_ARRAY_TASK_ID SLURM_ARRAY_TASK_MIN JOB_COMPLETION_INDEX

# Seven inputs (shards of 3, 2 and 2): synthetic, their own truth; one with a truth file.
: >list.txt
for s in 1 2 3 4 5 6; do echo "synth:frames=40,seed=$s,width=256,height=192,targets=3,sbr=1.5" >>list.txt; done
"$daa" detect --method cascade --quiet "synth:frames=20,seed=9,width=256,height=192,targets=2" \
  -o /dev/null --write-truth t9.json >/dev/null
printf 'synth:frames=20,seed=9,width=256,height=192,targets=2\t%s\n' "$work/t9.json" >>list.txt
echo "# a comment line" >>list.txt

# --- the single-process run
expect_code 0 "" -- "$daa" detect --method cascade --manifest list.txt -o single --quiet
[ "$(ls single | grep -c '\.jsonl$')" -eq 7 ] || fail "single run wrote $(ls single) "
expect_code 0 "" -- "$daa" eval --manifest list.txt --detections single -o single-eval
expect_code 0 "" -- "$daa" eval --merge single-eval --manifest list.txt --json single.json --roc single.png
cp out.txt single-table.txt
grep -q "7 inputs merged" single-table.txt || fail "merge did not report 7 inputs: $(cat single-table.txt)"
[ -s single.png ] || fail "no merged ROC"

# --- three shards as local processes; shard 1 killed while writing its second input
"$daa" detect --method cascade --manifest list.txt --shard 0/3 -o sharded --quiet >s0.txt 2>&1 &
p0=$!
JOB_COMPLETION_INDEX=2 "$daa" detect --method cascade --manifest list.txt --shard 3 -o sharded --quiet >s2.txt 2>&1 &
p2=$!
"$daa" detect --method cascade --manifest list.txt --shard 1/3 -o sharded >s1.txt 2>&1 &
p1=$!
# shard 1 has inputs 1 and 4 (k % 3 == 1): kill it once input 1 is complete and input 4 half done
first="$(sed -n 2p list.txt)"
killed=0
for _ in $(seq 1 600); do
  if grep -qF "'$first' ->" s1.txt 2>/dev/null && ls sharded/*.tmp"$p1" >/dev/null 2>&1; then
    kill -9 "$p1"; killed=1; break
  fi
  kill -0 "$p1" 2>/dev/null || break
  sleep 0.02
done
wait "$p1" 2>/dev/null || true
wait "$p0" || fail "shard 0 failed: $(cat s0.txt)"
wait "$p2" || fail "shard 2 (index from JOB_COMPLETION_INDEX) failed: $(cat s2.txt)"
[ "$killed" -eq 1 ] || fail "shard 1 ended before it could be killed mid-input: $(cat s1.txt)"
grep -q "shard 2/3" s2.txt || fail "JOB_COMPLETION_INDEX=2 did not select shard 2: $(cat s2.txt)"
[ "$(ls sharded | grep -c '\.jsonl$')" -eq 6 ] || fail "after the kill: $(ls sharded), expected 6 complete outputs"

# merging now fails: shard 1's two inputs have no record, and it says which
for i in 0 2; do expect_code 0 "" -- "$daa" eval --manifest list.txt --shard $i/3 --detections sharded -o sharded-eval; done
expect_code 1 "2 of 7 manifest inputs have no record ('$first'" -- "$daa" eval --merge sharded-eval --manifest list.txt

# the rerun resumes: the complete input is skipped, the half-written one run again
expect_code 0 "" -- "$daa" detect --method cascade --manifest list.txt --shard 1/3 -o sharded --quiet
grep -q "1 run, 1 skipped" out.txt || fail "rerun of shard 1: $(cat out.txt)"
rm -f sharded/*.tmp*  # the killed process's partial file (named by its pid) is never read
expect_code 0 "" -- "$daa" eval --manifest list.txt --shard 1/3 --detections sharded -o sharded-eval
expect_code 0 "" -- "$daa" eval --manifest list.txt --shard 0/3 --detections sharded -o sharded-eval
grep -q "0 scored, 3 skipped" out.txt || fail "eval rerun did not skip: $(cat out.txt)"
expect_code 0 "" -- "$daa" eval --merge sharded-eval --manifest list.txt --json sharded.json
cp out.txt sharded-table.txt

# --- equal to the single-process run
# every detections file, but for each frame's timing ("ms", measured, never equal)
python3 - <<'PY' || fail "a detections file differs between the single and the sharded run"
import json, os, sys
names = sorted(n for n in os.listdir("single") if n.endswith(".jsonl"))
assert names == sorted(n for n in os.listdir("sharded") if n.endswith(".jsonl")), "different files"
def frames(path):
    out = []
    for line in open(path):
        j = json.loads(line)
        j.pop("ms", None)
        out.append(j)
    return out
for n in names:
    if frames("single/" + n) != frames("sharded/" + n):
        sys.exit(n + " differs")
PY
cmp -s single.json sharded.json || fail "merged JSON differs: $(diff single.json sharded.json | head)"
cmp -s single-table.txt sharded-table.txt || fail "merged table differs: $(diff single-table.txt sharded-table.txt | head)"
python3 - <<'PY' || fail "merged JSON implausible"
import json
j = json.load(open("single.json"))
assert j["frames"] == 6 * 40 + 20, j["frames"]
assert j["truth"] > 0 and len(j["roc"]) == 3 and j["roc"][0], j
PY

# --- bad --shard values and misuse: exit 2, naming the argument, its value and the range
expect_code 2 "--shard = '3/3'" -- "$daa" detect --manifest list.txt --shard 3/3 -o x
grep -q "0..2" err.txt || fail "no range in: $(cat err.txt)"
expect_code 2 "--shard = '0/0'" -- "$daa" detect --manifest list.txt --shard 0/0 -o x
expect_code 2 "--shard = 'a/2'" -- "$daa" eval --manifest list.txt --shard a/2 --detections single -o x
expect_code 2 "--shard = '-1/2'" -- "$daa" eval --manifest list.txt --shard -1/2 --detections single -o x
expect_code 2 "neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX" -- "$daa" detect --manifest list.txt --shard 4 -o x
expect_code 2 "SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN = 4" -- \
  env SLURM_ARRAY_TASK_ID=5 SLURM_ARRAY_TASK_MIN=1 "$daa" detect --manifest list.txt --shard 4 -o x
grep -q "0..3" err.txt || fail "no range in: $(cat err.txt)"
expect_code 2 "--shard needs --manifest" -- "$daa" detect --shard 0/2 "synth:frames=2" -o x.jsonl
expect_code 2 "--manifest needs --detections" -- "$daa" eval --manifest list.txt -o x
expect_code 1 "cannot open --manifest 'missing.txt'" -- "$daa" detect --manifest missing.txt -o x
[ ! -e x ] || fail "a failed run left output folder x"
echo "shard: ok"
