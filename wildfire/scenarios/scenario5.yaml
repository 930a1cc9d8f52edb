# Scenario 5 (paper Sec. V.B): scenario 3 with faster, longer-lasting fire.
# Listed in README.md, 'The scenarios' (row 'scenario5'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [3, 7], size: [5, 3]}
  - {center: [11, 7], size: [3, 5]}
agent_starts: [[3, 7], [11, 7]]
alpha: 0.17
beta: 0.91
