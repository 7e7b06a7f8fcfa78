# Label count (issue 24): PLARE on drawer-open with 1k / 2k / 5k / 10k noisy labels at the
# paper's drawer-open rates (70.02 %, 3.03 % equal), 2 seeds.
#   plare run --sweep examples/experiments/count-sweep.yaml --shard I/4
config: plare-drawer.yaml
out: out/count
grid:
  labels.pairs: [1000, 2000, 5000, 10000]
