# The paper's choices (Solomon & Vaxman 2019): MILP matching (§5, integer flag), plain
# snapping (no spreading, no sub-edge motion), constrained CG for eq. 6 (Appendix A) and
# eq. 8, greedy rounding of eq. 7, per-frame least-squares reconstruction and the SDP
# relaxation (9); no legalisation of the detail part (our addition: docs/pipeline.md).
# An annulus: a +1 singularity merges into the outer boundary (eq. 6 is active). The
# paper's snapping makes one step 4.7x the median here, so `polarinterp run` warns that the
# interpolant is not continuous in time; the defaults (configs/fast.yaml's choices) give 1.8.
mesh: annulus:8
N: 1
frames: 12
keyframes:
  - design: {method: prescribed, singularities: [{vertex: 300, index: 1}], boundary_indices: [-1, 0]}
  - design: {method: prescribed, singularities: [], boundary_indices: [0, 0]}
stages:
  matcher: milp                    # lp backend with the "milp" capability (highs-milp)
  splatter: {name: geodesic, options: {spread: false, sub_edge: false, pace: arc, lanes: false, loop_times: [0.25, 0.75]}}
  boundary_optimizer: {name: cg, options: {tol: 1.0e-16, precondition: true}}
  generator_solver: greedy
  detail_interpolator: {name: cg, options: {legalize: false}}
  reconstructor: lsq
  synchronizer: sdp                # the run-wide sdp backend (ipm)
  magnitude_interpolator: log
backends:
  lp: highs-milp
  sdp: ipm                         # an interior point like the paper's MOSEK (SCS: 1-22 s)
  poisson: cholespy                # CHOLMOD, as MATLAB's backslash on SPD systems (extra
                                   # `fast`); SuperLU column by column took 3x longer in
                                   # eq. 6's CG (lion n = 50: 0.66 -> 0.21 s)
