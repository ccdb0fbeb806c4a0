# Real data: Directional's lilium 4-RoSy (15 singularities) to a designed cross field
# without interior singularities (the boundary loop takes the index, +4/4). Paths toward
# the boundary overlap; stacked index is spread where needed (`spread: auto`, default).
mesh: ${POLARINTERP_SHARED:-../../shared}/meshes/lilium.obj
N: 4
frames: 6
keyframes:
  - rawfield: ${POLARINTERP_SHARED:-../../shared}/meshes/lilium.rawfield
  - design: {method: prescribed, singularities: []}
