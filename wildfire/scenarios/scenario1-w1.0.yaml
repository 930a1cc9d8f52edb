# Scenario 1 with altruism weight w = 1: eq. 23 becomes the MMDP reward (eq. 17), so an MG run of it
# isolates what separate networks cost without self-interest (a control beside Fig. 8's w's).
# Listed in README.md, 'The scenarios' (row 'scenario1-w0.0 ... scenario1-w1.0'). Forest coordinates (x east, y south, 0-based).
n: 15
teams: [[0], [1]]
regions:
  - {center: [11, 5], size: [3, 3]}
  - {center: [11, 12], size: [3, 3]}
agent_starts: [[11, 5], [11, 12]]
altruism_weight: 1.0
