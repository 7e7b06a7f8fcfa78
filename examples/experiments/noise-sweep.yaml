# Noise tolerance (issue 24): PLARE on drawer-open at teacher accuracy 55-95 % at the paper's
# drawer-open equal rate (3.03 %), 2 seeds; BC, which does not read labels, is main.yaml's row.
#   plare run --sweep examples/experiments/noise-sweep.yaml --shard I/5
config: plare-drawer.yaml
out: out/noise
grid:
  teacher.accuracy: [0.55, 0.65, 0.75, 0.85, 0.95]
