# Our fastest exact choices (the defaults, written out): LP matching by HiGHS simplex;
# splatting with sub-edge motion at an even pace of the field's rotation, spreading only
# where needed, forced generator changes in one frame and reported (`pair` makes them
# continuous; docs/continuity.md);
# eq. 6 by the sine transform + one KKT factorisation (dense Gram matrix up to 128
# boundary vertices, else the bi-Laplacian's Schur complement), eq. 7 by the exact chain
# DP, eq. 8 in closed form, tree reconstruction, exact chain synchronisation. Poisson solves by
# CHOLMOD through cholespy (extra `fast`): its native multi-right-hand-side solves made
# the Fig. 16 runs 25-30 % faster than SuperLU (beetle 4.1 -> 3.1 s, lion 1.07 -> 0.80 s,
# igea 1.6 -> 1.2 s at n = 50); above ~500k vertices `scipy-metis` factorises faster
# (docs/backends.md).
mesh: icosphere:3
N: 1
frames: 20
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 30, index: 1}, {vertex: 35, index: 1}]}
  - design: {method: prescribed, singularities: [{vertex: 40, index: 1}, {vertex: 41, index: 1}]}
stages:
  matcher: {name: lp, backend: highs-lp}
  splatter: {name: geodesic, options: {spread: auto, sub_edge: true, pace: field, generator_changes: jump}}
  boundary_optimizer: {name: exact, options: {gram: auto}}
  generator_solver: dp
  detail_interpolator: closed
  reconstructor: tree
  synchronizer: chain
  magnitude_interpolator: log
backends:
  poisson: cholespy
  geodesic: heat
