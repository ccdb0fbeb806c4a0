# A run that needs no files: built-in mesh, designed keyframes.
# Stage choices are left to the defaults (the built-in stages register
# them); the backends are written out so the file documents the run-wide choices.
version: 1
mesh: icosphere:2          # built-in; same as {name: icosphere, options: {subdivisions: 2}}
N: 4
frames: 10
seed: 0
keyframes:
  - design:                # eight +1/4 singularities at icosahedron vertices (sum = N·χ = 8)
      method: prescribed
      singularities:
        - {vertex: 0, index: 1}
        - {vertex: 1, index: 1}
        - {vertex: 2, index: 1}
        - {vertex: 3, index: 1}
        - {vertex: 4, index: 1}
        - {vertex: 5, index: 1}
        - {vertex: 6, index: 1}
        - {vertex: 7, index: 1}
  - design:
      method: smoothest    # Knöppel et al. 2013 on the power form
      constraints:
        - {face: 0, angle: 0.0}   # radians in face 0's basis
backends:
  poisson: scipy-direct
  lp: highs-lp
  sdp: scs
  geodesic: heat
output:
  rawfield: false
  baseline: true
