# Label count below 1000 (issue 24): PLARE on drawer-open with 125 / 250 / 500 noisy labels at
# the paper's drawer-open rates (70.02 %, 3.03 % equal), 2 seeds: count-sweep.yaml found 1000 to
# 10000 pairs level at paper-lite's 4000 updates, so this looks for where the labels start to
# limit PLARE at the same budget.
#   plare run --sweep examples/experiments/count-small-sweep.yaml --shard I/3
config: plare-drawer.yaml
out: out/count-small
grid:
  labels.pairs: [125, 250, 500]
