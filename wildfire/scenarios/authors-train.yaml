# The layout of the authors' training config (predicting-social-cost, marllib wildfire.yaml).
# Listed in README.md, 'The scenarios' (row 'authors-train'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [7, 7], size: [3, 3]}
  - {center: [13, 1], size: [3, 3]}
agent_starts: [[7, 7], [13, 1]]
