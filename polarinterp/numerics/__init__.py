"""Math shared by several pipeline stages (and by field design).

One module per concept; each imports only the mesh, the field core and the stage
contracts, never the runner (:mod:`polarinterp.run`) or a stage implementation:

* :mod:`~polarinterp.numerics.connection` — the connection
  :math:`θ = ⋆_1 d_0 ψ_v + d_1^⊤ψ_f + Hα` and its parts (built once, used everywhere);
* :mod:`~polarinterp.numerics.sites` — the matching sites of §5 from keyframe indices;
* :mod:`~polarinterp.numerics.geodesics` — geodesic backends prepared once per mesh, site
  distances and paths;
* :mod:`~polarinterp.numerics.legalize` — keeping every edge's rotation under
  :math:`π/N` by the smallest local correction of the detail part;
* :mod:`~polarinterp.numerics.power_forms` — the power forms and the chain matrix of the
  synchronisation (eq. 9);
* continuity in time (``docs/continuity.md``): :mod:`~polarinterp.numerics.crossings`
  (the singularities' crossings of the generator cycles, eq. 7's integers follow them),
  :mod:`~polarinterp.numerics.subedge` (singularities between vertices: splatting,
  eq. 8's offsets, legalisation) and :mod:`~polarinterp.numerics.handle_pairs` (forced
  generator changes made continuous by a travelling pair).

The numerics of one stage only live with that stage's implementations, in
``polarinterp/plugins/<stage>.py``.
"""
