# Our fastest exact choices (the defaults, written out): LP matching by HiGHS simplex,
# eq. 6 by the sine transform + one KKT factorisation, eq. 7 by the exact chain DP, eq. 8
# in closed form, tree reconstruction, exact chain synchronisation.
mesh: icosphere:3
N: 1
frames: 20
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 30, index: 1}, {vertex: 35, index: 1}]}
  - design: {method: prescribed, singularities: [{vertex: 40, index: 1}, {vertex: 41, index: 1}]}
stages:
  matcher: {name: lp, backend: highs-lp}
  splatter: {name: geodesic, options: {spread: true}}
  boundary_optimizer: {name: exact, options: {gram: schur}}
  generator_solver: dp
  detail_interpolator: closed
  reconstructor: tree
  synchronizer: chain
  magnitude_interpolator: log
backends:
  poisson: scipy-direct
  geodesic: heat
