# A small study in the paper's design: SMooGPT against two of its variants, one participant
# group per comparison, the paper's three criteria. Render with
#   python -m smoogpt study prepare assets/studies/example.yaml
# (needs the shipped language model in assets/lm), then serve and report; see docs/user_study.md.
id: example
title: Stylized motion — which animation fits better?
seed: 0
seconds: 4.0
video_size: [480, 352]
assignment: between
pairs_per_participant: 6
attention_checks: 2
max_attention_failures: 0
methods:
  smoogpt: {run: smoogpt, label: SMooGPT}
  no-compose: {run: smoogpt-no-compose, label: w/o composition}
  global: {run: global-text, label: global text (w/o body parts)}
comparisons:
  - [smoogpt, no-compose]
  - [smoogpt, global]
prompts:
  - {id: walk-old, content: a person walks forward, style: old}
  - {id: walk-zombie, content: a person walks forward, style: like a zombie}
  - {id: wave-proud, content: a person waves with the right hand, style: proud}
  - {id: jump-tired, content: a person jumps in place, style: tired}
  - {id: turn-drunk, content: a person walks and turns left, style: drunk}
  - {id: kick-angry, content: a person kicks with the right leg, style: angry}
