# Memory-bound alternative: smoothed-aggregation AMG as the Poisson backend.
mesh: {name: genus2, options: {resolution: 4}}
N: 2
frames: 12
keyframes:
  - design: {method: smoothest}
  - design: {method: smoothest, constraints: [{face: 0, angle: 0.7853981633974483}]}
backends:
  poisson:
    name: amg-sa
    options: {tol: 1.0e-10, maxiter: 1000, accel: cg}
