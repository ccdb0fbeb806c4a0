# The paper's Figure 16 as a study: every shared mesh × the stage choices of
# configs/paper.yaml and configs/fast.yaml, n = 50 frames, a warm-up per worker and mesh,
# the median of 3 runs, each on a freshly built mesh (cache_meshes: 0: operators,
# factorisations and geodesic preparation are part of every run, as in the paper).
#
# The keyframes are designed once per mesh by benchmarks/fig16.py (the recipes of
# benchmarks/cases.py) and kept as .npz under benchmarks/cache/fig16/; cells whose mesh
# or keyframe files are absent are skipped. Run it through the benchmark, which also
# renders benchmarks/results/fig16.md from the results table:
#
#   python benchmarks/fig16.py                  # designs missing keyframes, runs, renders
#   polarinterp study studies/fig16.yaml -o DIR # once the keyframes exist
name: fig16
description: >
  Figure 16 of Solomon & Vaxman 2019: per-stage seconds on the paper's meshes, the
  paper's choices against our fastest exact ones.
axes:
  base:
    values: [../configs/paper.yaml, ../configs/fast.yaml]
    labels: [paper, fast]
  mesh:
    labels: [beetle, lion, bumpy, flatmesh, torus, igea, duck, moomoo, chinese_lion, annulus, lilium, hole3, sphere, rockerarm]
    values:
      - ${POLARINTERP_SHARED:-../../shared}/meshes/beetle.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/lion.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/bumpy.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/flatmesh.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/torus.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/igea.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/duck.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/moomoo.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/chinese_lion.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/annulus.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/lilium.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/hole3.off
      - ${POLARINTERP_SHARED:-../../shared}/meshes/sphere.obj
      - ${POLARINTERP_SHARED:-../../shared}/meshes/rockerarm.obj
  N:
    values: [4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 1, 4, 1]
  keyframes:
    labels: [beetle, lion, bumpy, flatmesh, torus, igea, duck, moomoo, chinese_lion, annulus, lilium, hole3, sphere, rockerarm]
    values:
      - [{npz: ../benchmarks/cache/fig16/beetle-k0.npz}, {npz: ../benchmarks/cache/fig16/beetle-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/lion-k0.npz}, {npz: ../benchmarks/cache/fig16/lion-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/bumpy-k0.npz}, {npz: ../benchmarks/cache/fig16/bumpy-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/flatmesh-k0.npz}, {npz: ../benchmarks/cache/fig16/flatmesh-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/torus-k0.npz}, {npz: ../benchmarks/cache/fig16/torus-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/igea-k0.npz}, {npz: ../benchmarks/cache/fig16/igea-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/duck-k0.npz}, {npz: ../benchmarks/cache/fig16/duck-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/moomoo-k0.npz}, {npz: ../benchmarks/cache/fig16/moomoo-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/chinese_lion-k0.npz}, {npz: ../benchmarks/cache/fig16/chinese_lion-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/annulus-k0.npz}, {npz: ../benchmarks/cache/fig16/annulus-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/lilium-k0.npz}, {npz: ../benchmarks/cache/fig16/lilium-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/hole3-k0.npz}, {npz: ../benchmarks/cache/fig16/hole3-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/sphere-k0.npz}, {npz: ../benchmarks/cache/fig16/sphere-k1.npz}]
      - [{npz: ../benchmarks/cache/fig16/rockerarm-k0.npz}, {npz: ../benchmarks/cache/fig16/rockerarm-k1.npz}]
  frames: [50]
  output.baseline: [false]   # the pipeline only (metrics are still computed)
zip: [[mesh, N, keyframes]]
repeats: 3
warmup: mesh
cache_meshes: 0
timeout_s: 1800
compare: [base]
reference: {base: paper}
missing_files: skip
