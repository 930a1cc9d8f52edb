# Scenario 4 (paper Sec. V.B): scenario 3 with a weaker retardant.
# Listed in README.md, 'The scenarios' (row 'scenario4'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [3, 7], size: [5, 3]}
  - {center: [11, 7], size: [3, 5]}
agent_starts: [[3, 7], [11, 7]]
delta_beta: 0.5
