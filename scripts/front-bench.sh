#!/bin/sh
# front-bench.sh BIN MANIFEST [VHC] [RUNS]: the C front end's stages, cold and warm.
#
# Runs `BIN portcheck check` on MANIFEST (one VHC, --jobs 1, --no-cache) RUNS
# times from a fresh --target-dir (cold: no goto objects) and RUNS times on
# the target directory of the first cold run (warm: objects, programs and
# facts cached), and prints per mode the median (min-max) wall and CPU
# seconds of the whole process (/usr/bin/time) and of each number of the
# job's "c front" note. BIN is cargo-portcheck (target/release/cargo-portcheck).
set -eu
BIN=$1 MANIFEST=$(realpath "$2") VHC=${3:-vhc1} RUNS=${4:-5}
OUT=$(mktemp -d /tmp/front-bench.XXXXXX)
for mode in cold warm; do
  i=0
  while [ $i -lt "$RUNS" ]; do
    TD=$OUT/td-$mode-$i
    [ "$mode" = warm ] && TD=$OUT/td-cold-0
    /usr/bin/time -f '%e %U %S' -o "$OUT/$mode-$i.time" \
      "$BIN" portcheck check --manifest-path "$MANIFEST" --no-cache --jobs 1 --vhc "$VHC" \
      --format json --output "$OUT/$mode-$i.json" --target-dir "$TD" -q || true
    i=$((i + 1))
  done
done
echo "load: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$OUT" "$RUNS" <<'PY'
import glob, json, re, statistics, sys
out, runs = sys.argv[1], int(sys.argv[2])
def notes(x):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from (v if k == "notes" else notes(v))
    elif isinstance(x, list):
        for v in x:
            yield from notes(v)
NUM = r"([\d.]+|cached)"
PATTERNS = [
    ("waited before CBMC/evaluator", r"c front: ([\d.]+)"),
    ("preprocessing+scans (wall)", r"preprocessing and scans ([\d.]+)"),
    ("cc -E -O1 (summed)", r"-O1 ([\d.]+)"),
    ("cc -E -O0 (summed)", r"-O0 ([\d.]+)"),
    ("cc -E -Os (summed)", r"-Os ([\d.]+)"),
    ("scans and comparisons", r"comparisons ([\d.]+)"),
    ("goto-cc thread (wall)", r"goto-cc and facts ([\d.]+)"),
    ("link", r"; link " + NUM),
    ("facts", r"; facts " + NUM),
    ("evaluator's listing", r"listing ([\d.]+)"),
]
for mode in ("cold", "warm"):
    rows = []
    for i in range(runs):
        r = {}
        # the last line (time puts "Command exited with non-zero status" first)
        t = open(f"{out}/{mode}-{i}.time").read().splitlines()[-1].split()
        r["process wall"], r["process cpu"] = float(t[0]), float(t[1]) + float(t[2])
        try:
            n = next(x for x in notes(json.load(open(f"{out}/{mode}-{i}.json"))) if x.startswith("c front"))
        except (OSError, StopIteration, ValueError):
            rows.append(r)
            continue
        for k, p in PATTERNS:
            m = re.search(p, n)
            if m:
                r[k] = 0.0 if m.group(1) == "cached" else float(m.group(1))
        if "goto-cc compile " in n:
            for name, s in re.findall(r"([\w-]+) ([\d.]+ s|cached)", n.split("goto-cc compile ")[1].split("; link")[0]):
                r["compile " + name] = 0.0 if s == "cached" else float(s[:-2])
        rows.append(r)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    print(f"{mode} ({runs} runs; 'cached' counts 0)")
    for k in keys:
        xs = [r[k] for r in rows if k in r]
        print(f"  {k:32s} {statistics.median(xs):8.3f} s  ({min(xs):.3f}-{max(xs):.3f})")
PY
