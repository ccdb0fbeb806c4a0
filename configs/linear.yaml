# The baseline pipeline of Fig. 18: (1 - t) w0 + t w1 on the power form, unaware of
# topology (singularities pop in and out; compare with fast.yaml, the same keyframes).
pipeline: linear
mesh: icosphere:3
N: 1
frames: 20
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 30, index: 1}, {vertex: 35, index: 1}]}
  - design: {method: prescribed, singularities: [{vertex: 40, index: 1}, {vertex: 41, index: 1}]}
output:
  baseline: false
