# Scenario 2 (paper Sec. V.B): scenario 1 with 5x5 selfish regions.
# Listed in README.md, 'The scenarios' (row 'scenario2'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [11, 5], size: [5, 5]}
  - {center: [11, 12], size: [5, 5]}
agent_starts: [[11, 5], [11, 12]]
