# Scenario 1 with the spatially varying wind of paper Sec. V.D.4 (eq. 21-22).
# Listed in README.md, 'The scenarios' (row 'windy1'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [11, 5], size: [3, 3]}
  - {center: [11, 12], size: [3, 3]}
agent_starts: [[11, 5], [11, 12]]
wind: {alpha_down: 0.2, alpha_cross: 0.15, alpha_up: 0.1}
