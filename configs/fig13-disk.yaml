# Fig. 13 of the paper: a 4-RoSy on a disk whose four +1/4 singularities turn into four
# -1/4 by exchanging index with the boundary (the loop goes from 0 to +8/4). The
# splatter spreads stacked index where no legal connection could hold it (`spread: auto`).
mesh: disk:12
N: 4
frames: 6
keyframes:
  - design:
      method: prescribed
      singularities: [{vertex: 95, index: 1}, {vertex: 104, index: 1}, {vertex: 114, index: 1}, {vertex: 122, index: 1}]
  - design:
      method: prescribed
      singularities: [{vertex: 95, index: -1}, {vertex: 104, index: -1}, {vertex: 114, index: -1}, {vertex: 122, index: -1}]
