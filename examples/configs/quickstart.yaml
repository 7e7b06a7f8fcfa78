# quickstart: the README's main command (.ci/quickstart.sh). drawer-open on MuJoCo, a small
# dataset and label set, a scaled schedule and a smaller network; PLARE (CPL on the labels of a
# noisy teacher at the paper's drawer-open VLM accuracy 70.02 % and equal rate 3.03 %,
# algorithm.md G, equal labels masked) against BC and against CPL on oracle labels, 2 seeds.
# Labels score segments by their return: the experiments' advantage score (examples/docs/mujoco.md)
# costs two expert rollouts per segment, out of the quickstart's 3-minute budget. Measured: 2 min
# 20 s; at this budget BC comes out ahead (README).
task: drawer-open
seed: 1
seeds: [1, 2]
dataset:
  episodes: 60
labels:
  pairs: 600
  segment_length: 64
teacher:
  name: noisy
  accuracy: 0.7002
  equal_rate: 0.0303
  score: return
oracle:
  score: return
alg: cpl
alg_kwargs:
  filter: ignore-equal
network:
  hidden: [64, 64]
  dropout: 0.1
schedule:
  steps: 1000
  lr: 1.0e-3
trainer:
  batch: 32
  eval_every: 100
  eval_episodes: 6
methods:
  - name: plare
    labels: teacher
    schedule: {bc_steps: 500, warmup: 100}
  - name: bc
    alg: bc
    labels: teacher
  - name: oracle-cpl
    labels: oracle
    schedule: {bc_steps: 500, warmup: 100}
report:
  window: 4
