# More than two keyframes, at given times (each must fall on a frame: t * frames integer).
mesh: disk
N: 1
frames: 12
keyframes:
  - t: 0.0
    design: {method: prescribed, singularities: [{vertex: 0, index: 1}], boundary_indices: [0]}
  - t: 0.5
    design: {method: smoothest}
  - t: 1.0
    design: {method: prescribed, singularities: [], boundary_indices: [1]}
backends:
  geodesic: exact
