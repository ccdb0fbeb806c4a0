# Which synchroniser (§9, eq. 9)? The exact chain solution, the eigenvector relaxation,
# or the paper's SDP relaxation (SCS). The other choices are configs/fast.yaml's.
#
#   polarinterp study studies/sync.yaml -o out/sync
#
# Cases: four built-in meshes and, where the shared meshes exist (${POLARINTERP_SHARED},
# default ../../shared), three real ones.
name: sync
description: >
  Global-rotation synchronisers on the fast choices: the exact chain DP, the eigenvector
  relaxation and the SDP relaxation (SCS).
base: ../configs/fast.yaml   # its stage and backend choices; N = 1 there, 4 here
axes:
  N: [4]
  stages.synchronizer: [chain, eigen, sdp]
  mesh:
    values:
      - icosphere:4
      - torus:60
      - annulus:24
      - genus2
      - ${POLARINTERP_SHARED:-../../shared}/meshes/lilium.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/bumpy.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/sphere.obj
    labels: [sphere-5k, torus-3.6k, annulus-3k, genus2-1.6k, lilium, bumpy, sphere]
  keyframes:
    labels: [sphere-5k, torus-3.6k, annulus-3k, genus2-1.6k, lilium, bumpy, sphere]
    values:
      - - design: {method: prescribed, singularities: [{vertex: 0, index: 1}, {vertex: 1, index: 1},
            {vertex: 2, index: 1}, {vertex: 3, index: 1}, {vertex: 4, index: 1},
            {vertex: 5, index: 1}, {vertex: 6, index: 1}, {vertex: 7, index: 1}]}
        - design: {method: smoothest, constraints: [{face: 0, angle: 1.0}]}
      - - design: {method: prescribed, singularities: [{vertex: 0, index: 1}, {vertex: 930, index: -1}]}
        - design: {method: smoothest}
      - - design: {method: smoothest}
        - design: {method: smoothest, constraints: [{face: 0, angle: 1.0}]}
      - - design: {method: smoothest}
        - design: {method: smoothest, constraints: [{face: 0, angle: 1.0}]}
      - - rawfield: ${POLARINTERP_SHARED:-../../shared}/meshes/lilium.rawfield
        - design: {method: prescribed, singularities: []}
      - - rawfield: ${POLARINTERP_SHARED:-../../shared}/meshes/bumpy.rawfield
        - design: {method: smoothest}
      - - design: {method: prescribed, singularities: [{vertex: 0, index: 1}, {vertex: 1, index: 1},
            {vertex: 2, index: 1}, {vertex: 3, index: 1}, {vertex: 4, index: 1},
            {vertex: 5, index: 1}, {vertex: 6, index: 1}, {vertex: 7, index: 1}]}
        - design: {method: smoothest}
zip: [[mesh, keyframes]]
repeats: 3
reference: {stages.synchronizer: chain}
missing_files: skip
timeout_s: 600
