# Same run as sync-sdp.yaml with the eigenvector method (Singer 2011): numpy only.
mesh: annulus:8
N: 1
frames: 16
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 300, index: 1}], boundary_indices: [-1, 0]}
  - design: {method: prescribed, singularities: [], boundary_indices: [0, 0]}
stages:
  synchronizer: eigen
