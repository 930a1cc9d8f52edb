# Eight agents in two teams of four on a 20x20 forest (paper Sec. V.D.3); layout is this project's choice.
# Listed in README.md, 'The scenarios' (row 'agents8'). Forest coordinates (x east, y south, 0-based).
n: 20
teams: [[0, 1, 2, 3], [4, 5, 6, 7]]
regions:
  - {center: [15, 4], size: [3, 3]}
  - {center: [15, 15], size: [3, 3]}
agent_starts: [[14, 3], [16, 3], [14, 5], [16, 5], [14, 14], [16, 14], [14, 16], [16, 16]]
alpha: 0.19
