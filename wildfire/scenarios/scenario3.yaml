# Scenario 3 (paper Sec. V.B): a 5x3 and a 3x5 region on opposite sides.
# Listed in README.md, 'The scenarios' (row 'scenario3'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [3, 7], size: [5, 3]}
  - {center: [11, 7], size: [3, 5]}
agent_starts: [[3, 7], [11, 7]]
