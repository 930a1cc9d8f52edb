# Scenario 1 with altruism weight w = 0.0 (paper Sec. V.D.5, eq. 23).
# Listed in README.md, 'The scenarios' (row 'scenario1-w0.0 ... scenario1-w1.0'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [11, 5], size: [3, 3]}
  - {center: [11, 12], size: [3, 3]}
agent_starts: [[11, 5], [11, 12]]
altruism_weight: 0.0
