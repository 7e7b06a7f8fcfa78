# quickstart: the README's main command (.ci/quickstart.sh). drawer-open on MuJoCo, a small
# dataset and label set, a scaled schedule and a smaller network; PLARE (CPL on the labels of a
# noisy teacher at the paper's drawer-open VLM accuracy 70.02 % and equal rate 3.03 %,
# algorithm.md G, equal labels masked) against BC and against CPL on oracle labels, 2 seeds.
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
  steps: 1500
  lr: 1.0e-3
trainer:
  batch: 32
  eval_every: 150
  eval_episodes: 10
methods:
  - name: plare
    labels: teacher
    schedule: {bc_steps: 750, warmup: 150}
  - name: bc
    alg: bc
    labels: teacher
  - name: oracle-cpl
    labels: oracle
    schedule: {bc_steps: 750, warmup: 150}
report:
  window: 4
