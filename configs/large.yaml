# Choices for large meshes (≥ ~500k vertices), measured on a 1M-face torus × 50 frames
# (benchmarks/results/scaling.md, last section): METIS-ordered SuperLU for every Poisson
# system (extra `fast`: pymetis) — its factorisations are several times faster than AMD /
# minimum-degree orderings at this size — and the heat method on the project's own
# operators (`heat-native`), whose preparation is 3× faster than potpourri3d's and whose
# distance fields come in batches. SuperLU also factorises without holding the GIL, so
# the run builds the mesh's factorisations on the second core while the keyframes are
# designed (docs/run.md). The whole command as below, both keyframes designed: 51 s,
# 5.0 GB peak (benchmarks/results/scaling.md, "Targets").
# On small, badly shaped meshes `heat` (intrinsic Delaunay) is more accurate; see
# docs/backends.md.
mesh: {name: torus, options: {nu: 1000}}      # 1M faces (nv = nu // 2)
N: 1
frames: 50
keyframes:
  - design: {method: smoothest}
  - design: {method: smoothest, constraints: [{face: 0, angle: 1.5707963267948966}]}
backends:
  poisson: scipy-metis
  geodesic: {name: heat-native, options: {poisson: scipy-metis}}
