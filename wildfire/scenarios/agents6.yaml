# Six agents in three teams on a 20x20 forest (paper Sec. V.D.3); layout is this project's choice.
# Listed in README.md, 'The scenarios' (row 'agents6'). Forest coordinates (x east, y south, 0-based).
n: 20
teams: [[0, 1], [2, 3], [4, 5]]
regions:
  - {center: [15, 4], size: [3, 3]}
  - {center: [15, 15], size: [3, 3]}
  - {center: [4, 9], size: [3, 3]}
agent_starts: [[14, 4], [16, 4], [14, 15], [16, 15], [3, 9], [5, 9]]
alpha: 0.17
