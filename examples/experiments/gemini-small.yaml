# The Gemini teacher end to end (issue 24): 100 drawer-open pairs labelled through `plare label
# --teacher gemini` over real HTTP against the loopback fake of the API (tests/http/
# fake_vlm_server.cpp), then PLARE trained on them at paper-lite's budget, seed 1. The fake
# answers by a pixel rule, not a VLM's judgement: this run shows the path works (rendering,
# requests, two stages, the label store, training), not what Gemini's labels are worth.
# Run by gemini-small.sh, which starts the fake and gives its URL as $PLARE_VLM_BASE_URL (not a
# key here: the fake's port changes between runs, and a resumed run must not see a new config).
task: drawer-open
seed: 1
seeds: [1]
dataset:
  episodes: 200
labels:
  pairs: 100
  segment_length: 64
teacher:
  name: gemini
  model: gemini-2.5-flash  # one of the fake's models
alg: cpl
alg_kwargs:
  filter: ignore-equal
network:
  hidden: [256, 256]       # dropout: the paper's for drawer-open (0.4), as PLARE in main.yaml
schedule:
  steps: 4000
  lr: 1.0e-3
trainer:
  batch: 64
  eval_every: 250
  eval_episodes: 25
methods:
  - name: plare
    schedule: {bc_steps: 2000, warmup: 400}
report:
  window: 8
