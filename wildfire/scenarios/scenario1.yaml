# Scenario 1 (paper Sec. V.B): two 3x3 selfish regions on the east side.
# Listed in README.md, 'The scenarios' (row 'scenario1'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [11, 5], size: [3, 3]}
  - {center: [11, 12], size: [3, 3]}
agent_starts: [[11, 5], [11, 12]]
