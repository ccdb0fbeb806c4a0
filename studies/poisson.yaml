# Which Poisson backend? Every Poisson solve of a run (Δ0 and the face Laplacian of the
# decomposition, eq. 6's bi-Laplacian blocks, the heat-method geodesics) goes through the
# run-wide backend. The other choices are configs/fast.yaml's.
#
#   polarinterp study studies/poisson.yaml -o out/poisson
#
# Cases: four built-in meshes (sphere, torus, two boundary loops, genus 2) and, where the
# shared meshes exist (${POLARINTERP_SHARED}, default ../../shared), three real ones.
name: poisson
description: >
  Poisson backends (direct CHOLMOD / SuperLU, AMG, AMG-preconditioned CG) on the fast
  choices, warm (each worker prepares a mesh once per backend) and cold.
base: ../configs/fast.yaml   # its stage and backend choices; N = 1 there, 4 here
axes:
  N: [4]
  backends.poisson: [cholespy, scipy-metis, scipy-direct, amg-sa, cg-amg]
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
reference: {backends.poisson: cholespy}
missing_files: skip
timeout_s: 600
