#!/usr/bin/env bash
# Prints the heaviest translation units of a Ninja build (report only, never a pass/fail check):
# wall seconds per object from the build folder's .ninja_log, the compile jobs of the last build.
# Usage: compile_report.sh BUILD_DIR [N]
set -euo pipefail
build=$1
n=${2:-12}
log="$build/.ninja_log"
[ -f "$log" ] || { echo "compile report: no $log (not a Ninja build)"; exit 0; }
python3 - "$log" "$n" <<'PY'
import sys
log, n = sys.argv[1], int(sys.argv[2])
rows = {}
for line in open(log):
    if line.startswith('#'):
        continue
    start, end, _, out, _ = line.rstrip('\n').split('\t')
    rows[out] = (int(end) - int(start)) / 1000.0   # the last build of each output wins
objs = sorted(((s, o) for o, s in rows.items() if o.endswith('.o')), reverse=True)
total = sum(s for s, _ in objs)
links = sum(s for o, s in rows.items() if not o.endswith('.o'))
print(f"compile report ({log}): {len(objs)} objects, {total:.0f} s of compile jobs, {links:.0f} s of other jobs (links, ...)")
for s, o in objs[:n]:
    print(f"  {s:7.1f} s  {o}")
PY
