# Which matcher (§5)? The integral transport plan by LP (HiGHS simplex, integral by
# total unimodularity), MILP (the paper's integer flag), min-cost flow, or cvxpy. The
# other choices are configs/fast.yaml's.
#
#   polarinterp study studies/matching.yaml -o out/matching
#
# Cases: four built-in meshes and, where the shared meshes exist (${POLARINTERP_SHARED},
# default ../../shared), three real ones.
name: matching
description: >
  Singularity matchers on the fast choices: LP (HiGHS simplex), MILP (HiGHS), min-cost
  flow and cvxpy; equal plans expected (the LP is integral), times differ.
base: ../configs/fast.yaml   # its stage and backend choices; N = 1 there, 4 here
axes:
  N: [4]
  stages.matcher:
    values: [{name: lp, backend: highs-lp}, {name: milp, backend: highs-milp}, flow, cvxpy]
    labels: [lp, milp, flow, cvxpy]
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
reference: {stages.matcher: lp}
missing_files: skip
timeout_s: 600
