#!/bin/bash
# plots.sh PLARE: the figures of RESULTS.md from the committed logs (needs gnuplot):
#   plots/ablation-dropout.png, plots/ablation-equal.png: CPL's number per setting (bars, with
#     the std over seeds as error bars), from `plare report` on logs/ablations;
#   plots/main-TASK.png: success against update per method (plare report --out), for the tasks
#     whose main-table logs are committed; plots/main8k-TASK.png the same at 8000 updates, and
#     plots/TASK-16k.png BC, oracle CPL and PLARE at 16000;
# Every number plotted is one `plare report` prints from the logs; nothing is typed here.
set -euo pipefail
plare=$(realpath "$1")
cd "$(dirname "$(realpath "$0")")"
mkdir -p plots
rows() {  # METHOD CPL STD rows of a report's first table (CPL column "0.927 ± 0.002")
  "$plare" report --quiet --window 8 "$@" |
    awk -F'|' '/^\| task \| method/{p=1; next} p&&/^\|---/{next} p&&/^\|/{split($5,a," "); gsub(/ /,"",$3); print $3, a[1], a[3]; next} p{exit}'
}
bars() {  # OUT TITLE XLABEL ARGS...: a bar chart of the settings' CPL numbers
  local out=$1 title=$2 xlabel=$3; shift 3
  local data; data=$(rows "$@")
  gnuplot <<GP
set terminal png truecolor size 640,400 noenhanced
set output "plots/$out.png"
set title "$title"
set xlabel "$xlabel"
set ylabel "success (CPL: max 8-point mean)"
set offsets 0.6, 0.6, 0, 0
set yrange [0:1]
set style fill solid 0.6 border -1
set boxwidth 0.6
set grid ytics
unset key
\$d << EOD
$data
EOD
plot \$d using 0:2:3:xtic(1) with boxerrorbars lc rgb "#0072b2"
GP
  echo "plots/$out.png"
}
a=logs/ablations
runs() { for s in 1 2; do printf -- " %s=%s/seed%s" "$1" "$2" "$s"; done; }
bars ablation-dropout "drawer-open: PLARE's dropout (2 seeds, paper-lite)" "dropout" \
  --runs $(runs 0.1 $a/dropout-0.1) $(runs 0.25 $a/dropout-0.25) $(runs 0.4 $a/dropout-0.4) $(runs 0.5 $a/dropout-0.5)
bars ablation-equal "drawer-open: equal labels (2 seeds, paper-lite, dropout 0.1)" "equal labels" \
  --runs $(runs ignored $a/dropout-0.1) $(runs "kept-0.5" $a/equal-soft) $(runs dropped $a/equal-drop)
curves() {  # OUT TASK NAME=RUN...: success against update of the runs (plare report --out)
  local out=$1 task=$2; shift 2
  local tmp; tmp=$(mktemp -d)
  "$plare" report --quiet --window 8 --runs "$@" --out "$tmp" > /dev/null
  cp "$tmp/$task.png" "plots/$out.png" && echo "plots/$out.png"
  rm -rf "$tmp"
}
for t in logs/main/*/; do
  [ -d "$t" ] || continue
  args=()
  for m in "$t"*/; do [ "$(basename "$m")" = stages ] && continue; for s in "$m"seed*; do args+=("$(basename "$m")=$s"); done; done
  curves "main-$(basename "$t")" "$(basename "$t")" "${args[@]}"
done
# the main table at 8000 updates (logs/separation/TASK: the five methods at PLARE's dropout) and
# the separation check at 16000 updates: plots/main8k-TASK.png, plots/TASK-16k.png
separation() {  # OUT TASK METHOD-DIR...: every seed of logs/separation/TASK/METHOD-DIR (the
  # methods the task has logs of; no plot if it has none of them)
  local out=$1 task=$2; shift 2
  local args=() m s
  for m in "$@"; do for s in logs/separation/$task/$m/seed*; do [ -d "$s" ] && args+=("$m=$s"); done; done
  [ ${#args[@]} -gt 0 ] && curves "$out" "$task" "${args[@]}"
  return 0
}
for task in drawer-open door-open plate-slide sweep-into; do
  separation "main8k-$task" "$task" plare-fb-8k bc-8k-task-dropout sft-fb-8k oracle-cpl-fb-8k-task-dropout rlvlmf-fb-8k
  separation "$task-16k" "$task" bc-16k-task-dropout oracle-cpl-fb-16k-task-dropout plare-fb-16k
done
# the noise curve: PLARE's CPL number against the teacher's accuracy (logs/noise/acc-A/seedS),
# BC's (logs/main/drawer-open/bc, which reads no labels) as a flat line
if compgen -G "logs/noise/acc-*" > /dev/null; then
  args=()
  for d in logs/noise/acc-*/; do for s in "$d"seed*; do args+=("$(basename "$d" | sed 's/acc-//')=$s"); done; done
  data=$(rows --runs "${args[@]}")
  bc="nan"
  if [ -d logs/main/drawer-open/bc ]; then
    bargs=(); for s in logs/main/drawer-open/bc/seed*; do bargs+=("bc=$s"); done
    bc=$(rows --runs "${bargs[@]}" | awk '{print $2}')
  fi
  gnuplot <<GP
set terminal png truecolor size 640,400 noenhanced
set output "plots/noise.png"
set title "drawer-open: PLARE against the teacher's accuracy (2 seeds, paper-lite)"
set xlabel "teacher accuracy on decided pairs"
set ylabel "success (CPL: max 8-point mean)"
set yrange [0:1]
set xrange [0.5:1]
set grid
set key bottom right
\$d << EOD
$data
EOD
plot \$d using 1:2:3 with yerrorlines lw 2 lc rgb "#0072b2" title "PLARE", $bc with lines dt 2 lw 2 lc rgb "#d55e00" title "BC (main table)"
GP
  echo "plots/noise.png"
fi
