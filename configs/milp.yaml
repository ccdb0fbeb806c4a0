# MILP matching (the paper passes an integrality flag to MOSEK, §5): the matcher "milp"
# with the HiGHS branch-and-cut backend. By Proposition 5.1 it must give the same
# objective as the LP (tested). A torus: the generator stage is active.
mesh: {name: torus, options: {nu: 32}}
N: 1
frames: 8
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 10, index: 1}, {vertex: 200, index: -1}]}
  - design: {method: prescribed, singularities: [{vertex: 50, index: 1}, {vertex: 300, index: -1}]}
stages:
  matcher: milp
backends:
  lp:
    name: highs-milp
    options: {mip_rel_gap: 1.0e-9}
