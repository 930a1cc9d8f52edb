# Four agents in two teams (paper Sec. V.D.3) on scenario 1's regions; starts are this project's choice.
# Listed in README.md, 'The scenarios' (row 'agents4'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0, 1], [2, 3]]
regions:
  - {center: [11, 5], size: [3, 3]}
  - {center: [11, 12], size: [3, 3]}
agent_starts: [[10, 5], [12, 5], [10, 12], [12, 12]]
alpha: 0.17
