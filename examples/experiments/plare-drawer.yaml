# PLARE alone on drawer-open, 2 seeds, main.yaml's data, teacher and budget: the base of the
# noise-tolerance and label-count sweeps (noise-sweep.yaml, count-sweep.yaml; RESULTS.md).
task: drawer-open
seed: 1                  # the dataset's and the labels' seed
seeds: [1, 2]            # the ablations' 2 seeds
dataset:
  episodes: 200          # the task's default behaviour mixture (40-60 % episode success)
labels:
  pairs: 2000
  segment_length: 64
teacher:                 # the VLM stand-in, calibrated to Gemini's accuracy and equal rate
  name: noisy
  accuracy: 0.7002
  equal_rate: 0.0303
  equal_model: mix       # half the equal labels on random pairs, half on the smallest gaps
  calibration_pairs: 1000
  score: advantage
oracle:                  # ground truth for the oracle CPL row: the value-based score
  score: advantage
alg: cpl
alg_kwargs:
  filter: ignore-equal   # PLARE: equal labels masked out of the CPL loss
network:
  hidden: [256, 256]     # dropout left out: the paper's per task (0.4 drawer-open and plate-slide,
                         # 0.25 sweep-into and door-open) for PLARE; the others set budget C's 0.1
schedule:
  steps: 4000
  lr: 1.0e-3
trainer:
  batch: 64
  eval_every: 250        # 17 evaluation points of 25 episodes: an 8-point window fits
  eval_episodes: 25
methods:
  - name: plare
    schedule: {bc_steps: 2000, warmup: 400}
report:
  window: 8
