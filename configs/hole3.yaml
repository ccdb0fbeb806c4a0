# Real data, genus 3 (the generator stage is active): four -1 singularities of a vector
# field on the shared hole3 mesh move to four other places (sum = N·χ = -4).
mesh: ${POLARINTERP_SHARED:-../../shared}/meshes/hole3.off
N: 1
frames: 5
keyframes:
  - design:
      method: prescribed
      singularities: [{vertex: 2055, index: -1}, {vertex: 6208, index: -1}, {vertex: 4727, index: -1}, {vertex: 6558, index: -1}]
  - design:
      method: prescribed
      singularities: [{vertex: 4231, index: -1}, {vertex: 4105, index: -1}, {vertex: 334, index: -1}, {vertex: 4913, index: -1}]
