# Global-rotation synchronisation through the SDP relaxation (eq. 9) with SCS.
mesh: annulus:8
N: 1
frames: 16
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 300, index: 1}], boundary_indices: [-1, 0]}
  - design: {method: prescribed, singularities: [], boundary_indices: [0, 0]}
stages:
  synchronizer: sdp
backends:
  sdp:
    name: scs
    options: {eps: 1.0e-6}
